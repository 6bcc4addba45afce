"""Digests of design data: the key that caches, goldens and reports share, with nothing heavy imported.

A cache key must not import matplotlib or a solver to be computed, so the digest lives here, below every user.
"""

from __future__ import annotations

import dataclasses
import hashlib


def design_hash(design) -> str:
    """sha256 (hex) of the design's full content (the dataclass repr, its file path left out: the same numbers give
    the same digest wherever the file lies): a cache key, the goldens' and the reports' ``design_sha256``."""
    return hashlib.sha256(repr(dataclasses.replace(design, path=None)).encode()).hexdigest()


def fe_pair_law_key(design, options: dict) -> str:
    """Key (32 hex digits) of a design's FE pair-law tables (:mod:`reducer.fe_tables`): sha256 of the design's
    content (:func:`design_hash`) and ``options``, the plain-JSON FE options that made them (2-D model, mesh, the
    law's samples, the FE code's version). No library version enters it, so a wheel without scikit-fem or gmsh finds
    the committed tables; the FE's own cache (``fe.body``) keys its bodies by those versions too."""
    import json

    doc = {"design_sha256": design_hash(design), "fe_options": options}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]
