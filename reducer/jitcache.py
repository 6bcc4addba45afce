"""numba's on-disk caches of the suite, keyed on every compiled source of the suite, not only the function's own file.

numba keeps a cached compiled function until the source file that defines it changes. But a cached function of
this suite compiles in the functions it calls from other files (``mbsim.contacts.involute_kernel.records`` inlines
``mbsim.measures.measure_row`` and the tooth-pair functions of ``reducer.tooth_contact``), so an edit, a
``git pull`` or a checkout that changes only such a callee would leave the stale machine code in use: wrong
results, or a crash when the data layout changed (a checkout of an earlier commit over newer caches makes
``threering compare`` crash that way).

:func:`install` puts two cache locators in front of numba's own for the files of ``reducer/``, ``mbsim/`` and
``lumped/``: numba's ``NUMBA_CACHE_DIR`` locator when that is set, else one that keeps the caches in the suite's user
cache folder (:func:`reducer.resources.user_cache_dir`, ``numba/``; never beside the sources, which may be an
installed package's read-only copy), each with a source stamp that adds :func:`compiled_sources_digest`, a sha256
over every source file of those packages that uses numba. Any change to one of them makes numba find the index stale
and compile afresh (once). The cache path of a file carries a digest of its folder (numba's
``get_suitable_cache_subpath``), so two checkouts do not share entries, under a folder named by the sources' digest
(``src-<16 hex digits>``), so that sources of another version never read an index written by this one: numba
unpickles an index's signatures before it compares its stamp, and a signature naming a type of a module that the
other version lacks (a checkout of an earlier commit over a later one's caches) raised ModuleNotFoundError from every
cached function instead of compiling afresh. :func:`install` keeps the :data:`KEEP_VERSIONS` most recently used of
those folders in the suite's user cache folder and deletes the older ones (only ``src-*`` folders there: the
suite's own). Files outside the suite keep numba's own
locators. Every module that caches compiled functions calls :func:`install` before its first ``cache=True``
decorator (the locator is chosen at decoration).
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
from pathlib import Path

from numba.core import caching

from reducer.resources import user_cache_dir

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("reducer", "mbsim", "lumped")


def _suite_file(py_file: str) -> bool:
    try:
        rel = Path(py_file).resolve().relative_to(ROOT)
    except ValueError:
        return False
    return len(rel.parts) > 1 and rel.parts[0] in PACKAGES


def sources_digest(root: Path, packages=None) -> str:
    """sha256 (hex) over the relative path and the content of every ``.py`` file under ``root / package`` that
    mentions numba (the files whose functions compiled code can call); ``packages`` None: :data:`PACKAGES`."""
    h = hashlib.sha256()
    for package in PACKAGES if packages is None else packages:
        for path in sorted((root / package).rglob("*.py")):
            data = path.read_bytes()
            if b"numba" in data:
                h.update(path.relative_to(root).as_posix().encode())
                h.update(b"\0")
                h.update(data)
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def compiled_sources_digest() -> str:
    """:func:`sources_digest` of the suite, read once per process."""
    return sources_digest(ROOT)


KEEP_VERSIONS = 8
"""Source versions whose caches the suite's user cache folder keeps at least (:func:`prune_versions`)."""
KEEP_RECENT_S = 24 * 3600.0
"""A version's folder used within this many seconds is kept whatever the count (another process may be using it)."""


def version_folder() -> str:
    """The folder of this version's caches (``src-`` and 16 hex digits of :func:`compiled_sources_digest`)."""
    return "src-" + compiled_sources_digest()[:16]


class _SuiteStamp:
    """The source stamp of numba's locator plus the digest of the suite's compiled sources."""

    def get_source_stamp(self):
        return (super().get_source_stamp(), compiled_sources_digest())

    @classmethod
    def from_function(cls, py_func, py_file):
        if not _suite_file(py_file):
            return None
        return super().from_function(py_func, py_file)


# numba's names (public since 0.60; with a leading underscore before)
_CACHE_IMPL = getattr(caching, "CacheImpl", None) or caching._CacheImpl
_USER_LOCATOR = getattr(caching, "UserProvidedCacheLocator", None) or caching._UserProvidedCacheLocator


class SuiteUserProvidedCacheLocator(_SuiteStamp, _USER_LOCATOR):
    """numba's ``NUMBA_CACHE_DIR`` locator with the suite's stamp, in this version's folder there
    (``threering-`` and :func:`version_folder`)."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._cache_path = os.path.join(os.path.dirname(self._cache_path), "threering-" + version_folder(),
                                        os.path.basename(self._cache_path))


class SuiteUserCacheLocator(_SuiteStamp, _USER_LOCATOR):
    """The suite's user cache folder (``numba/`` in :func:`reducer.resources.user_cache_dir`) with the suite's
    stamp: numba's ``NUMBA_CACHE_DIR`` locator pointed there."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(user_cache_dir("numba") / version_folder() / self.get_suitable_cache_subpath(py_file))

    @classmethod
    def from_function(cls, py_func, py_file):
        if not _suite_file(py_file):
            return None
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()
        except OSError:
            return None  # not writable: numba's own locators next
        return self


def prune_versions(folder: Path, keep: int = KEEP_VERSIONS, *, recent_s: float = KEEP_RECENT_S,
                   now: float | None = None) -> list[Path]:
    """Delete the ``src-*`` folders of ``folder`` beyond this version's and the ``keep`` - 1 others used last (by
    modification time) that were not used within ``recent_s`` seconds of ``now`` (default: the time now); returns
    those deleted."""
    import time

    try:
        versions = [(d, d.stat().st_mtime) for d in folder.iterdir() if d.is_dir() and d.name.startswith("src-")]
    except OSError:
        return []
    now = time.time() if now is None else now
    current = version_folder()
    others = sorted(((d, t) for d, t in versions if d.name != current), key=lambda dt: dt[1], reverse=True)
    gone = [d for d, t in others[max(keep - 1, 0):] if now - t > recent_s]
    for d in gone:
        shutil.rmtree(d, ignore_errors=True)
    return gone


def install() -> None:
    """Put the suite's locators first in numba's list (once per process; numba's order otherwise kept); the first
    time, prune the suite's user cache folder to the :data:`KEEP_VERSIONS` versions used last."""
    locators = _CACHE_IMPL._locator_classes
    if SuiteUserCacheLocator not in locators:
        locators[0:0] = [SuiteUserProvidedCacheLocator, SuiteUserCacheLocator]
        folder = user_cache_dir("numba") / version_folder()
        try:
            folder.mkdir(parents=True, exist_ok=True)
            os.utime(folder)  # used now: the pruning keeps the versions used last
        except OSError:
            return
        prune_versions(folder.parent)
