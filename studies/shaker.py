"""The shaker test's segments as tasks of the Dask layer (:mod:`studies.distributed`): a worker first checks that
it runs the client's code, then runs its segment (:func:`comparison.shaker.run_segment`) and returns the
segment's Welch sums and rattle counts, which the client adds (docs/shaker.md, section 6)."""

from __future__ import annotations

import hashlib
from pathlib import Path

from reducer.errors import SolverError


def _shaker_source_hash() -> str:
    from comparison import shaker

    return hashlib.sha256(Path(shaker.__file__).read_bytes()).hexdigest()


def code_versions(solver: str, design) -> dict[str, str]:
    """The client's source hashes a segment's worker must match: the solver's
    (:func:`studies.cache.code_hash`) and that of :mod:`comparison.shaker`."""
    from studies.cache import code_hash

    return {"solver": code_hash(solver, design), "comparison.shaker": _shaker_source_hash()}


def run_segment_task(design, case, seg, expected: dict[str, str]):
    """On a worker: the segment's :class:`comparison.shaker.Recorder`, after the code check."""
    import socket

    from comparison.shaker import run_segment
    from studies.distributed import check_code

    check_code({seg.solver: expected["solver"]}, design)
    if _shaker_source_hash() != expected["comparison.shaker"]:
        raise SolverError(f"worker {socket.gethostname()} runs other comparison/shaker.py than the client; install "
                          "the same checkout of threering on every worker")
    return run_segment(design, case, seg)
