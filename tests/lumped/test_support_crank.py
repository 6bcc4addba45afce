"""The free support crank variant (support_crank="free", 13 DOF): frames, matrices, balances, statics, solvers.

The paper's 12-DOF model prescribes both cranks; Table 3 joins the supporting shaft to ground by a revolute pair
(free). See docs/lumped-model.md section 9.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from lumped import modal, model, solve
from reducer import kinematics as kin
from tests.lumped.test_solve import _case, fast_and_reference

FREE = "free"


def _params(design, support_crank=FREE, **kw):
    return model.build_params(design, _case(design), support_crank=support_crank, **kw)


# ---------------------------------------------------------------------------------------------------------------
# coordinates, frames, matrices
# ---------------------------------------------------------------------------------------------------------------


def test_dof_names_gain_phi_s(any_design):
    n = any_design.layout.n_plates
    names = model.dof_names(n, support_crank=FREE)
    assert names == (*model.dof_names(n), "phi_s")
    assert model.DOF_NAMES_FREE_SUPPORT == (*model.DOF_NAMES, "phi_s")
    p = _params(any_design)
    assert model.dof_count(p) == len(names) == 4 + 3 * n
    with pytest.raises(Exception, match="support_crank"):
        model.dof_names(n, support_crank="loose")
    with pytest.raises(Exception, match="support_crank"):
        _params(any_design, support_crank="loose")


def test_support_pin_moves_as_the_frames_note_eccentric(any_design):
    """d(hole - pin)/d phi_s of each support bearing is minus the motion of the support pin when the support
    eccentric (at (-l_b, 0), angle phi_i = theta_c + 2 pi i / N, reducer.kinematics) turns; the input pins
    do not move with phi_s."""
    p = _params(any_design)
    h = 1e-7
    for theta_c in (0.0, 0.9, 2.5):
        g = model.bearing_gradients(p, theta_c)
        for i in range(p.n_plates):
            pin = (kin.bearing_holes(any_design, theta_c + h, i)["support"]
                   - kin.bearing_holes(any_design, theta_c - h, i)["support"]) / (2 * h)
            assert np.allclose(g[2 * i + 1, :, -1], -pin, rtol=0, atol=1e-6 * p.a_w)
            assert np.all(g[2 * i, :, -1] == 0.0)


@pytest.mark.parametrize("theta_c", [0.0, 0.4, 2.1])
def test_free_matrices_symmetric_positive_definite(any_design, theta_c):
    """K stays positive definite without any ground stiffness on the support crank: with the input holes held a
    support hole can move only along y, while the support pins move along (-sin phi_i, cos phi_i)."""
    p = _params(any_design)
    M = model.mass_matrix(p)
    assert M[-1, -1] == any_design.crankshaft.inertia_kg_m2
    for A in (M, model.stiffness_matrix(p, theta_c=theta_c), model.damping_matrix(p, theta_c=theta_c)):
        assert A.shape == (model.dof_count(p),) * 2
        assert np.allclose(A, A.T, rtol=0, atol=1e-9 * np.abs(A).max())
        assert np.linalg.eigvalsh(A).min() > 0


def test_free_rhs_is_linear_K_at_any_crank_angle(any_design):
    """Cranks turning (ramp off), no damping, closed clearances: a(q) - a(0) = -M^-1 K(theta_c) q, both variants.

    Checks the signs of evaluate()'s support-crank torque against K = sum k g g^T (separately coded)."""
    for support_crank in ("prescribed", FREE):
        p = _params(any_design, support_crank=support_crank, stiffness_model="constant")._replace(
            c_mesh=0.0, c_pb=0.0, c_out=0.0, ramp_time=0.0, t_load=0.0)
        n_dof = model.dof_count(p)
        rng = np.random.default_rng(2)
        for t in (0.013, 0.05):
            q = rng.normal(size=n_dof) * 1e-5
            v = np.zeros(n_dof)
            da = model.acceleration(t, q, v, p) - model.acceleration(t, np.zeros(n_dof), v, p)
            K = model.stiffness_matrix(p, theta_c=p.omega_c * t)
            expect = -np.linalg.solve(model.mass_matrix(p), K @ q)
            assert np.allclose(da, expect, rtol=1e-9, atol=1e-10 * np.abs(expect).max())


def test_support_bearing_damper_acts_on_the_exact_rate(design):
    """The damper force is -c d/dt(hole - pin), including the pin's turning with the crank (omega phi_s term):
    compare with a finite difference of the spring deflection along a straight path in q."""
    p = _params(design, stiffness_model="constant")._replace(ramp_time=0.0)
    n_dof = model.dof_count(p)
    rng = np.random.default_rng(4)
    q0, v = rng.normal(size=n_dof) * 1e-5, rng.normal(size=n_dof) * 1e-3
    springs = p._replace(c_pb=0.0)
    dampers = p._replace(k_pb=0.0)
    t, h = 0.021, 1e-7

    def deflection(tt):
        return -model.evaluate(tt, q0 + v * (tt - t), np.zeros(n_dof), springs)[3][1:] / p.k_pb

    rate = (deflection(t + h) - deflection(t - h)) / (2 * h)
    force = model.evaluate(t, q0, v, dampers)[3][1:]
    assert np.allclose(force, -p.c_pb * rate, rtol=1e-6, atol=1e-9 * np.abs(force).max())


def test_free_rhs_restricted_to_rest_support_equals_prescribed(any_design):
    """With phi_s = phi_s' = 0 the 12 accelerations of the free model are those of the paper's model."""
    rng = np.random.default_rng(9)
    for stiffness_model in ("constant", "harmonic", "ishikawa"):
        kw = dict(stiffness_model=stiffness_model)
        pp = _params(any_design, support_crank="prescribed", **kw)._replace(b_h=2e-6, clr_pb=1e-6, te_amp=2e-6)
        pf = _params(any_design, **kw)._replace(b_h=2e-6, clr_pb=1e-6, te_amp=2e-6)
        n = model.dof_count(pp)
        for t in (0.0, 0.012, 0.3):
            q, v = rng.normal(size=n) * 1e-5, rng.normal(size=n) * 1e-3
            ref = model.acceleration(t, q, v, pp)
            free = model.acceleration(t, np.append(q, 0.0), np.append(v, 0.0), pf)
            assert np.array_equal(free[:n], ref)


def test_compiled_free_rhs_equals_numpy_rhs(any_design):
    rng = np.random.default_rng(8)
    for stiffness_model in ("constant", "harmonic", "ishikawa"):
        p = _params(any_design, stiffness_model=stiffness_model)._replace(
            b_h=2e-6, clr_out=1e-6, clr_pb=1e-6, te_amp=3e-6, gravity=9.81)
        n_dof = model.dof_count(p)
        for t in (0.0, 0.011, 0.3):
            y = np.concatenate([rng.normal(size=n_dof) * 1e-5, rng.normal(size=n_dof) * 1e-3])
            ref = model.rhs(t, y, p)
            assert np.allclose(solve.rhs_compiled(t, y, p), ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


# ---------------------------------------------------------------------------------------------------------------
# modal
# ---------------------------------------------------------------------------------------------------------------


def test_free_modal_has_13_frequencies_and_a_support_crank_mode(any_design):
    r = modal.modal_analysis(any_design, support_crank=FREE)
    n_dof = 4 + 3 * any_design.layout.n_plates
    assert r.frequencies_hz.shape == (n_dof,) and r.frequencies_hz[0] > 0
    assert r.dof_names[-1] == "phi_s"
    assert "support crank" in r.classes
    M = model.mass_matrix(_params(any_design))
    assert np.allclose(r.shapes.T @ M @ r.shapes, np.eye(n_dof), atol=1e-9)


def test_frozen_reduction_support_crank_alone(any_design):
    """Only phi_s free: omega^2 = N k_b a_w^2 / I_s (each support pin on its plate's bearing, plates held)."""
    p = _params(any_design)
    M, K = model.mass_matrix(p), model.stiffness_matrix(p, theta_c=0.7)
    assert K[-1, -1] / M[-1, -1] == pytest.approx(p.n_plates * p.k_pb * p.a_w**2 / p.i_s, rel=1e-12)


def test_heavy_support_crank_recovers_the_prescribed_frequencies(any_design):
    """I_s -> infinity holds the support crank: its mode goes to 0 Hz and the other 12 tend to the paper's."""
    p = _params(any_design)
    heavy = modal.modal_analysis(params=model.with_overrides(p, i_s=p.i_s * 1e8)).frequencies_hz
    ref = modal.modal_analysis(any_design).frequencies_hz
    assert heavy[0] < 1e-3 * ref[0]
    assert np.allclose(heavy[1:], ref, rtol=1e-6)


def test_free_frequencies_do_not_depend_on_crank_angle(any_design):
    """Found exactly for N = 3 plates (the free crank's coupling turns within the cyclic first harmonic)."""
    if any_design.layout.n_plates != 3:
        pytest.skip("shown for three plates")
    f0 = modal.modal_analysis(any_design, support_crank=FREE, theta_c=0.0).frequencies_hz
    for theta_c in (0.3, 1.7):
        f1 = modal.modal_analysis(any_design, support_crank=FREE, theta_c=theta_c).frequencies_hz
        assert np.allclose(f0, f1, rtol=1e-9)


# ---------------------------------------------------------------------------------------------------------------
# time responses
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("support_crank", ["prescribed", FREE])
def test_energy_conserved_without_damping(any_design, support_crank):
    """Cranks stopped, no load, no damping, constant stiffness, no clearances: E = T + V is constant (13 DOF)."""
    from scipy.integrate import solve_ivp

    p = _params(any_design, support_crank=support_crank, stiffness_model="constant")._replace(
        omega_c=0.0, t_load=0.0, c_mesh=0.0, c_pb=0.0, c_out=0.0, te_amp=0.0, b_h=0.0, clr_out=0.0, clr_pb=0.0,
        gravity=0.0)
    n_dof = model.dof_count(p)
    rng = np.random.default_rng(12)
    y0 = np.concatenate([rng.normal(size=n_dof) * 1e-6, rng.normal(size=n_dof) * 1e-3])
    sol = solve_ivp(lambda t, y: model.rhs(t, y, p), (0.0, 4e-3), y0, method="DOP853", rtol=1e-11, atol=1e-16,
                    t_eval=np.linspace(0, 4e-3, 21))
    assert sol.success
    energy = [model.kinetic_energy(p, y[n_dof:]) + model.potential_energy(p, y[:n_dof]) for y in sol.y.T]
    assert np.ptp(energy) / energy[0] < 1e-8
    if support_crank == FREE:  # the support crank took part in the motion
        assert np.abs(sol.y[n_dof - 1]).max() > 1e-8


@pytest.fixture(scope="module")
def vp_runs(design):
    """Constant mesh stiffness at the vp360 speed, one whole crank turn in the steady window: the design's
    bearing damping and a fifth of it (towards the quasi-static limit)."""
    case = design.case("vp360").with_changes(duration_s=0.25, ramp_time_s=0.02)
    out = {}
    for label, kw in (("design", {}), ("light_damping", {"c_pb": design.planetary_bearing.damping_N_s_per_m / 5})):
        out[label] = solve.run(design, case, case_name="test", support_crank=FREE, stiffness_model="constant",
                               **kw)
    out["prescribed"] = solve.run(design, case, case_name="test", stiffness_model="constant")
    return case, out


def test_free_mean_mesh_torque_balances_load(design, vp_runs):
    case, runs = vp_runs
    s = solve.steady_summary(runs["design"])
    assert s["whole_crank_turns"] >= 1
    assert s["mean_mesh_torque_Nm"] == pytest.approx(case.load_torque_N_m, rel=1e-3)
    # by cyclic symmetry each plate carries T / (N r_b1) on average over a crank turn
    p = _params(design)
    assert s["mesh_force_mean_N"] == pytest.approx([case.load_torque_N_m / (p.n_plates * p.rb1)] * p.n_plates,
                                                   rel=1e-3)


def test_free_support_crank_carries_no_mean_torque(design, vp_runs):
    """Support crank torque, computed here from the support bearings' forces and the pins of
    reducer.kinematics: zero on average; the input crank then takes the whole T |ratio| (power balance)."""
    case, runs = vp_runs
    ds = runs["design"]
    s = solve.steady_summary(ds)
    st = ds.sel(time=slice(*s["window_s"]))
    theta = st["crank_angle"].values
    axes = kin.crank_axes(design)
    tau = {"input": 0.0, "support": 0.0}
    for side in tau:
        total = np.zeros_like(theta)
        for i in range(design.layout.n_plates):
            r = kin.bearing_holes(design, theta, i)[side] - axes[side]
            b = st["bearing_force"].sel(bearing=f"n{i + 1}_{side}").values  # on the plate; the pin gets -b
            total -= r[:, 0] * b[:, 1] - r[:, 1] * b[:, 0]
        tau[side] = total
    # scale: the support pins' reactions times their eccentricity
    scale = _params(design).a_w * sum(s["bearing_load_mean_N"][f"n{i + 1}_support"]
                                      for i in range(design.layout.n_plates))
    assert abs(tau["support"].mean()) < 1e-6 * scale
    assert float(np.abs(tau["support"]).max()) < 1e-4 * scale  # I_s phi_s'' only: tiny at every instant
    kinematic = case.load_torque_N_m * abs(kin.speed_ratio(design))
    assert -tau["input"].mean() == pytest.approx(kinematic, rel=1e-3)
    assert s["mean_support_crank_torque_Nm"] == pytest.approx(tau["support"].mean(), abs=1e-9 * scale)
    # the prescribed variant splits the drive torque between the two cranks
    sp = solve.steady_summary(runs["prescribed"])
    assert sp["mean_input_crank_torque_Nm"] == pytest.approx(-kinematic / 2, rel=1e-3)
    assert sp["mean_support_crank_torque_Nm"] == pytest.approx(-kinematic / 2, rel=1e-3)


def test_free_bearing_split_and_share_follow_the_quasi_static_reference(design, vp_runs):
    """Mean plate bearing loads and the crank-order share variation against comparison.statics (independent
    quasi-static code by another engineer, free support crank). With a fifth of the bearing damping within
    0.3 % (measured 0.17 %); with the design's damping within 1.5 % (measured 0.34 % input, 0.87 % support: the
    dampers on the turning bearing deflections shift the split, in proportion to the damping). The prescribed
    variant against the statics with the support crank held: 0.2 %."""
    from comparison.statics import solve_statics

    case, runs = vp_runs
    n = design.layout.n_plates
    for support_crank, label, rtol in ((FREE, "light_damping", 3e-3), (FREE, "design", 1.5e-2),
                                       ("fixed", "prescribed", 2e-3)):
        ref = solve_statics(design, case, support_crank=support_crank)
        ref_loads = ref.mean_bearing_load()
        s = solve.steady_summary(runs[label])
        for i in range(n):
            for side in ("input", "support"):
                key = f"n{i + 1}_{side}"
                assert s["bearing_load_mean_N"][key] == pytest.approx(ref_loads[key], rel=rtol), (label, key)
        var = ref.mesh_force_variation
        amp = np.abs(2 * np.mean(var * np.exp(-1j * ref.crank_angle)[:, None], axis=0))
        f0 = ref.closed_form_mean_mesh_force
        assert np.allclose(s["mesh_force_crank_order_1_N"], amp, rtol=0, atol=max(rtol * amp.max(), 1e-3 * f0))
    free = solve.steady_summary(runs["design"])["bearing_load_mean_N"]
    assert free["n1_input"] > 1.4 * free["n1_support"]  # the free crank moves load to the input bearings
    # the departure from the statics is the damping's: a fifth of the damping, about a fifth of the departure
    ref = solve_statics(design, case, support_crank=FREE).mean_bearing_load()
    light = solve.steady_summary(runs["light_damping"])["bearing_load_mean_N"]
    ratio = (free["n1_support"] / ref["n1_support"] - 1) / (light["n1_support"] / ref["n1_support"] - 1)
    assert 3.0 < ratio < 7.0


def test_free_fast_path_matches_rk45_reference(any_design):
    """sdirk against RK45 (numpy RHS), free support crank, harmonic stiffness: tolerances of the 12-DOF test;
    phi_s within 1e-3 of its peak."""
    fast, _ = fast_and_reference(any_design, support_crank=FREE)
    assert list(fast["dof"].values)[-1] == "phi_s"


def test_free_plates_repeat_one_nth_of_a_crank_period_later(any_design):
    """Constant mesh stiffness, periodic steady state: plate i at t + T_c/N is plate i+1 at t; W and the
    support crank repeat with period T_c/N."""
    d = any_design
    n = d.layout.n_plates
    fs = 20_000.0
    shift = 0.02
    omega = 2 * math.pi / (n * shift)
    case = _case(d, input_speed_rad_per_s=omega, duration_s=0.1, ramp_time_s=0.005)
    ds = solve.run(d, case, case_name="test", stiffness_model="constant", sample_rate_hz=fs, support_crank=FREE)
    k = int(round(shift * fs))
    q = ds["displacement"].values
    t0 = int(round(0.05 * fs))
    span = slice(t0, t0 + k)
    scale = np.abs(q[t0:, 3:3 + 3 * n]).max()
    for i in range(n):
        j, jn = 3 + 3 * i, 3 + 3 * ((i + 1) % n)
        assert np.allclose(q[t0 + k : t0 + 2 * k, j : j + 3], q[span, jn : jn + 3], rtol=0, atol=1e-6 * scale)
    for j in (0, 1, 2, 3 + 3 * n):
        assert np.allclose(q[t0 + k : t0 + 2 * k, j], q[span, j], rtol=0, atol=1e-6 * np.abs(q[t0:, j]).max()
                           + 1e-18)
    assert np.abs(q[t0:, -1]).max() > 0  # the support crank moves (crank-order share variation)


# ---------------------------------------------------------------------------------------------------------------
# the paper's model is unchanged
# ---------------------------------------------------------------------------------------------------------------

# Source: lumped at commit 9d16c44 (before the variant existed): solve.run(design, paper case with duration
# 0.04 s and ramp 0.01 s, case_name="b", stiffness_model="harmonic"), the last sample.
_OLD_MESH_FORCE = [6192.714946455021, 6192.71494645502, 6192.71494645503]
_OLD_DISPLACEMENT = [0.00042629705736566974, -1.6748314335610584e-06, -6.834810358501705e-06, 3.696796637555222e-05]
_OLD_BEARING_N1_INPUT = [709.755802581843, 1273.4276471946428]
_OLD_OUTPUT_SPEED = -0.290031162366011


def test_prescribed_results_unchanged(design, monkeypatch):
    """The default (paper's 12 DOF) reproduces the pre-variant code's numbers to round-off (1e-9) with the sdirk
    scheme they were made with (no stage predictor, the displacement Newton test); the default scheme (stage
    predictor, rate-based test: lumped.integrators.sdirk.PREDICTOR, NEWTON_KAPPA) within its Newton tolerance of
    them (1e-6 of the state's scale; measured 1.9e-9 of the mesh force, bound 1e-7, and 1.6e-7 of the output
    speed, bound 1e-6)."""
    from lumped.integrators.sdirk import SDIRK

    case = design.case("paper").with_changes(duration_s=0.04, ramp_time_s=0.01)
    new = solve.run(design, case, case_name="b", stiffness_model="harmonic").isel(time=-1)
    old_scheme = SDIRK()
    old_scheme.predictor, old_scheme.newton_kappa = 0, -1.0
    monkeypatch.setitem(solve.METHODS, "sdirk", old_scheme)
    ds = solve.run(design, case, case_name="b", stiffness_model="harmonic")
    assert len(ds["dof"]) == 12 and ds.attrs["lumped_support_crank"] == "prescribed"
    last = ds.isel(time=-1)
    assert last["mesh_force"].values == pytest.approx(_OLD_MESH_FORCE, rel=1e-9)
    assert last["displacement"].values[2:6] == pytest.approx(_OLD_DISPLACEMENT, rel=1e-9)
    assert last["bearing_force"].sel(bearing="n1_input").values == pytest.approx(_OLD_BEARING_N1_INPUT, rel=1e-9)
    assert float(last["output_speed"]) == pytest.approx(_OLD_OUTPUT_SPEED, rel=1e-9)
    assert new["mesh_force"].values == pytest.approx(_OLD_MESH_FORCE, rel=1e-7)
    assert float(new["output_speed"]) == pytest.approx(_OLD_OUTPUT_SPEED, rel=1e-6)


def test_free_settles_like_the_prescribed_model(design):
    """The support-crank mode is damped by the plate bearings: the slowest decay of the free model stays within
    a factor 2 of the paper model's (the steady window starts soon after the ramp in both)."""
    rates = {}
    for sc in ("prescribed", FREE):
        ev = np.linalg.eigvals(model.first_order_matrix(_params(design, support_crank=sc)))
        rates[sc] = float(np.min(np.abs(ev.real)))
    assert 0.5 < rates[FREE] / rates["prescribed"] < 2.0
    # and the free model's lowest undamped mode is the support crank's
    p = _params(design)
    w2, shapes = scipy.linalg.eigh(model.stiffness_matrix(p), model.mass_matrix(p))
    assert np.argmax(np.abs(shapes[:, 0]) * np.sqrt(np.diag(model.mass_matrix(p)))) == model.dof_count(p) - 1


def test_free_dead_zones_run_and_balance(design):
    """Backlash, bearing clearances and transmission error with the free support crank: the run completes and
    the meshes carry the load on average (0.1 %); the support crank still carries no mean torque."""
    case = design.case("vp360").with_changes(duration_s=0.25, ramp_time_s=0.02)
    ds = solve.run(design, case, case_name="test", support_crank=FREE, b_h=5e-6, te_amp=3e-6, clr_out=2e-6,
                   clr_pb=2e-6)
    s = solve.steady_summary(ds)
    assert s["whole_crank_turns"] >= 1
    assert s["mean_mesh_torque_Nm"] == pytest.approx(case.load_torque_N_m, rel=1e-3)
    assert s["mean_input_crank_torque_Nm"] == pytest.approx(
        -case.load_torque_N_m * abs(kin.speed_ratio(design)), rel=1e-3)
    assert abs(s["mean_support_crank_torque_Nm"]) < 1e-3 * abs(s["mean_input_crank_torque_Nm"])
