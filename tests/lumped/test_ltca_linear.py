"""``stiffness_model = "ltca_linear"``: the lumped mesh takes its stiffness and loaded TE from the LTCA (reducer.ltca),
linearised about the load along the line of action."""

from __future__ import annotations

import numpy as np
import pytest

from lumped import model, solve
from reducer import ltca
from reducer.design import load_design
from reducer.gears import InternalPair


@pytest.fixture(scope="module")
def design():
    return load_design()


def test_tables_reproduce_the_ltca_at_the_operating_load(design):
    case = design.case("vp360")
    p = model.build_params(design, case, stiffness_model="ltca_linear")
    cyc = ltca.mesh_cycle(ltca.design_model(design), [case.load_torque_N_m / 3], n_positions=model.LTCA_POSITIONS)
    k = p.k_mesh * p.k_table
    f_op = case.load_torque_N_m / 3 / p.rb1
    # at the LTCA's loaded TE the linearised mesh carries exactly the operating force, with the LTCA's stiffness
    np.testing.assert_allclose(k * (cyc.te[:, 0] - p.te_table), f_op, rtol=1e-12)
    np.testing.assert_allclose(k, cyc.k_tangent[:, 0], rtol=1e-12)
    assert p.k_mesh == pytest.approx(cyc.k_tangent.mean(), rel=1e-12)


def test_slow_run_follows_the_ltca_te(design):
    """Both cranks held (equal load sharing), 20 r/min: the mesh deflection delta = (delta - e) + e of each plate
    follows the LTCA's loaded TE at its mesh phase: RMS difference below 0.1% of the mean TE; at the pair changes
    (kinks of the tangent stiffness) brief transients of the kHz modes reach 1.3%: the peak bound is 2%."""
    case = design.case("vp360").with_changes(input_speed_rad_per_s=20 * 2 * np.pi / 60, duration_s=0.6,
                                             ramp_time_s=0.2)
    res = solve.run(design, case, case_name="slow", stiffness_model="ltca_linear", support_crank="prescribed")
    ds = res.dataset if hasattr(res, "dataset") else res
    p = model.build_params(design, case, stiffness_model="ltca_linear")
    t = ds["time"].values
    sel = t > 0.35
    theta_c = ds["crank_angle"].values[sel]
    cyc = ltca.mesh_cycle(ltca.design_model(design), [case.load_torque_N_m / 3], n_positions=model.LTCA_POSITIONS)
    pair = InternalPair.from_design(design)
    assert pair.base_radius1 == pytest.approx(p.rb1)
    for i in range(3):
        psi = design.plate_gear.teeth * theta_c + design.output_gear.teeth * 2 * np.pi * i / 3
        e = np.array([model.periodic_table(p.te_table, x)[0] for x in psi])
        delta = ds["mesh_deflection"].values[sel, i] + e
        te = np.interp(np.mod(psi, 2 * np.pi), cyc.phase, cyc.te[:, 0], period=2 * np.pi)
        assert np.sqrt(np.mean((delta - te) ** 2)) < 1e-3 * te.mean()
        assert np.max(np.abs(delta - te)) < 0.02 * te.mean()
