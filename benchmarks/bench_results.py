"""The benchmarks' machine-readable record, ``benchmarks/results.json``, and the comparison ``check.py`` makes.

A benchmark that measures a speed ratio in one process (a fast path against its own reference, or against a fixed
reference computation) writes it with one call::

    import bench_results
    bench_results.record(bench_results.Measurement(benchmark="benchmarks/lumped_speed.py", what="...", ratio=r,
                                                   reference="...", command="python benchmarks/lumped_speed.py ..."))

A record is one ratio: ``what`` was measured (with every option that sets the figure, so that it is also the key),
``where`` (the machine class: :func:`machine_class`), ``when`` (UTC date and the commit), the command that
reproduces it, the ratio and what it is against, and the seconds behind it. Writing replaces the record of the same
benchmark, ``what`` and machine class; ``results.json`` is committed, so a lower figure is a change to review.

Ratios only: absolute times move with the machine's load (it is shared); a ratio of two computations timed in the
same process moves much less. Higher is faster. :func:`reference_seconds` is a fixed reference computation for a
ratio whose own reference is too slow to rerun often.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import time
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numba
import numpy as np

from reducer.io import write_text_atomic

ROOT = Path(__file__).resolve().parent.parent
RESULTS = Path(__file__).resolve().with_name("results.json")
TOLERANCE = 0.25
"""A ratio more than this fraction below its record fails the check."""


@dataclass(frozen=True)
class Measurement:
    """One speed ratio measured in one process.

    ``benchmark``: the script's path from the repository root; ``what``: what the ratio compares, with the options
    that set it (the record's key); ``ratio``: the reference's time over the candidate's (higher is faster);
    ``reference``: what the ratio is against; ``command``: what reproduces it; ``details``: the figures behind it
    (seconds, counts) for the reader.
    """

    benchmark: str
    what: str
    ratio: float
    reference: str
    command: str
    details: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Verdict:
    """The comparison of one measurement with its record: ``status`` "pass", "fail" or "no record"."""

    status: str
    message: str


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine_class() -> dict:
    """Where a ratio was measured: operating system, architecture, CPU model and logical core count, and ``class``,
    the string a record is matched on (one machine class shares its records)."""
    m = {"system": platform.system(), "machine": platform.machine(), "cpu": _cpu_model(),
         "cores": os.cpu_count() or 0}
    m["class"] = f"{m['system']} {m['machine']}, {m['cpu']}, {m['cores']} cores"
    return m


def _commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out + ("+changes" if dirty else "")


def load(path: Path = RESULTS) -> list[dict]:
    """The records of ``path`` (none when it does not exist)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return []
    return list(data["records"])


def find(recs: list[dict], benchmark: str, what: str, machine: str) -> dict | None:
    """The record of ``benchmark`` and ``what`` on machine class ``machine`` (its ``class`` string), or None."""
    for r in recs:
        if r["benchmark"] == benchmark and r["what"] == what and r["machine"]["class"] == machine:
            return r
    return None


def as_record(m: Measurement, *, machine: dict | None = None, date: str | None = None,
              commit: str | None = None) -> dict:
    """The record of ``m``: its fields plus the machine class, the UTC date and the commit."""
    rec = asdict(m)
    rec["ratio"] = float(m.ratio)
    rec["machine"] = machine_class() if machine is None else machine
    rec["date"] = date or f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC"
    rec["commit"] = _commit() if commit is None else commit
    return rec


def record(m: Measurement, *, path: Path = RESULTS) -> dict | None:
    """Write ``m`` to ``path`` (replacing the record of the same benchmark, ``what`` and machine class; the file
    is replaced atomically); returns the record it replaced, or None."""
    rec = as_record(m)
    recs = load(path)
    old = find(recs, m.benchmark, m.what, rec["machine"]["class"])
    recs = [r for r in recs if r is not old] + [rec]
    recs.sort(key=lambda r: (r["benchmark"], r["what"], r["machine"]["class"]))
    text = json.dumps({"about": "speed ratios of benchmarks/, written by the benchmarks (benchmarks/bench_results.py), "
                       "compared by python benchmarks/check.py", "records": recs}, indent=1) + "\n"
    write_text_atomic(path, text)
    return old


def record_all(measurements, *, out=print) -> None:
    """:func:`record` each measurement and say what it replaced (a benchmark's ``main`` without ``--no-record``)."""
    for m in measurements:
        old = record(m)
        note = f" (was {old['ratio']:.3g}, {old['date']})" if old else ""
        out(f"recorded in {RESULTS.relative_to(ROOT)}: {m.what}: ratio {m.ratio:.3g}{note}")


def compare(recorded: dict | None, measured: Measurement, *, tolerance: float = TOLERANCE) -> Verdict:
    """``measured`` against its record: "fail" when its ratio is more than ``tolerance`` (a fraction) below the
    recorded one, "pass" otherwise, "no record" when there is none (``recorded`` None)."""
    name = f"{measured.benchmark}: {measured.what}"
    if recorded is None:
        return Verdict("no record", f"{name}: ratio {measured.ratio:.3g}, no record on this machine class")
    ref = float(recorded["ratio"])
    change = measured.ratio / ref - 1.0
    where = f"the record {ref:.3g} ({recorded['date']}, commit {recorded['commit']})"
    if measured.ratio < (1.0 - tolerance) * ref:
        return Verdict("fail", f"{name}: ratio {measured.ratio:.3g} is {-change:.0%} below {where}, more than the "
                               f"{tolerance:.0%} allowed")
    return Verdict("pass", f"{name}: ratio {measured.ratio:.3g}, {change:+.0%} against {where}")



REFERENCE_ITERATIONS = 8000
REFERENCE_KERNEL = f"reference kernel 1 of benchmarks/bench_results.py ({REFERENCE_ITERATIONS} LU solves, 24 x 24)"
"""What :func:`reference_seconds` times; part of a record's ``what``, so a changed kernel matches no old record."""


@numba.njit(cache=True)
def _reference_kernel(n_iter):
    """A fixed workload of the kind the lumped fast path runs (the same every time; do not change it, or rename
    :data:`REFERENCE_KERNEL`): per iteration a 24 x 24 matrix from sines and cosines, its LU factorisation with
    partial pivoting and a solve, in freshly allocated arrays."""
    n = 24
    acc = 0.0
    for it in range(n_iter):
        a = np.empty((n, n))
        x = np.empty(n)
        for i in range(n):
            x[i] = math.cos(0.1 * i + 1e-3 * it)
            for j in range(n):
                a[i, j] = math.sin(0.37 * i * j + 1e-3 * it) + (n if i == j else 0.0)
        for k in range(n):
            m = k
            for i in range(k + 1, n):
                if abs(a[i, k]) > abs(a[m, k]):
                    m = i
            if m != k:
                for j in range(n):
                    a[k, j], a[m, j] = a[m, j], a[k, j]
                x[k], x[m] = x[m], x[k]
            for i in range(k + 1, n):
                f = a[i, k] / a[k, k]
                x[i] -= f * x[k]
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
        for i in range(n - 1, -1, -1):
            r = x[i]
            for j in range(i + 1, n):
                r -= a[i, j] * x[j]
            x[i] = r / a[i, i]
        acc += x[it % n]
    return acc


def reference_seconds() -> float:
    """Wall seconds of one run of the fixed reference kernel (:data:`REFERENCE_KERNEL`; compiled, or loaded from
    numba's cache, by an untimed first call)."""
    _reference_kernel(1)
    t0 = time.perf_counter()
    _reference_kernel(REFERENCE_ITERATIONS)
    return time.perf_counter() - t0
