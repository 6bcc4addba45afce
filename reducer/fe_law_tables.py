"""The FE-informed tooth-pair law's tables (``compliance_model = "fe"``) committed as package data, so that a clean
clone or a wheel without the optional extra ``[fe]`` (scikit-fem, gmsh) evaluates the law without the FE.

Package data ``reducer.fe_tables`` <- ``models/fe_tables/`` (setup.py; :func:`reducer.resources.data_dir`):

* ``index.json``: ``{"format", "options": the FE options the tables are made with, "tables": {key: {"design",
  "design_sha256", "fe_law_design_sha256", "skfem", "gmsh", "fe_tables_digest"}}}``, written by the maintainers'
  ``python -m fe pairlaw --write`` (``fe.pairlaw.write_packaged``) from the FE's defaults (``design_sha256``: the
  whole design that wrote it, a record; ``fe_law_design_sha256``: the part of it in the key);
* ``pairlaw-<key>.npz``: the arrays of :class:`reducer.compliance.FEPairLaw` and a ``meta`` entry naming the key.

``key`` = :func:`reducer.digest.fe_pair_law_key` of the design and those options: a digest of only the fields the
law depends on (:data:`reducer.digest.FE_LAW_FIELDS`: both gears' tooth geometry, face widths and body radii, the
material's elastic constants), so a design that differs in a bearing, a mass, the mesh's springs, a tooth error or
a case (a Monte Carlo sample, a sweep, an edited copy) finds the shipped design's table, and one whose teeth, bodies
or elastic constants differ in any digit has none here and is told how to compute one. The file name is built from
the key (32 hex digits), never read from a file.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from reducer.compliance import FEPairLaw, check_compliance_model, fe_pair_law
from reducer.digest import fe_pair_law_key
from reducer.errors import CorruptFileError, DesignError
from reducer.io import read_npz_with_meta
from reducer.resources import data_dir

PACKAGE = "reducer.fe_tables"
FORMAT = "threering-fe-tables-1"
TABLE_FORMAT = "threering-fe-pairlaw-packaged-1"
_KEY = re.compile(r"[0-9a-f]{32}")


def folder() -> Path:
    """The package data folder of the committed tables."""
    return data_dir(PACKAGE)


def read_index(root: Path | None = None) -> dict:
    """``index.json`` of the committed tables (an empty index when there is none yet)."""
    path = (folder() if root is None else root) / "index.json"
    if not path.is_file():
        return {"format": FORMAT, "options": None, "tables": {}}
    try:
        index = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise CorruptFileError(f"{str(path)!r} is unreadable ({type(exc).__name__})") from None
    if not isinstance(index, dict) or index.get("format") != FORMAT or not isinstance(index.get("tables"), dict):
        raise CorruptFileError(f"{str(path)!r} is not an index of FE pair-law tables (format {FORMAT})")
    return index


def table_path(key: str, root: Path | None = None) -> Path:
    if not isinstance(key, str) or not _KEY.fullmatch(key):
        raise DesignError(f"FE pair-law key {key!r} is not allowed; must be 32 hex digits")
    return (folder() if root is None else root) / f"pairlaw-{key}.npz"


def key_of(design, options: dict | None = None, root: Path | None = None) -> str:
    """The key of ``design``'s tables with ``options`` (default: the index's, the FE's defaults)."""
    if options is None:
        options = read_index(root)["options"]
        if options is None:
            raise DesignError("no FE pair-law tables are committed (models/fe_tables/index.json missing): run "
                              "'python -m fe pairlaw --write' in a checkout with the extra [fe]")
    return fe_pair_law_key(design, options)


def has_packaged(design, options: dict | None = None, root: Path | None = None) -> bool:
    try:
        return table_path(key_of(design, options, root), root).is_file()
    except DesignError:
        return False


def load_arrays(path: Path, key: str) -> dict:
    """The arrays of a committed table, checked to be the table its name says (CorruptFileError otherwise)."""
    meta, data = read_npz_with_meta(path, "FE pair-law table")
    if meta.get("format") != TABLE_FORMAT or meta.get("key") != key:
        raise CorruptFileError(f"FE pair-law table {str(path)!r} is not the table its name says")
    return data


def packaged_fe_pair_law(design, options: dict | None = None, root: Path | None = None) -> FEPairLaw:
    """The committed :class:`reducer.compliance.FEPairLaw` of ``design`` (FE options: the index's unless given);
    DesignError naming the design and the key, with the command that computes it, when none is committed."""
    key = key_of(design, options, root)
    path = table_path(key, root)
    if not path.is_file():
        raise DesignError(f"design {design.name!r}: no committed FE pair-law table for its tooth geometry, "
                          f"body radii and elastic constants and the FE options (key {key}); compute it with "
                          "'python -m fe pairlaw --design PATH' (the extra [fe]; cached), or '--write' in a "
                          "checkout to commit it")
    return fe_pair_law(load_arrays(path, key))


def pair_law_of(design, compliance_model: str | None = None) -> FEPairLaw | None:
    """The FE pair law the solvers evaluate for ``compliance_model`` (None: the default,
    :data:`reducer.compliance.DEFAULT_COMPLIANCE_MODEL`): the design's committed law for ``"fe"``, None for
    ``"potential_energy"`` (the potential-energy compliance of :func:`reducer.ltca.design_model`). A design with no
    committed table under ``"fe"`` is refused in one line naming it, the command that computes tables and the
    other choice."""
    if check_compliance_model(compliance_model) != "fe":
        return None
    if not has_packaged(design):
        raise DesignError(f"design {design.name!r}: compliance_model 'fe' needs its FE pair-law tables and none are "
                          "committed for its tooth geometry, body radii and elastic constants; compute them with "
                          "'python -m fe pairlaw --design PATH --write' (the extra [fe]) or choose compliance_model "
                          "'potential_energy'")
    return packaged_fe_pair_law(design)
