"""The FE-informed pair law (fe.pairlaw -> reducer compliance_model = "fe"): its tables and the analytic LTCA with
it against the FE-LTCA (slow: each design's FE tables and pair law take 30-90 s the first time, then come from the
session's cache); the FE-LTCA's own mesh convergence."""

from __future__ import annotations

import numpy as np
import pytest

from fe import ltca as fl
from fe import pairlaw
from fe.body import BodyOptions
from fe.mesh import MeshOptions
from reducer import ltca as altca
from reducer.design import load_design, shipped_designs

pytestmark = pytest.mark.slow

DESIGNS = [p.name for p in shipped_designs()]
POSITIONS = 8  # per mesh cycle, and the pair law's phases per pitch (docs/fe-validation.md: 16, the same numbers)


@pytest.fixture(scope="module")
def laws(fe_model_of):
    return {name: pairlaw.pair_law(fe_model_of(name), n_phase=POSITIONS) for name in DESIGNS}


def test_pair_law_tables_are_physical(fe_model_of, laws):
    """Every position's single-pair approach grows with the load and faster than linearly (a stiffening
    contact: the near-conformal contact spreads), its compliance within a factor of three of the potential-energy
    pair; the coupling is symmetric where both pairs' FE load distributions weight it (Maxwell-Betti)."""
    for name, law in laws.items():
        assert np.all(np.diff(law.approach, axis=1) > 0)
        secant = law.approach / law.loads[None, :]
        assert np.all(secant[:, -1] < secant[:, 0])  # stiffer at the higher load
        model = fe_model_of(name).analytic
        k_pe = altca.single_pair_stiffness(model)
        mid = secant[:, 4]  # 1000 N
        assert np.all((mid * k_pe > 1 / 3) & (mid * k_pe < 3)), (name, mid * k_pe)
        K = law.coupling[0, 0]  # drive-drive
        assert np.allclose(K, np.swapaxes(K, 1, 2), rtol=1e-9, atol=1e-9 * np.abs(K).max())
        assert np.abs(K).max() < secant[:, 0].min()  # the far field is below any pair's own (low-load) compliance


@pytest.mark.parametrize("name", DESIGNS)
def test_ltca_with_the_fe_pair_law_agrees_with_the_fe_ltca(fe_model_of, laws, name):
    """The analytic LTCA with compliance_model = "fe" against the FE-LTCA over one mesh cycle at 275-1650 N m:
    loaded TE, secant and tangent mesh stiffness within 2% (measured < 0.5% at 16 positions, docs/fe-validation.md)
    and the TE mesh band (root sum square of the first three mesh-order lines) within 10% (measured 0.1-6.1%);
    the potential-energy LTCA is 20-57% off (the gap this law closes)."""
    model = fe_model_of(name)
    design = load_design(next(p for p in shipped_designs() if p.name == name))
    per_plate = np.array(fl.COMPARISON_TORQUES_NM) / design.layout.n_plates
    fe = fl.mesh_cycle(model, per_plate, n_positions=POSITIONS)
    an = altca.mesh_cycle(model.analytic, per_plate, n_positions=POSITIONS, compliance_model="fe",
                          fe_law=laws[name])
    pe = altca.mesh_cycle(model.analytic, per_plate, n_positions=POSITIONS)
    for b in range(len(per_plate)):
        for x_fe, x_an, x_pe in ((fe.te, an.te, pe.te), (fe.k_secant, an.k_secant, pe.k_secant),
                                 (fe.k_tangent, an.k_tangent, pe.k_tangent)):
            assert np.mean(x_an[:, b]) == pytest.approx(np.mean(x_fe[:, b]), rel=0.02)
            assert abs(np.mean(x_pe[:, b]) / np.mean(x_fe[:, b]) - 1) > 0.15
        band_fe = np.sqrt(np.nansum(fl.mesh_order_lines(fe.te[:, b]) ** 2))
        band_an = np.sqrt(np.nansum(fl.mesh_order_lines(an.te[:, b]) ** 2))
        assert band_an == pytest.approx(band_fe, rel=0.10)
        assert np.abs(an.pairs[:, b] - fe.pairs[:, b]).max() <= 1
    # the per-step forces with the law (what the lumped mesh and the involute contact would evaluate) carry the
    # LTCA's torque at its solved pose
    a = model.analytic
    for th in an.theta_c[:3]:
        sol = altca.solve_position_fe(a, laws[name], th, per_plate[2])
        plates = np.array([[a.a_w * np.cos(th), a.a_w * np.sin(th), a.gamma0]])
        out = altca.static_mesh_forces_fe(a.geometry, laws[name], 0.0, 0.0, a.ratio * th + sol.dtheta, plates,
                                          altca.PAIR_WINDOW_TEETH)
        assert out[0, 2] == pytest.approx(-per_plate[2], rel=1e-8)


def test_fe_ltca_mesh_convergence(fe_model_of):
    """Halving the flank elements (160 -> 80 um) changes the FE-LTCA's loaded TE and tangent stiffness by at most
    2% (measured < 0.3% and < 0.6%) at two positions and four loads of the shipped design."""
    name = DESIGNS[0]
    coarse = fe_model_of(name)
    fine = fe_model_of(name, options=BodyOptions(mesh=MeshOptions(flank_size_m=80e-6)))
    T = np.array(fl.COMPARISON_TORQUES_NM) / 3
    for frac in (0.0, 0.5):
        th = frac * 2 * np.pi / coarse.analytic.z2
        a, b = fl.solve_position(coarse, th, T), fl.solve_position(fine, th, T)
        assert b.te == pytest.approx(a.te, rel=0.02)
        assert b.k_tangent == pytest.approx(a.k_tangent, rel=0.02)


@pytest.mark.parametrize("name", DESIGNS)
def test_committed_tables_are_todays_fe(fe_model_of, name):
    """models/fe_tables (what the solvers read without the FE) holds the pair law the FE computes now, with the
    FE's default options: identical (1e-9) with the scikit-fem and gmsh versions that wrote it, within the FE's
    mesh convergence (0.1%, docs/fe-validation.md) with others (another mesher version meshes differently)."""
    import gmsh
    import skfem

    from reducer import fe_law_tables as ft

    design = load_design(next(p for p in shipped_designs() if p.name == name))
    index = ft.read_index()
    assert index["options"] == pairlaw.law_options()
    entry = index["tables"][ft.key_of(design)]
    assert entry["design"] == design.name
    same = (entry["skfem"], entry["gmsh"]) == (skfem.__version__, gmsh.__version__)
    fe_model_of(name)  # the bodies into the session's cache
    assert pairlaw.packaged_difference(design) <= (1e-9 if same else 1e-3)
