"""The design digest: it follows the design's numbers, not its file's place, and needs nothing heavy."""

from __future__ import annotations

import dataclasses
import math

from reducer.design import load_design
from reducer.digest import design_hash
from tests.conftest import heavy_imports


def test_design_hash_follows_the_content(design):
    changed = dataclasses.replace(design, mesh=dataclasses.replace(design.mesh, mean_stiffness_N_per_m=1e8))
    assert design_hash(design) == design_hash(dataclasses.replace(design, path=None))
    assert design_hash(design) != design_hash(changed)
    assert len(design_hash(design)) == 64 and int(design_hash(design), 16) >= 0


def test_a_cache_key_imports_no_plotting_and_no_solver():
    assert heavy_imports("from reducer.design import load_design\n"
                         "from reducer.digest import design_hash\n"
                         "design_hash(load_design())") == []


def test_every_design_field_is_in_or_out_of_the_fe_law_key():
    """Each field of the design is either one the FE pair law depends on or listed as not (with a reason in
    reducer.digest): a new field must be placed before the key can be trusted."""
    from reducer.design import ReducerDesign
    from reducer.digest import FE_LAW_EXCLUDED, FE_LAW_FIELDS

    top = {f.name for f in dataclasses.fields(ReducerDesign)}
    assert set(FE_LAW_FIELDS) | set(FE_LAW_EXCLUDED) == top
    design = load_design()
    for section in top:
        listed_in, listed_out = FE_LAW_FIELDS.get(section, ()), FE_LAW_EXCLUDED.get(section, ())
        if listed_out == "all":
            assert section not in FE_LAW_FIELDS
            continue
        value = getattr(design, section)
        names = {f.name for f in dataclasses.fields(value) if f.name != "where"}
        assert set(listed_in) | set(listed_out) == names, section
        assert not set(listed_in) & set(listed_out), section


def _changed(design, section, name):
    """``design`` with one field of a section moved a little (a valid design still)."""
    value = getattr(getattr(design, section), name)
    if name == "kind":
        return None
    new = value + 1 if isinstance(value, int) else (value * 1.01 if value else 1e-5)
    if name == "shift":
        new = value + 0.01
    changes = {section: dataclasses.replace(getattr(design, section), **{name: new})}
    if name in ("module_m", "pressure_angle_rad"):  # the two gears share them
        other = "plate_gear" if section == "output_gear" else "output_gear"
        changes[other] = dataclasses.replace(getattr(design, other), **{name: new})
    if name == "teeth" and section == "output_gear":  # keep the tooth difference of a few-tooth-difference pair
        changes["plate_gear"] = dataclasses.replace(design.plate_gear, teeth=design.plate_gear.teeth + 1)
    return dataclasses.replace(design, **changes)


def test_the_fe_law_hash_follows_every_field_the_law_depends_on_and_no_other(design):
    from reducer.digest import FE_LAW_EXCLUDED, FE_LAW_FIELDS, fe_law_design_hash, fe_pair_law_key

    h = fe_law_design_hash(design)
    assert len(h) == 64 and h == fe_law_design_hash(dataclasses.replace(design, path=None, name="copy"))
    for section, names in FE_LAW_FIELDS.items():
        for name in names:
            other = _changed(design, section, name)
            if other is not None:
                assert fe_law_design_hash(other) != h, f"{section}.{name}"
    for section, names in FE_LAW_EXCLUDED.items():
        if isinstance(names, tuple):
            for name in names:
                assert fe_law_design_hash(_changed(design, section, name)) == h, f"{section}.{name}"
    bearing = dataclasses.replace(design.planetary_bearing, radial_clearance_m=7e-6, stiffness_N_per_m=3e8)
    errors = dataclasses.replace(design.tooth_errors, accuracy_grade=6, profile_slope_deviation_m=3e-6)
    mesh = dataclasses.replace(design.mesh, damping_ratio=0.11)
    for other in (dataclasses.replace(design, planetary_bearing=bearing), dataclasses.replace(design, mesh=mesh),
                  dataclasses.replace(design, tooth_errors=errors)):
        assert fe_law_design_hash(other) == h
    opts = {"plane": "stress"}
    assert fe_pair_law_key(design, opts) != fe_pair_law_key(design, {"plane": "strain"})
    assert len(fe_pair_law_key(design, opts)) == 32


def test_plate_zeros_tooth_turn_needs_no_plate_count(design):
    """Why the layout is out of the FE law's key: the law is of plate 0's pair, whose tooth turn gamma_0 does not
    depend on the number of plates (the other plates' turns do, outside the law)."""
    from types import SimpleNamespace

    from reducer.kinematics import plate_tooth_turn

    g1, g2 = design.output_gear, design.plate_gear
    for dz in range(1, 9):
        turns = {plate_tooth_turn(SimpleNamespace(output_gear=g1, plate_gear=SimpleNamespace(teeth=g1.teeth + dz),
                                                  layout=SimpleNamespace(n_plates=n)), 0) for n in range(1, 7)}
        assert len(turns) == 1, dz
    assert plate_tooth_turn(design, 0) in (0.0, math.pi / g2.teeth)
