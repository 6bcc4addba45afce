"""The run cache of the studies and of ``threering compare``: a solver result stored under a key of everything it
depends on, and the studies' calibrated contacts.

A result is ``<cache>/<solver>-<key>.nc`` with :func:`cache_key` over the design's content, the case, the suite
version, the source of ``reducer/`` and of the solver's package (:func:`code_hash`) and the solver's options
(:func:`run_or_load`, :func:`cache_entry`). Cache integrity: beside each result lies ``<solver>-<key>.json``, a
checked JSON (:func:`reducer.io.dumps_checked`) holding the key the result was made for, the sha256 and the size of
the result file. A result is reused only when that record is intact, names the same key and matches the file's
digest, and the file loads; otherwise one warning is logged, the file is discarded and the result recomputed.

A calibrated MuJoCo contact a study needed is kept as ``<cache>/contact-<fingerprint>.json`` (:func:`keep_contact`,
:func:`known_contact`), keyed by :func:`mbsim.calibrate.fingerprint`, so that a rerun calibrates nothing again.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import logging
import os
from pathlib import Path

from comparison.solvers import SOLVERS, solver_function
from reducer.errors import CorruptFileError, DesignError

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parent.parent


def _regular_files(folder: Path) -> list[Path]:
    """Regular files under ``folder``, not following symbolic links (a link cannot pull in other files)."""
    found = []
    for dirpath, _, filenames in os.walk(folder, followlinks=False):
        for name in filenames:
            p = Path(dirpath) / name
            if p.is_file() and not p.is_symlink():
                found.append(p)
    return sorted(found)


def _mjcf_root() -> Path:
    """The generated models' folder: ``models/mjcf/`` of a checkout, ``mbsim/mjcf/`` of a wheel."""
    from reducer.resources import data_dir

    return data_dir("mbsim.mjcf")


def _fe_tables_root() -> Path:
    """The FE pair-law tables' folder: ``models/fe_tables/`` of a checkout, ``reducer/fe_tables/`` of a wheel."""
    from reducer.fe_law_tables import PACKAGE
    from reducer.resources import data_dir

    return data_dir(PACKAGE)


def code_hash(solver: str, design=None) -> str:
    """sha256 over the source of ``reducer/`` and of the solver's package, and the FE pair-law tables that
    ``reducer`` ships (``models/fe_tables/``): the code version of a result.

    The suite version alone does not change between commits; the sources do. For ``mbsim`` with a
    ``design``, also the files of its generated model (``models/mjcf/<design>/`` of a checkout, ``mbsim/mjcf/``
    of an installed wheel, found by :func:`reducer.resources.data_dir`: the contact calibrations the run reads,
    the tooth-piece meshes): the folder is joined by the safe-name rule (:func:`reducer.io.safe_join`) and walked
    without following links. The digest is over the files' relative names and contents, so a client and a worker
    with the suite installed at different paths agree; it is memoised per process on the files' paths, sizes and
    modification times, so that the files are read once per process.
    """
    from reducer.io import safe_join

    if solver not in SOLVERS:
        raise DesignError(f"--solvers: {solver!r} is not allowed; one of {SOLVERS}")

    files = [(p.relative_to(ROOT).as_posix(), p)
             for package in ("reducer", solver) for p in sorted((ROOT / package).rglob("*.py"))]
    # reducer's data the solvers read: the committed FE pair-law tables (compliance_model "fe"); a rewritten table
    # is a new code version, as a changed source is
    tables = _fe_tables_root()
    if tables.is_dir():
        files += [("fe_tables/" + p.relative_to(tables).as_posix(), p) for p in _regular_files(tables)]
    if solver == "mbsim" and design is not None:
        mjcf = _mjcf_root()
        model_dir = safe_join(mjcf, design.name, field="name")
        if model_dir.is_dir():
            files += [("mjcf/" + p.relative_to(mjcf).as_posix(), p) for p in _regular_files(model_dir)]
    stamp = tuple((label, str(p), st.st_size, st.st_mtime_ns) for label, p in files for st in [p.stat()])
    return _files_digest(stamp)


@functools.lru_cache(maxsize=64)
def _files_digest(stamp: tuple) -> str:
    h = hashlib.sha256()
    for label, path, _, _ in stamp:
        h.update(label.encode())
        h.update(Path(path).read_bytes())
    return h.hexdigest()


def cache_key(design, case, solver: str, options: dict) -> str:
    """16 hex digits of sha256 over the design content, the case, the suite version, the solver's source
    and model files (:func:`code_hash`), the solver name and its options (for the lumped solver the
    support-crank variant: ``lumped_options``)."""
    from reducer.digest import design_hash
    from reducer.results import suite_version

    text = "\n".join([design_hash(design), repr(case), suite_version(), code_hash(solver, design), solver,
                      repr(sorted(options.items()))])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _record_path(path: Path) -> Path:
    return path.with_suffix(".json")


def load_cached(path: Path, key: str):
    """The cached result at ``path`` when its record matches ``key`` and its digest; else None (warned)."""
    from reducer.io import file_digest, read_json_checked
    from reducer.results import load_result

    if not path.exists():
        return None
    try:
        record = read_json_checked(_record_path(path), "cache record")
        if record.get("key") != key:
            raise CorruptFileError(f"cache record of {path.name} was made for key {record.get('key')!r}")
        if record.get("sha256") != file_digest(path):
            raise CorruptFileError(f"cached result {path.name} does not match the digest of its record")
        return load_result(path)
    except (CorruptFileError, OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        # a garbage netCDF raises ValueError/TypeError/OSError from xarray or scipy
        log.warning("cache: %s: %s; discarding it and recomputing", path, str(exc).splitlines()[0] if str(exc)
                    else type(exc).__name__)
        return None


def save_cached(ds, path: Path, key: str) -> None:
    """Write a result and its record (key, digest, size) into the cache, each atomically."""
    from reducer.io import dumps_checked, file_digest, write_text_atomic
    from reducer.results import save_result

    save_result(ds, path)
    write_text_atomic(_record_path(path), dumps_checked({"key": key, "sha256": file_digest(path),
                                                         "bytes": path.stat().st_size, "file": path.name}))


def run_or_load(name: str, design, case, case_name: str, *, cache_dir: Path | None, progress: bool,
                options: dict | None = None):
    """(dataset, from_cache) for solver ``name``; saves a new result into ``cache_dir`` when given."""
    options = dict(options or {})
    path = key = None
    if cache_dir is not None:
        key = cache_key(design, case, name, options)
        path = Path(cache_dir) / f"{name}-{key}.nc"
        ds = load_cached(path, key)
        if ds is not None:
            log.info("%s: reusing %s", name, path)
            return ds, True
    ds = solver_function(name)(design, case, case_name=case_name, progress=progress, **options)
    if path is not None:
        save_cached(ds, path, key)
    return ds, False


# ---------------------------------------------------------------------------------------------------------------
# Cached contact calibrations (a study's contact-<fingerprint>.json)
# ---------------------------------------------------------------------------------------------------------------

CONTACT_NUMBERS = ("stiffness_N_per_m", "damping_N_s_per_m", "impedance")  # each finite and > 0 when read


def write_cached_contact(path: Path, doc: dict) -> Path:
    """Write a cached contact (``load_torque_N_m`` and the ContactParams fields) as checked JSON, atomically."""
    from reducer.io import dumps_checked, write_text_atomic

    return write_text_atomic(path, dumps_checked(doc))


def read_cached_contact(path: Path) -> dict | None:
    """The cached contact at ``path``, or None (with one warning) when it is missing, truncated, edited or not
    a contact, so that the caller calibrates again instead of failing."""
    from reducer.io import read_json_or_none

    return read_json_or_none(path, "cached contact", numbers=CONTACT_NUMBERS,
                             then="discarding it and calibrating again")


def cache_entry(cache_dir: Path | None, solver: str, design, case, options: dict) -> tuple[Path, str] | None:
    """(``cache_dir/<solver>-<key>.nc``, key) as :func:`run_or_load` names them; None without a cache."""
    if cache_dir is None:
        return None
    key = cache_key(design, case, solver, options)
    return Path(cache_dir) / f"{solver}-{key}.nc", key


def _contact_path(design, case, cache_dir: Path | None, contact_model: str) -> Path | None:
    from mbsim import calibrate

    fp = calibrate.fingerprint(design, case, calibrate.calibration_options(contact_model))
    return None if cache_dir is None else Path(cache_dir) / f"contact-{fp}.json"


def known_contact(design, case, *, cache_dir: Path | None, contact_model: str):
    """The calibrated law of MuJoCo contact ``contact_model`` at ``case``'s load when it needs no calibration run:
    from the cache file ``contact-<fingerprint>.json`` (checked: :func:`read_cached_contact`; a damaged one is
    warned about and calibrated again) or the design's committed calibration (:func:`mbsim.calibrate.contact_for`
    when its fingerprint matches); None when it must be calibrated."""
    from mbsim import calibrate
    from mbsim.builder import ContactParams

    path = _contact_path(design, case, cache_dir, contact_model)
    fields = read_cached_contact(path) if path is not None else None
    if fields is not None:  # the ContactParams fields of the record (it also holds the load and its digest)
        names = {f.name for f in dataclasses.fields(ContactParams)}
        return ContactParams(**{k: v for k, v in fields.items() if k in names})
    options = calibrate.calibration_options(contact_model)
    doc = calibrate.read_calibration(design, options.contact_model)
    if doc is not None and doc.get("fingerprint") == calibrate.fingerprint(design, case, options):
        return calibrate.contact_for(design, case, options=options)
    return None


def keep_contact(contact, design, case, *, cache_dir: Path | None, contact_model: str) -> None:
    """Write ``contact`` as ``cache_dir/contact-<fingerprint>.json`` (checked JSON, atomically:
    :func:`write_cached_contact`; nothing without a cache)."""
    path = _contact_path(design, case, cache_dir, contact_model)
    if path is not None:
        write_cached_contact(path, {"load_torque_N_m": case.load_torque_N_m, **contact.__dict__})
