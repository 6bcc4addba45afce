"""The sdirk integrator's Newton solve reduced to n_dof unknowns (lumped/integrators/sdirk.py,
``_reduced_matrix_into`` and ``_reduced_solve_into``) against the full 2 n_dof solve, the acceleration's
finite-difference Jacobian against the full one, and the integrator with that solve against the closed form of the
linear model (the matrix exponential of ``lumped.model.first_order_matrix``)."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from lumped import compiled, model, solve
from lumped.integrators import sdirk


def test_reduced_newton_solve_equals_the_full_solve():
    """A random well-conditioned system of the lumped model's size and stiffness (m = 13, ``gh^2 |Jq|`` and
    ``gh |Jv|`` of order 1, so both blocks matter): the reduced solve's (dq, dv) equals ``(I - gh J)^-1 (r1, r2)``
    of the full 26 x 26 system (numpy's solve) to 1e-12 of its norm."""
    rng = np.random.default_rng(22)
    m = 13
    gh = 7.3e-6
    for _ in range(20):
        Jq = -1e10 * (np.eye(m) + 0.3 * rng.normal(size=(m, m)))
        Jv = -1e4 * (np.eye(m) + 0.3 * rng.normal(size=(m, m)))
        r1, r2 = rng.normal(size=m) * 1e-3, rng.normal(size=m) * 1e2
        J = np.block([[np.zeros((m, m)), np.eye(m)], [Jq, Jv]])
        # the full system in the units where it is O(1): x = S z, S = diag(gh I, I) (q's rows in gh times v's)
        S = np.diag(np.r_[np.full(m, gh), np.ones(m)])
        scaled = np.linalg.inv(S) @ (np.eye(2 * m) - gh * J) @ S
        assert np.linalg.cond(scaled) < 1e3  # well conditioned: the 1e-12 is not rounding's
        full = S @ np.linalg.solve(scaled, np.concatenate([r1 / gh, r2]))
        LU, piv = np.empty((m, m)), np.empty(m, dtype=np.int64)
        sdirk._reduced_matrix_into(Jq, Jv, gh, LU, piv)
        dq, dv, b = np.empty(m), np.empty(m), np.empty(m)
        sdirk._reduced_solve_into(LU, piv, Jq, gh, r1, r2, b, dq, dv)
        assert np.abs(dq - full[:m]).max() < 1e-12 * np.abs(full[:m]).max()
        assert np.abs(dv - full[m:]).max() < 1e-12 * np.abs(full[m:]).max()


def test_acceleration_jacobian_is_the_full_jacobians_acceleration_rows(design):
    """The acceleration's blocks (``compiled.acceleration_jacobian_into``) equal the lower rows of the full
    finite-difference Jacobian (``compiled.jacobian_compiled``: the same differences) exactly, on a random state of
    the free-crank model."""
    case = design.case("vp360").with_changes(duration_s=0.3)
    p = model.build_params(design, case, stiffness_model="harmonic", support_crank="free")
    m = model.dof_count(p)
    rng = np.random.default_rng(5)
    scale = solve.state_scale(p)
    y = rng.normal(size=2 * m) * scale
    full = compiled.jacobian_compiled(0.17, y, p, scale)
    Jq, Jv = np.empty((m, m)), np.empty((m, m))
    n = p.n_plates
    work = (np.empty(m), np.empty(n), np.empty(n), np.empty((1 + 2 * n, 2)), np.empty(n), np.empty((n, 3)),
            np.empty(6))
    compiled.acceleration_jacobian_into(0.17, y, p, scale, Jq, Jv, np.empty(m), np.empty(m), np.empty(2 * m), work)
    np.testing.assert_array_equal(Jq, full[m:, :m])
    np.testing.assert_array_equal(Jv, full[m:, m:])


def _linear_params(design):
    """Cranks stopped, no load, no clearances, gravity or TE, constant mesh stiffness, damping on: y' = A y exactly,
    A = ``model.first_order_matrix``."""
    case = design.case("paper").with_changes(duration_s=0.03)
    return model.build_params(design, case, stiffness_model="constant")._replace(
        omega_c=0.0, t_load=0.0, te_amp=0.0, b_h=0.0, clr_out=0.0, clr_pb=0.0, gravity=0.0)


def test_sdirk_reproduces_the_linear_models_closed_form(design):
    """The linear model released from its slowest mode's shape (an overdamped decay, ``exp(lambda t)``, ``lambda``
    about -1240 1/s with the bearing dampers) over 2 ms, 20 kHz samples: the sdirk run (Newton rtol 1e-10) against
    the closed form ``expm(A t) y0``. Second order: the error at 25 us (2 steps per sample) over that at 12.5 us is
    4 +- 0.2 (measured 4.01), and at 25 us it is below 1e-4 of the peak deviation (measured 3.4e-5 and 3.4e-5)."""
    p = _linear_params(design)
    A = model.first_order_matrix(p)
    n = A.shape[0]
    rng = np.random.default_rng(3)
    y_r = rng.normal(size=n) * solve.state_scale(p)
    assert np.abs(model.rhs(0.0, y_r, p) - A @ y_r).max() < 1e-12 * np.abs(A @ y_r).max()  # the closed form holds
    lam, vec = np.linalg.eig(A)
    k = int(np.argmin(np.abs(lam)))
    assert -1300.0 < lam[k].real < -1200.0 and abs(lam[k].imag) < 1e-6 * abs(lam[k])
    y0 = vec[:, k].real / np.abs(vec[: n // 2, k].real).max() * 1e-6  # 1 um peak deviation
    t = np.arange(41) / 20_000.0
    exact = np.array([expm(A * tk) @ y0 for tk in t])
    peak = np.abs(exact[:, : n // 2]).max()
    errors = []
    for sub in (2, 4):
        Y, info = solve.integrate(p, t, y0=y0, method="sdirk", rtol=1e-10, substeps=sub)
        assert info["steps"] == sub * (t.size - 1)
        errors.append(np.abs(Y - exact)[:, : n // 2].max() / peak)
    assert 3.8 < errors[0] / errors[1] < 4.2
    assert errors[0] < 1e-4


def test_one_call_over_all_chunks_equals_one_call_per_chunk(design):
    """Without a progress bar the integrator makes one compiled call over all its chunks of samples, with one a call
    per chunk (the bar advances between them): the same results to the last bit, the iteration matrix and the stages
    carried across the calls, with steps halved and grown back inside the run (a 5 um plate-bearing clearance: its
    dead zone's kinks; 43 halvings in 24 chunks, so not necessarily one at a chunk's end, where the step restarts)."""
    case = design.case("paper").with_changes(duration_s=0.06, ramp_time_s=0.02)
    p = model.build_params(design, case, stiffness_model="harmonic")._replace(clr_pb=5e-6)
    t = np.arange(1201) / 20_000.0
    Y1, info1 = solve.integrate(p, t, method="sdirk")
    Y2, info2 = solve.integrate(p, t, method="sdirk", progress=True)
    assert info1["halved_steps"] > 0
    np.testing.assert_array_equal(Y1, Y2)
    np.testing.assert_array_equal(info1["rates"], info2["rates"])
    np.testing.assert_array_equal(info1["elements"][1:], info2["elements"][1:])
    assert {k: info1[k] for k in ("steps", "jacobians", "newton_iterations", "halved_steps")} == {
        k: info2[k] for k in ("steps", "jacobians", "newton_iterations", "halved_steps")}
