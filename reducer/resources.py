"""Where the suite's packaged data and its writable state live.

Packaged data (read-only at run time) ships inside the packages that use it, as data packages mapped from the
repository's folders by ``setup.py``: ``reducer.designs`` <- ``models/designs/`` (the design files),
``reducer.fe_tables`` <- ``models/fe_tables/`` (the FE pair law's tables, :mod:`reducer.fe_law_tables`),
``mbsim.mjcf`` <- ``models/mjcf/`` (the generated models and their contact calibrations), ``comparison.golden`` <-
``tests/golden/`` (the regression statistics). :func:`data_dir` finds them with :mod:`importlib.resources`, the same
way in a wheel and in an editable install (where they are the repository's folders).

Writable state never goes into an installed package: caches (numba's compiled functions, FE tables) go to
:func:`user_cache_dir` (``platformdirs``; ``THREERING_CACHE_DIR`` overrides it). Only the maintainers' commands
that regenerate committed data (``python -m mbsim.calibrate``, ``threering regress --update``, ``python -m fe
pairlaw --write``) write data folders, and only those of a source checkout (:func:`writable_data_dir`).
"""

from __future__ import annotations

import importlib.resources
import os
import site
import sysconfig
from pathlib import Path

from reducer.errors import DesignError

CACHE_ENV = "THREERING_CACHE_DIR"


def data_dir(package: str) -> Path:
    """The folder of data package ``package`` (e.g. ``"reducer.designs"``) as a path on disk."""
    root = importlib.resources.files(package)
    if not isinstance(root, Path):  # a zipped install: the suite reads its data files by path
        raise DesignError(f"the data package {package!r} is not a folder on disk ({root!r}); install threering "
                          "unzipped (pip installs wheels unzipped)")
    return root


def _installed_roots() -> list[Path]:
    roots = {sysconfig.get_paths()[k] for k in ("purelib", "platlib")}
    roots.update(site.getsitepackages())
    user = site.getusersitepackages()
    if isinstance(user, str):
        roots.add(user)
    return [Path(r).resolve() for r in roots if r]


def is_installed_copy(path: Path) -> bool:
    """True when ``path`` lies inside an installation's site-packages (a wheel's copy, not a source checkout)."""
    p = Path(path).resolve()
    return any(p == r or r in p.parents for r in _installed_roots())


def writable_data_dir(package: str, command: str) -> Path:
    """:func:`data_dir` of ``package`` for ``command`` that rewrites it: refused (DesignError) when the folder is an
    installed package's copy (site-packages is never written)."""
    path = data_dir(package)
    if is_installed_copy(path):
        raise DesignError(f"{command} rewrites the committed data of a source checkout; this threering is installed "
                          f"({path} is package data in site-packages, never written): run it from a clone with "
                          "'pip install -e .'")
    return path


def user_cache_dir(*parts: str) -> Path:
    """The suite's cache folder (``THREERING_CACHE_DIR``, else platformdirs' user cache dir of ``threering``), with
    ``parts`` appended (not created here)."""
    base = os.environ.get(CACHE_ENV)
    if not base:
        import platformdirs

        base = platformdirs.user_cache_dir("threering", appauthor=False)
    return Path(base).joinpath(*parts)
