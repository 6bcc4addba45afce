"""The quasi-static reference: balances, cyclic symmetry, closed forms (tolerances stated per test)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comparison.statics import solve_statics
from reducer.gears import InternalPair
from reducer.kinematics import line_of_action, plate_centre, speed_ratio

RTOL = 1e-9  # a direct linear solve of a well-conditioned 13 x 13 system: round-off only


@pytest.fixture(scope="module")
def case(design):
    return design.case("vp360")


@pytest.fixture(scope="module")
def statics(design, case):
    return solve_statics(design, case, n_angles=72)


def test_torque_balance_at_the_output(design, case, statics):
    rb1 = InternalPair.from_design(design).base_radius1
    total = rb1 * statics.mesh_force.sum(axis=1)
    np.testing.assert_allclose(total, case.load_torque_N_m, rtol=RTOL)


def test_force_balance_of_the_output(statics):
    residual = statics.mesh_force_vector.sum(axis=1) + statics.bearing_force["output"]
    scale = statics.mesh_force.max()
    assert np.abs(residual).max() < RTOL * scale


def test_force_and_moment_balance_of_each_plate(design, case, statics):
    pair = InternalPair.from_design(design)
    lb = design.layout.bearing_offset_m
    m, e, w = design.plate_gear.mass_kg, pair.centre_distance, case.input_speed_rad_per_s
    scale = statics.mesh_force.max()
    for j, theta in enumerate(statics.crank_angle):
        for i in range(design.layout.n_plates):
            f_in = statics.bearing_force[f"n{i + 1}_input"][j]
            f_sup = statics.bearing_force[f"n{i + 1}_support"][j]
            f_mesh = -statics.mesh_force_vector[j, i]  # force on the plate
            centre = plate_centre(design, theta, i)
            inertia = m * w**2 * centre / np.linalg.norm(centre) * e  # d'Alembert force of the translation
            assert np.abs(f_in + f_sup + f_mesh + inertia).max() < RTOL * scale
            loa = line_of_action(design, float(theta), i)
            moment_mesh = -loa.arm_plate * statics.mesh_force[j, i]  # F r_b2 on the plate
            moment = moment_mesh + lb * f_in[1] - lb * f_sup[1]
            assert abs(moment) < RTOL * scale * lb


def test_free_support_crank_carries_no_moment(design, statics):
    e = InternalPair.from_design(design).centre_distance
    n = design.layout.n_plates
    for j, theta in enumerate(statics.crank_angle):
        moment = 0.0
        for i in range(n):
            phi = theta + 2 * math.pi * i / n
            pin = e * np.array([math.cos(phi), math.sin(phi)])
            f_on_pin = -statics.bearing_force[f"n{i + 1}_support"][j]
            moment += pin[0] * f_on_pin[1] - pin[1] * f_on_pin[0]
        assert abs(moment) < RTOL * statics.mesh_force.max() * e


def test_input_torque_equals_virtual_work(design, case, statics):
    """Lossless mechanism: T_in omega_c = T omega_w, so T_in = |z2 - z1| / z1 T at every crank angle."""
    expected = case.load_torque_N_m * abs(speed_ratio(design))
    np.testing.assert_allclose(statics.input_torque, expected, rtol=1e-8)


def test_cyclic_symmetry_of_the_plates(design, case):
    """Plate i at theta equals plate 0 at theta + 2 pi i / N.

    The bearing holes of every plate lie along x whatever the crank angle, so the mechanism at
    theta + 2 pi / N is the one at theta with the plates relabelled: the vectors are equal, not rotated.
    """
    n = design.layout.n_plates
    theta = np.array([0.0, 0.3, 1.7, 4.0])
    base = solve_statics(design, case, crank_angles=theta)
    scale = base.mesh_force.max()
    for i in range(1, n):
        shifted = solve_statics(design, case, crank_angles=theta + 2 * math.pi * i / n)
        np.testing.assert_allclose(base.mesh_force[:, i], shifted.mesh_force[:, 0], rtol=0, atol=RTOL * scale)
        for side in ("input", "support"):
            np.testing.assert_allclose(
                base.bearing_force[f"n{i + 1}_{side}"], shifted.bearing_force[f"n1_{side}"], rtol=0, atol=RTOL * scale
            )
        np.testing.assert_allclose(base.bearing_force["output"], shifted.bearing_force["output"], atol=RTOL * scale)


def test_mean_mesh_force_is_the_closed_form(any_design):
    case = next(iter(any_design.cases.values()))
    s = solve_statics(any_design, case, n_angles=48)
    rb1 = InternalPair.from_design(any_design).base_radius1
    expected = case.load_torque_N_m / (any_design.layout.n_plates * rb1)
    if case.gravity_m_per_s2 == 0:
        np.testing.assert_allclose(s.mean_mesh_force, expected, rtol=RTOL)
    np.testing.assert_allclose(s.closed_form_mean_mesh_force, expected, rtol=RTOL)
    assert np.all(s.mesh_force > 0), "every mesh must stay in compression under the load alone"


def test_linear_in_the_load(design, case):
    a = solve_statics(design, case, n_angles=12, include_inertia=False)
    b = solve_statics(design, case.with_changes(load_torque_N_m=2 * case.load_torque_N_m), n_angles=12,
                      include_inertia=False)
    np.testing.assert_allclose(b.mesh_force, 2 * a.mesh_force, rtol=RTOL)


def test_share_follows_the_support_crank_stiffness(design, case):
    """The crank-angle variation comes from the free support crank: stiffer plate bearings do not remove it,
    but a mesh much softer than the bearings makes the share equal (the meshes dominate the compliance)."""
    import dataclasses

    soft = dataclasses.replace(
        design, mesh=dataclasses.replace(design.mesh, mean_stiffness_N_per_m=design.mesh.mean_stiffness_N_per_m * 1e-3)
    )
    s_soft = solve_statics(soft, case, n_angles=36, include_inertia=False)
    s = solve_statics(design, case, n_angles=36, include_inertia=False)
    assert np.ptp(s_soft.load_sharing) < 0.01 * np.ptp(s.load_sharing)


def test_held_support_crank_shares_the_load_equally(design, case):
    """With both cranks held, each plate's compliance along its line of action, 1/(2k) + r_b2^2/(2 k l_b^2), does
    not depend on the direction: the N meshes share the load equally at every crank angle, the output bearing
    carries nothing, and the input and support bearings carry the same mean load."""
    s = solve_statics(design, case, n_angles=36, include_inertia=False, support_crank="fixed")
    np.testing.assert_allclose(s.load_sharing, 1.0, atol=1e-9)
    assert np.abs(s.bearing_force["output"]).max() < RTOL * s.mesh_force.max()
    loads = s.mean_bearing_load()
    assert loads["n1_input"] == pytest.approx(loads["n1_support"], rel=1e-9)


def test_unknown_support_mode_is_refused(design, case):
    from reducer.errors import DesignError

    with pytest.raises(DesignError, match="support_crank"):
        solve_statics(design, case, n_angles=4, support_crank="loose")


def test_gravity_is_carried_by_the_bearings(design, case):
    """With gravity on, the bearings carry the weight of the output and the plates (vertical force balance of
    the whole mechanism; the crank pins' reactions close it), and the torque balance still holds exactly."""
    g = 9.81
    s = solve_statics(design, case.with_changes(gravity_m_per_s2=g), n_angles=12, include_inertia=False)
    n = design.layout.n_plates
    weight = g * (design.output_gear.mass_kg + n * design.plate_gear.mass_kg)
    total_y = sum(v[:, 1] for v in s.bearing_force.values())
    np.testing.assert_allclose(total_y, weight, rtol=1e-9)
    rb1 = InternalPair.from_design(design).base_radius1
    np.testing.assert_allclose(rb1 * s.mesh_force.sum(axis=1), case.load_torque_N_m, rtol=RTOL)


def test_support_crank_lag_is_the_solvers_mean_lag(design):
    """The free support crank lags the input crank under load by a static angle: the statics' theta_s equals
    the steady mean of ``support_crank_angle - crank_angle`` of the lumped free model within 1e-3 and of the
    MuJoCo prototype (planar contact) within 1% (measured 2026-12-14: 2e-5 and 3.2e-3); with the support
    crank prescribed the lag is zero. The lag is far from zero (0.013 rad for the shipped design)."""
    from comparison import metrics, regress
    from lumped.solve import run as lumped_run
    from mbsim.run import run as mbsim_run

    _, case = regress.SHORT_RUNS["mbsim"].apply(design)
    lag = float(np.mean(solve_statics(design, case).displacement[:, -1]))
    assert abs(lag) > 1e-3
    free = lumped_run(design, case, case_name="s", support_crank="free")
    held = lumped_run(design, case, case_name="s")
    proto = mbsim_run(design, case, case_name="s", contact_model="planar")
    window = metrics.steady_window([free, proto], design)

    def mean_lag(ds):
        return metrics.solver_statistics(ds, design, window)["support_crank.mean_deviation"]

    assert mean_lag(free) == pytest.approx(lag, rel=1e-3)
    assert mean_lag(proto) == pytest.approx(lag, rel=0.01)
    assert mean_lag(held) == 0.0
    assert metrics.statics_statistics(solve_statics(design, case, support_crank="fixed"), design)[
        "support_crank.mean_deviation"] == pytest.approx(0.0, abs=1e-15)


@pytest.fixture(scope="module")
def tooth_pair_statics(design, case):
    from comparison.statics import statics_mesh_of

    angles = np.linspace(0.0, 2 * math.pi, 24, endpoint=False)
    mesh = statics_mesh_of(design, case, {"stiffness_model": "ltca"})
    return solve_statics(design, case, crank_angles=angles, **mesh)


def _assert_the_tooth_pairs_balance(st, gen, case):
    """At every crank angle of statics ``st`` the tooth pairs of ``gen`` (comparison.statics._tooth_pair_mesh) at its
    solved pose carry the load torque on W (1e-9) and its mesh forces (1e-12); the meshes balance the output bearing
    (1e-6 of the mesh force); the mean normal-force sum lies above T / (N r_b1) by the tip-edge obliquity (< 0.5%)."""
    for j, theta in enumerate(st.crank_angle):
        forces, per_plate = gen(float(theta), st.displacement[j])
        assert -per_plate[:, 2].sum() == pytest.approx(case.load_torque_N_m, rel=1e-9)
        np.testing.assert_allclose(per_plate[:, 4], st.mesh_force[j], rtol=1e-12)
    residual = st.mesh_force_vector.sum(axis=1) + st.bearing_force["output"]
    assert np.abs(residual).max() < 1e-6 * st.mesh_force.max()
    assert st.closed_form_mean_mesh_force <= st.mesh_force.mean() <= 1.005 * st.closed_form_mean_mesh_force


def test_tooth_pair_statics_balances_the_output(design, case, tooth_pair_statics):
    """``mesh_model = "tooth_pairs"`` (the judged lumped mesh's statics): at every crank angle the meshes' torque on
    W is the load torque (Newton converged to 1e-13 m: 1e-9 relative) and their force balances the output
    bearing; the normal-force sum per plate lies above T / (N r_b1) by the tip-edge contacts' obliquity (<0.5%)."""
    from comparison.statics import _tooth_pair_mesh

    st = tooth_pair_statics
    assert st.options["mesh_model"] == "tooth_pairs"
    _assert_the_tooth_pairs_balance(st, _tooth_pair_mesh(design), case)


def test_tooth_pair_statics_is_near_the_spring_statics(design, case, tooth_pair_statics):
    """The tooth pairs and the mean-tangent spring carry the same loads to within the mesh's off-line-of-action
    response: bearing loads and the crank-order mesh-force variation within 3% (measured on the shipped design at
    these 24 crank angles: the output bearing -2.0%, the crank-order line +1.6%; docs/comparison.md)."""
    from comparison.statics import statics_mesh_of

    mesh = statics_mesh_of(design, case, {"stiffness_model": "ltca_linear"})
    spring = solve_statics(design, case, crank_angles=tooth_pair_statics.crank_angle, **mesh)
    a, b = tooth_pair_statics.mean_bearing_load(), spring.mean_bearing_load()
    for label in a:
        assert a[label] == pytest.approx(b[label], rel=0.03), label
    amp = [np.abs(np.fft.rfft(s.mesh_force[:, 0]))[1] for s in (tooth_pair_statics, spring)]
    assert amp[0] == pytest.approx(amp[1], rel=0.03)


def test_tooth_pair_statics_with_the_fe_law_balances_the_output(design, case):
    """``compliance_model = "fe"``: the tooth-pair statics with the committed FE pair law
    (reducer.ltca.static_mesh_forces_fe): at each crank angle the meshes' torque on W is the load torque (1e-9) and
    their force balances the output bearing; the normal-force sum per plate lies above T / (N r_b1) by the tip-edge
    contacts' obliquity (<0.5%); the FE law is more compliant than the potential-energy model (section 3 of
    docs/fe-validation.md), so W turns further under the load (measured: 1.20x on the shipped design)."""
    from comparison.statics import _tooth_pair_mesh, statics_mesh_of
    from reducer.fe_law_tables import packaged_fe_pair_law

    angles = np.linspace(0.0, 2 * math.pi, 4, endpoint=False)
    mesh = statics_mesh_of(design, case, {"stiffness_model": "ltca", "compliance_model": "fe"})
    assert mesh["compliance_model"] == "fe"
    st = solve_statics(design, case, crank_angles=angles, **mesh)
    assert st.options["compliance_model"] == "fe"
    _assert_the_tooth_pairs_balance(st, _tooth_pair_mesh(design, packaged_fe_pair_law(design)), case)
    pe = solve_statics(design, case, crank_angles=angles, **statics_mesh_of(design, case, {"stiffness_model": "ltca"}))
    assert np.all(np.abs(st.displacement[:, 2]) > np.abs(pe.displacement[:, 2]))
