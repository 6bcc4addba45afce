"""The 12-DOF model's matrices and right-hand side, checked by physics and by the frames note."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lumped import model, solve
from reducer import kinematics as kin


def _params(design, **overrides):
    case = next(iter(design.cases.values()))
    return model.build_params(design, case, **overrides)


def test_dof_names_follow_eq1(any_design):
    names = model.dof_names(any_design.layout.n_plates)
    assert names[:6] == ("x_w", "y_w", "theta_w", "x_n1", "y_n1", "theta_n1")
    assert len(names) == 3 + 3 * any_design.layout.n_plates
    assert model.DOF_NAMES == model.dof_names(3)


@pytest.mark.parametrize("theta_c", [0.0, 0.4, 2.1])
def test_mass_and_stiffness_symmetric_positive_definite(any_design, theta_c):
    p = _params(any_design)
    M = model.mass_matrix(p)
    K = model.stiffness_matrix(p, theta_c=theta_c)
    C = model.damping_matrix(p, theta_c=theta_c)
    for A in (M, K, C):
        assert np.allclose(A, A.T, rtol=0, atol=1e-9 * np.abs(A).max())
        assert np.linalg.eigvalsh(A).min() > 0


def test_ramp_matches_kinematics():
    for T in (0.0, 0.02, 0.1):
        for t in np.linspace(0, 0.3, 31):
            s, ds, si = model.ramp3(t, T)
            assert s == pytest.approx(kin.step_ramp(t, T), abs=1e-15)
            assert ds == pytest.approx(kin.step_ramp_rate(t, T), abs=1e-12)
            assert si == pytest.approx(kin.step_ramp_integral(t, T), abs=1e-15)


def test_mesh_gradients_use_the_frames_line_of_action(any_design):
    """d delta / d u_plate = n_i of reducer.kinematics; torsion arms r_b1 and -r_b2 (frames note)."""
    p = _params(any_design)
    for theta_c in (0.0, 1.3):
        g = model.mesh_gradients(p, theta_c)
        normals = kin.mesh_normals(any_design, theta_c)[0]
        for i in range(p.n_plates):
            j = 3 + 3 * i
            loa = kin.line_of_action(any_design, theta_c, i)
            assert np.allclose(g[i, j : j + 2], normals[i], atol=1e-15)
            assert np.allclose(g[i, 0:2], -normals[i], atol=1e-15)
            assert g[i, 2] == pytest.approx(-loa.arm_output)
            assert g[i, j + 2] == pytest.approx(loa.arm_plate)


def test_evaluate_deflection_and_mesh_phase(any_design):
    """evaluate()'s deflection is the gradient times q at the ramped crank angle; its stiffness uses mesh_phase."""
    p = _params(any_design, stiffness_model="harmonic")._replace(c_mesh=0.0)  # damping sees the turning n_i
    rng = np.random.default_rng(3)
    n_dof = 3 + 3 * p.n_plates
    for t in (0.0, 0.013, 0.4):
        q = rng.normal(size=n_dof) * 1e-5
        v = np.zeros(n_dof)
        theta_c = p.omega_c * kin.step_ramp_integral(t, p.ramp_time)
        _, force, defl, *_ = model.evaluate(t, q, v, p)
        g = model.mesh_gradients(p, theta_c)
        assert np.allclose(defl, g @ q, rtol=1e-12, atol=1e-20)
        for i in range(p.n_plates):
            psi = kin.mesh_phase(any_design, theta_c, i)
            k = p.k_mesh * (1 + sum(a * math.sin((j + 1) * psi + p.phi_m) for j, a in enumerate(p.harmonics)))
            assert force[i] == pytest.approx(k * defl[i], rel=1e-9)


def test_rhs_is_linear_K_for_linear_springs(any_design):
    """With cranks stopped, no load, no damping, closed clearances: qddot = -M^-1 K q (K of stiffness_matrix)."""
    p = _params(any_design, stiffness_model="constant")._replace(omega_c=0.0, t_load=0.0, c_mesh=0.0, c_pb=0.0,
                                                                   c_out=0.0)
    rng = np.random.default_rng(1)
    n_dof = 3 + 3 * p.n_plates
    q = rng.normal(size=n_dof) * 1e-5
    a = model.acceleration(0.2, q, np.zeros(n_dof), p)
    expect = -np.linalg.solve(model.mass_matrix(p), model.stiffness_matrix(p) @ q)
    assert np.allclose(a, expect, rtol=1e-10, atol=1e-12 * np.abs(expect).max())


def test_compiled_rhs_equals_numpy_rhs(any_design):
    """One source, two executions: the numba RHS equals the Python one on random states, all force options on."""
    rng = np.random.default_rng(7)
    n_dof = 3 + 3 * any_design.layout.n_plates
    for stiffness_model in ("constant", "harmonic", "ishikawa"):
        p = _params(any_design, stiffness_model=stiffness_model)._replace(
            b_h=2e-6, clr_out=1e-6, clr_pb=1e-6, te_amp=3e-6, gravity=9.81)
        for t in (0.0, 0.011, 0.3):
            y = np.concatenate([rng.normal(size=n_dof) * 1e-5, rng.normal(size=n_dof) * 1e-3])
            ref = model.rhs(t, y, p)
            fast = solve.rhs_compiled(t, y, p)
            assert np.allclose(fast, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_backlash_dead_zone_eq8(design):
    """Inside the backlash the mesh carries nothing; outside the force starts from zero (Eq. 8)."""
    b_h = 5e-6
    p = _params(design, stiffness_model="constant")._replace(b_h=b_h, omega_c=0.0, t_load=0.0)
    n_dof = 3 + 3 * p.n_plates
    g = model.mesh_gradients(p, 0.0)
    for scale, expect in ((0.5, 0.0), (2.0, 1.0)):
        q = g[0] / (g[0] @ g[0]) * b_h * scale  # deflection of plate 0 = scale * b_h
        _, force, defl, _, contacts, _ = model.evaluate(1.0, q, np.zeros(n_dof), p)
        assert defl[0] == pytest.approx(scale * b_h)
        assert force[0] == pytest.approx(expect * p.k_mesh * (scale - 1) * b_h, abs=1e-9)
        assert contacts[0] == expect


def test_mesh_damping_eq14_corrected(design):
    """Eq. 14 corrected is 2 xi sqrt(k m_e) with m_e = 1 / (r_b1^2 / I1 + r_b2^2 / I2)."""
    from reducer.gears import InternalPair

    pair = InternalPair.from_design(design)
    c = model.mesh_damping(design, model="ratio")
    m_e = 1.0 / (pair.base_radius1**2 / design.output_gear.inertia_kg_m2
                 + pair.base_radius2**2 / design.plate_gear.inertia_kg_m2)
    assert c == pytest.approx(2 * design.mesh.damping_ratio * math.sqrt(design.mesh.mean_stiffness_N_per_m * m_e))
    assert model.mesh_damping(design, model="table") == design.mesh.damping_N_s_per_m


def test_radial_clearance_on_the_magnitude(design):
    """Output bearing with radial clearance c: no force for |u| <= c, k (|u| - c) along u beyond (Eq. 8's form)."""
    c = 3e-6
    p = _params(design, stiffness_model="constant")._replace(clr_out=c, omega_c=0.0, t_load=0.0)
    n_dof = 3 + 3 * p.n_plates
    direction = np.array([0.6, -0.8])
    for r, expect in ((0.5 * c, 0.0), (2.5 * c, 1.5 * c)):
        q = np.zeros(n_dof)
        q[:2] = r * direction
        bearing = model.evaluate(1.0, q, np.ones(n_dof) * 1e-3, p)[3]
        damping = 0.0 if expect == 0.0 else p.c_out * 1e-3
        assert np.allclose(bearing[0], -p.k_out * expect * direction - damping, rtol=1e-12, atol=1e-12)
