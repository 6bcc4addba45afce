"""``stiffness_model = "ltca"``: the lumped mesh is the LTCA's tooth pairs evaluated at the state
(reducer.ltca.mesh_forces): at the LTCA's own pose it carries the LTCA's torque, its damping is the LTCA's
tangent stiffness times beta, and a run carries the load through the teeth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lumped import model, solve
from reducer import ltca
from reducer.design import load_design, shipped_designs
from reducer.errors import DesignError
from reducer.kinematics import speed_ratio


@pytest.fixture(scope="module", params=[p.name for p in shipped_designs()])
def design(request):
    return load_design(next(p for p in shipped_designs() if p.name == request.param))


def _state_at(p, theta_c):
    """(t, q, v) with the crank at ``theta_c`` (no ramp) and every deviation zero."""
    n_dof = model.dof_count(p)
    return theta_c / p.omega_c, np.zeros(n_dof), np.zeros(n_dof)


@pytest.mark.parametrize("fraction", [0.0, 0.31, 0.77])
@pytest.mark.parametrize("scale", [0.5, 1.0])
def test_the_ltca_pose_carries_the_ltca_torque(design, fraction, scale):
    """Plate 0 at crank angle theta_c (a fraction of a mesh cycle), W turned by the LTCA's dtheta at that angle
    and load, the plates at their nominal poses, no damping: the mesh's torque on W is the LTCA's torque to 1e-9
    and its normal-force sum the LTCA's loads (the same pairs, gaps and compliances)."""
    case = design.case("vp360")
    p = model.build_params(design, case, stiffness_model="ltca", support_crank="prescribed", ramp_time=0.0,
                           mesh_beta=0.0)
    m = ltca.design_model(design)
    torque = scale * case.load_torque_N_m / design.layout.n_plates
    theta_c = fraction * 2 * math.pi / m.z2
    sol = ltca.solve_position(m, theta_c, torque)
    t, q, v = _state_at(p, theta_c)
    q[2] = sol.dtheta
    _, mesh_f, _, _, contacts, mesh_w = model.evaluate(t, q, v, p)
    assert mesh_w[0, 2] == pytest.approx(-torque, rel=1e-9)
    assert mesh_f[0] == pytest.approx(sol.load.sum(), rel=1e-9)
    assert contacts[0] == np.count_nonzero(sol.load > 0)
    if design.output_gear.teeth % design.layout.n_plates == 0:  # every plate at the same mesh phase (z1 = 63)
        np.testing.assert_allclose(mesh_w[:, 2], -torque, rtol=1e-9)


def test_the_kept_contacts_move_to_first_order(design):
    """Within PAIR_REUSE_TRAVEL of the poses its contacts were found at, the mesh evaluates them again with the gaps
    moved to first order (reducer.ltca.table_mesh_forces): from the LTCA pose, W turned by a fifth of that travel
    gives the fresh evaluation's mesh torque to 1e-8 of it (measured 2.4e-9) and its change to 1% (measured 0.03%:
    the compliance is held at the kept contact point, and its change along the profile is first order in the
    travel)."""
    case = design.case("vp360")
    p = model.build_params(design, case, stiffness_model="ltca", support_crank="prescribed", ramp_time=0.0,
                           mesh_beta=0.0)
    m = ltca.design_model(design)
    theta_c = 0.31 * 2 * math.pi / m.z2
    sol = ltca.solve_position(m, theta_c, case.load_torque_N_m / design.layout.n_plates)
    t, q, v = _state_at(p, theta_c)
    q[2] = sol.dtheta
    base = model.evaluate(t, q, v, p)[5][:, 2].copy()
    kept_pose = p.pair_state[:, 8:14].copy()
    q[2] += 0.2 * ltca.PAIR_REUSE_TRAVEL / (ltca.PAIR_SLACK_SAFETY * p.pair_reach)
    reused = model.evaluate(t, q, v, p)[5][:, 2]
    np.testing.assert_array_equal(p.pair_state[:, 8:14], kept_pose)  # the kept contacts were used, not found again
    fresh = model.evaluate(t, q, v, model.with_overrides(p, pair_state=np.zeros_like(p.pair_state)))[5][:, 2]
    assert np.all(np.abs(fresh - base) > 0)
    np.testing.assert_allclose(reused, fresh, rtol=1e-8)
    np.testing.assert_allclose(reused - base, fresh - base, rtol=1e-2)


def test_damping_is_beta_times_the_ltca_tangent_stiffness(design):
    """W turning at a small rate u / r_b1 relative to the plates closes every flank at about u: the torque on W
    changes by -beta k_t r_b1 u, k_t the LTCA's tangent stiffness at that pose (to 1%: tip-edge contacts close
    at their own rate)."""
    case = design.case("vp360")
    p = model.build_params(design, case, stiffness_model="ltca", support_crank="prescribed", ramp_time=0.0,
                           omega_c=1e-6)  # the nominal motion at rest: only the deviation's rate closes the teeth
    m = ltca.design_model(design)
    torque = case.load_torque_N_m / design.layout.n_plates
    theta_c = 0.4 * 2 * math.pi / m.z2
    sol = ltca.solve_position(m, theta_c, torque)
    t, q, v = _state_at(p, theta_c)
    q[2] = sol.dtheta
    base = model.evaluate(t, q, v, p)[5][0, 2]
    u = 1e-4  # m/s
    v[2] = u / p.rb1
    damped = model.evaluate(t, q, v, p)[5][0, 2]
    assert p.mesh_beta > 0
    assert damped - base == pytest.approx(-p.mesh_beta * sol.stiffness_tangent * p.rb1 * u, rel=1e-2)


def test_run_carries_the_load_through_the_teeth(design):
    """A run of the case's short span: the meshes' mean torque on W balances the load (0.1%), the mean output
    speed is the kinematic one, and the mean normal-force sum per plate is at least T / (N r_b1) (tip-edge contacts
    push off the line of action), within 0.5% of it."""
    case = design.case("vp360").with_changes(duration_s=0.3)
    ds = solve.run(design, case, case_name="short", stiffness_model="ltca", support_crank="free")
    s = solve.steady_summary(ds)
    assert s["mean_mesh_torque_Nm"] == pytest.approx(case.load_torque_N_m, rel=1e-3)
    kinematic = speed_ratio(design) * case.input_speed_rad_per_s * 30 / math.pi  # -(z2 - z1) / z1, in r/min
    assert s["mean_output_speed_rpm"] == pytest.approx(kinematic, rel=1e-4)
    p = model.build_params(design, case, stiffness_model="ltca")
    f_line = case.load_torque_N_m / design.layout.n_plates / p.rb1
    for f in s["mesh_force_mean_N"]:
        assert f_line <= f <= 1.005 * f_line


def test_skipping_teeth_is_exact(design):
    """The lumped mesh skips teeth whose gap exceeds the relative travel since it was computed (the involute
    contact's exact skipping, the travel summed over the calls in whatever order the integrator makes them): a run
    with it is bit-identical to one that examines every tooth of the window at every call."""
    case = design.case("vp360").with_changes(duration_s=0.15)
    p = model.build_params(design, case, stiffness_model="ltca", support_crank="free")
    off = p.pair_state.copy()
    off[:, 6] = -1.0
    runs = [solve.run(design, case, case_name="skip", params=q)
            for q in (p, model.with_overrides(p, pair_state=off))]
    assert runs[0]["mesh_force"].values.std() > 0
    for name in runs[0].data_vars:
        np.testing.assert_array_equal(runs[0][name].values, runs[1][name].values, err_msg=name)


def test_mesh_dynamics_converge_when_the_step_halves():
    """The judged lumped column (tooth pairs, support crank free) at the default sdirk step (2 per 50 us sample)
    and at half of it: the mesh band of plate 1's force, the output-speed ripple and the loaded-TE band (two
    crank revolutions) change by less than 1% (measured -0.02%, -0.07%, -0.01% on the shipped design; -0.01%,
    -0.15%, -0.02% on the second)."""
    from reducer import spectral
    from reducer.gears import InternalPair

    design = load_design()
    case = design.case("vp360")
    rb1 = InternalPair.from_design(design).base_radius1
    bands = []
    for substeps in (2, 4):
        ds = solve.run(design, case, case_name="conv", stiffness_model="ltca", support_crank="free",
                       substeps=substeps)
        sel = ds["time"].values >= 1 / 6 - 1e-3
        th = ds["crank_angle"].values[sel]
        signals = (ds["mesh_force"].values[sel, 0], ds["output_speed"].values[sel],
                   rb1 * (ds["output_angle"].values[sel] - speed_ratio(design) * th))
        bands.append([spectral.mesh_band(*spectral.resample_in_angle(x, th)[1:], design.plate_gear.teeth).amplitude
                      for x in signals])
    np.testing.assert_allclose(bands[1], bands[0], rtol=0.01)


def test_the_python_reference_integrator_is_refused_with_the_tooth_pairs():
    """rk45 runs the Python right-hand side (the reference of the compiled one): with every tooth pair evaluated in
    Python at its microsecond steps a run would take hours, so it is refused with the methods that work."""
    from reducer.errors import DesignError

    design = load_design()
    with pytest.raises(DesignError, match="'rk45' is not allowed with stiffness_model 'ltca'.*sdirk"):
        solve.run(design, design.case("vp360"), case_name="x", method="rk45", stiffness_model="ltca")


def test_the_tooth_pairs_need_no_load_and_the_linearisation_does():
    """At zero load the tooth-pair mesh still runs (the pairs close as the drive turns W: the kinematic output speed,
    a mean mesh torque below 0.1 N m against 1100 N m loaded), while the linearisation about the load is refused
    with a message naming it."""
    from reducer.errors import DesignError

    design = load_design()
    case = design.case("vp360").with_changes(load_torque_N_m=0.0, duration_s=0.3)
    s = solve.steady_summary(solve.run(design, case, case_name="idle", stiffness_model="ltca", support_crank="free"))
    kinematic = speed_ratio(design) * case.input_speed_rad_per_s * 30 / math.pi
    assert s["mean_output_speed_rpm"] == pytest.approx(kinematic, rel=1e-4)
    assert abs(s["mean_mesh_torque_Nm"]) < 0.1
    with pytest.raises(DesignError, match="'ltca_linear' mesh stiffness model"):
        model.build_params(design, case, stiffness_model="ltca_linear")


def test_only_the_tooth_pair_mesh_carries_the_tooth_pairs(design):
    """The tooth-pair model rides only in params built for it: the other meshes' compiled calls would carry its
    arrays for nothing (issue 22, docs/benchmarks.md); switching params of another mesh to it is refused."""
    case = design.case("vp360")
    pairs = model.build_params(design, case, stiffness_model="ltca")
    assert pairs.pair_geometry is not None and pairs.pair_compliance is not None
    for other in ("constant", "harmonic", "ishikawa", "ltca_linear"):
        p = model.build_params(design, case, stiffness_model=other)
        assert p.pair_geometry is None and p.pair_compliance is None
        with pytest.raises(DesignError, match="stiff_model 4"):
            model.with_overrides(p, stiff_model=model.STIFFNESS_MODELS["ltca"])
