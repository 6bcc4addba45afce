"""Digests of design data: the key that caches, goldens and reports share, with nothing heavy imported.

A cache key must not import matplotlib or a solver to be computed, so the digest lives here, below every user.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json


def design_hash(design) -> str:
    """sha256 (hex) of the design's full content (the dataclass repr, its file path left out: the same numbers give
    the same digest wherever the file lies): a cache key, the goldens' and the reports' ``design_sha256``."""
    return hashlib.sha256(repr(dataclasses.replace(design, path=None)).encode()).hexdigest()


_GEAR_FE_FIELDS = ("kind", "teeth", "module_m", "shift", "addendum_coefficient", "clearance_coefficient",
                   "pressure_angle_rad", "face_width_m", "tip_shortening_m", "tip_rounding_radius_m", "body_radius_m")

FE_LAW_FIELDS: dict[str, tuple[str, ...]] = {
    "output_gear": _GEAR_FE_FIELDS,
    "plate_gear": _GEAR_FE_FIELDS,
    "material": ("youngs_modulus_Pa", "poisson_ratio"),
}
"""The design fields the FE pair law's tables depend on (docs/fe-validation.md section 4, "What the tables depend
on"): both gears' tooth geometry (it sets the profiles, the centre distance, the ratio and the plate's tooth turn),
their face widths (the 2-D bodies' thickness: the smaller one) and body radii (where the FE bodies are held), and the
material's elastic constants. Every other field is listed in :data:`FE_LAW_EXCLUDED` with the reason."""

FE_LAW_EXCLUDED: dict[str, tuple[str, ...] | str] = {
    "output_gear": ("mass_kg", "inertia_kg_m2"),
    "plate_gear": ("mass_kg", "inertia_kg_m2"),
    "material": ("density_kg_per_m3",),
    "layout": "all",  # plate 0's tooth turn gamma_0 does not depend on n_plates; the pair law is per plate
    "tooth_errors": "all",  # the law is the perfect teeth's compliance; the errors enter the LTCA as gaps
    "output_bearing": "all",
    "planetary_bearing": "all",
    "crankshaft": "all",
    "mesh": "all",  # the lumped mesh's springs and damping: not the LTCA's tooth pair
    "cases": "all",
    "name": "all",
    "source": "all",
    "path": "all",
}
"""The design fields the FE pair law's tables do not depend on ("all": the whole section)."""


def fe_law_design_hash(design) -> str:
    """sha256 (hex) of the design fields the FE pair law depends on (:data:`FE_LAW_FIELDS`), each value's repr as
    :func:`design_hash` takes it: equal for two designs that differ only in bearings, masses, the mesh's springs,
    tooth errors or cases (a Monte Carlo sample of those, a sweep, an edited copy), different when a tooth, a body
    radius or the material's elastic constants differ."""
    doc = {section: {name: repr(getattr(getattr(design, section), name)) for name in names}
           for section, names in FE_LAW_FIELDS.items()}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def fe_pair_law_key(design, options: dict) -> str:
    """Key (32 hex digits) of a design's FE pair-law tables (:mod:`reducer.fe_law_tables`): sha256 of the fields
    the law depends on (:func:`fe_law_design_hash`) and ``options``, the plain-JSON FE options that made them (2-D
    model, mesh, the law's samples, the FE code's version). No library version enters it, so a wheel without
    scikit-fem or gmsh finds the committed tables; the FE's own cache (``fe.body``) keys its bodies by those versions
    too."""
    doc = {"fe_law_design_sha256": fe_law_design_hash(design), "fe_options": options}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]
