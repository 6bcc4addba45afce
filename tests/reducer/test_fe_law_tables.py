"""The FE pair law's committed tables (reducer.fe_law_tables, package data reducer.fe_tables): found for both shipped
designs without the FE, the law they hold reproduces the FE-LTCA, and a design or file they do not belong to is
refused."""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest

from reducer import fe_law_tables as ft
from reducer import ltca
from reducer.design import load_design, shipped_designs
from reducer.errors import CorruptFileError, DesignError

# The FE-LTCA (fe/, 160 um flank elements, plane stress, 16 positions) at 1100 N m: docs/fe-validation.md section 3,
# the "FE" rows (python -m fe ltca / threering ltca --compliance fe): loaded TE mean (um), secant k (N/m)
FE_LTCA_1100 = {"aerospace_three_ring": (21.52, 2.879e8), "compact_z80_z82": (30.81, 2.111e8)}


@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_committed_law_reproduces_the_fe_ltca(path):
    """The analytic LTCA with the committed law lies on the FE-LTCA (docs: within 0.4% on TE and stiffness; 1% here,
    with 16 positions as there), and the potential-energy LTCA does not (22-57% off: the law is what closes it)."""
    design = load_design(path)
    law = ft.packaged_fe_pair_law(design)
    model = ltca.design_model(design)
    torque = 1100.0 / design.layout.n_plates
    cyc = ltca.mesh_cycle(model, [torque], n_positions=16, compliance_model="fe", fe_law=law)
    te = float(cyc.te[:, 0].mean() * 1e6)
    k_sec = float(np.mean(torque / model.rb1 / (cyc.te[:, 0] - cyc.te0)))
    te_fe, k_fe = FE_LTCA_1100[design.name]
    assert te == pytest.approx(te_fe, rel=0.01)
    assert k_sec == pytest.approx(k_fe, rel=0.01)
    pe = ltca.mesh_cycle(model, [torque], n_positions=16)
    assert abs(pe.te[:, 0].mean() * 1e6 / te_fe - 1) > 0.15


def test_found_without_the_fe_extra():
    """A wheel without scikit-fem and gmsh reads the committed tables (both blocked from import here)."""
    code = ("import sys; sys.modules['gmsh'] = None; sys.modules['skfem'] = None\n"
            "from reducer.design import load_design, shipped_designs\n"
            "from reducer.fe_law_tables import packaged_fe_pair_law\n"
            "for p in shipped_designs(): print(packaged_fe_pair_law(load_design(p)).approach.shape)\n"
            "assert 'fe' not in sys.modules\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert len(out.stdout.split()) >= 2 * len(shipped_designs())


def test_a_changed_design_has_no_table_and_is_told_how():
    design = load_design(shipped_designs()[0])
    bore = dataclasses.replace(design.output_gear, body_radius_m=design.output_gear.body_radius_m * 1.1)
    other = dataclasses.replace(design, output_gear=bore)
    assert ft.has_packaged(design) and not ft.has_packaged(other)
    with pytest.raises(DesignError, match=r"no committed FE pair-law table .*python -m fe pairlaw"):
        ft.packaged_fe_pair_law(other)


def _arrays_equal(a, b) -> bool:
    return all(np.array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f))) for f in a._fields)


@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_a_design_that_keeps_its_teeth_finds_the_shipped_table(path):
    """What the law does not depend on (docs/fe-validation.md section 4: bearings, masses, the mesh's springs, the
    cases, the tooth errors, which enter the LTCA as gaps) leaves the key alone: a Monte Carlo sample, a sweep or an
    edited copy reads the shipped design's table, the same arrays."""
    design = load_design(path)
    nominal = ft.packaged_fe_pair_law(design)
    bearing = dataclasses.replace(design.planetary_bearing, radial_clearance_m=design.planetary_bearing.
                                  radial_clearance_m + 7e-6)
    gear = dataclasses.replace(design.output_gear, mass_kg=design.output_gear.mass_kg * 1.2)
    name, case = next(iter(design.cases.items()))
    cases = dict(design.cases, **{name: case.with_changes(input_speed_rad_per_s=case.input_speed_rad_per_s * 0.7)})
    z2 = design.plate_gear.teeth
    errors = dataclasses.replace(design.tooth_errors, plate_pitch_deviations_m=tuple(
        4e-6 * math.sin(2 * math.pi * 3 * k / z2) for k in range(z2)))
    edited = {"bearing clearance": dataclasses.replace(design, planetary_bearing=bearing),
              "mass": dataclasses.replace(design, output_gear=gear),
              "case": dataclasses.replace(design, cases=cases, name="my_copy"),
              "tooth errors": dataclasses.replace(design, tooth_errors=errors)}
    for what, other in edited.items():
        assert ft.key_of(other) == ft.key_of(design), what
        assert _arrays_equal(ft.packaged_fe_pair_law(other), nominal), what


@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_a_design_with_other_teeth_or_material_is_refused_in_one_line(path):
    design = load_design(path)
    g1, g2 = design.output_gear, design.plate_gear
    module = dict(output_gear=dataclasses.replace(g1, module_m=g1.module_m * 1.01),
                  plate_gear=dataclasses.replace(g2, module_m=g2.module_m * 1.01))
    edited = {"module": dataclasses.replace(design, **module),
              "face width": dataclasses.replace(design, plate_gear=dataclasses.replace(
                  g2, face_width_m=g2.face_width_m * 0.9)),
              "profile shift": dataclasses.replace(design, output_gear=dataclasses.replace(g1, shift=g1.shift + 0.01)),
              "Young's modulus": dataclasses.replace(design, material=dataclasses.replace(
                  design.material, youngs_modulus_Pa=design.material.youngs_modulus_Pa * 1.01))}
    for what, other in edited.items():
        assert not ft.has_packaged(other), what
        with pytest.raises(DesignError) as err:
            ft.packaged_fe_pair_law(other)
        msg = str(err.value)
        assert "\n" not in msg and repr(design.name) in msg and "python -m fe pairlaw" in msg, what
        with pytest.raises(DesignError, match=r"python -m fe pairlaw --design PATH --write"):
            ft.pair_law_of(other, "fe")


def test_the_index_records_the_hash_in_the_key():
    """index.json keeps the whole design's digest (a record) and the digest of the fields in the key; the key is
    the FE options' and that digest's."""
    from reducer.digest import fe_law_design_hash

    index = ft.read_index()
    for path in shipped_designs():
        design = load_design(path)
        entry = index["tables"][ft.key_of(design)]
        assert entry["design"] == design.name
        assert entry["fe_law_design_sha256"] == fe_law_design_hash(design)


def test_a_damaged_or_misnamed_table_is_refused(tmp_path):
    design = load_design(shipped_designs()[0])
    key = ft.key_of(design)
    shutil.copy(ft.folder() / "index.json", tmp_path / "index.json")
    target = ft.table_path(key, tmp_path)
    target.write_bytes(b"not a table")
    with pytest.raises(CorruptFileError, match="unreadable"):
        ft.packaged_fe_pair_law(design, root=tmp_path)
    other = load_design(shipped_designs()[1])
    shutil.copy(ft.table_path(ft.key_of(other)), target)  # another design's table under this one's name
    with pytest.raises(CorruptFileError, match="not the table its name says"):
        ft.packaged_fe_pair_law(design, root=tmp_path)
    with pytest.raises(DesignError, match="32 hex digits"):
        ft.table_path("../../etc/passwd")
