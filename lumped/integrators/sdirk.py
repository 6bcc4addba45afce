"""``"sdirk"``, the fast path: a two-stage, L-stable, stiffly accurate SDIRK method of order 2 (Alexander 1977;
gamma = 1 - 1/sqrt 2) compiled with numba over the *same* :func:`lumped.model.rhs` source as the reference.

Fixed substeps per output sample; simplified Newton (stages started from the last two stage derivatives
extrapolated, a rate-based stopping test: :data:`PREDICTOR`, :data:`NEWTON_KAPPA`) with a finite-difference Jacobian
(:func:`lumped.compiled.jacobian_compiled`) refreshed every ``jac_every`` steps (and whenever Newton is slow); a small
LU with partial pivoting written out here (numba has no scipy.linalg). A step whose Newton iteration fails even with
a fresh Jacobian is halved (down to 2^-:data:`MAX_HALVINGS` of the nominal step: the kinks of the dead zones need
this) and grows back by doubling.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from lumped import model
from lumped.compiled import jacobian_compiled
from lumped.integrators.base import Integrator, check_divergence
from reducer import jitcache
from reducer.errors import DesignError

jitcache.install()  # before the cache=True decorators: the suite's cache stamp (reducer/jitcache.py)

MAX_HALVINGS = 12
REUSE_STEP_RTOL = 1e-6
"""The iteration matrix is rebuilt when the step changes by more than this fraction of the nominal step."""
PREDICTOR = 2
"""The stages' starting values (:func:`sdirk_integrate`'s ``predictor``): both stages extrapolated from the last
two stage derivatives (0: the last one). With :data:`NEWTON_KAPPA` 0.1 it takes 28% fewer Newton iterations on
the tooth-pair model and 36% fewer on the Table-2 mesh (``benchmarks/sdirk_convergence.py``, docs/benchmarks.md)."""
NEWTON_KAPPA = 0.1
"""The Newton stopping test (:func:`sdirk_integrate`'s ``kappa``): the rate-based test accepting an iterate whose
estimated error is below 0.1 of the Newton tolerance (< 0: the displacement test, the scheme before). Larger
values (0.3, 1) save a further 8-18% of the iterations and move the tooth-pair goldens by 1-1.5 of their bounds
without bringing them closer to a refined run (docs/benchmarks.md, "The judged lumped model")."""


@numba.njit(cache=True)
def _lu_factor(A):
    n = A.shape[0]
    LU = A.copy()
    piv = np.arange(n)
    for k in range(n):
        m = k
        big = abs(LU[k, k])
        for i in range(k + 1, n):
            if abs(LU[i, k]) > big:
                big = abs(LU[i, k])
                m = i
        if m != k:
            for j in range(n):
                tmp = LU[k, j]
                LU[k, j] = LU[m, j]
                LU[m, j] = tmp
            tmp_i = piv[k]
            piv[k] = piv[m]
            piv[m] = tmp_i
        d = LU[k, k]
        for i in range(k + 1, n):
            LU[i, k] /= d
            f = LU[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    LU[i, j] -= f * LU[k, j]
    return LU, piv


@numba.njit(cache=True)
def _lu_solve(LU, piv, b):
    n = b.size
    x = np.empty(n)
    for i in range(n):
        x[i] = b[piv[i]]
    for i in range(n):
        s = x[i]
        for j in range(i):
            s -= LU[i, j] * x[j]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= LU[i, j] * x[j]
        x[i] = s / LU[i, i]
    return x


@numba.njit(cache=True)
def _iteration_matrix(t, y, p, gh, scale):
    J = jacobian_compiled(t, y, p, scale)
    n = y.size
    A = -gh * J
    for i in range(n):
        A[i, i] += 1.0
    return _lu_factor(A)


@numba.njit(cache=True)
def _stage(t, y, base, K, gh, LU, piv, p, wscale, tol, max_newton, eta):
    """Solve K = f(t, base + gh K) by simplified Newton; returns (K, iterations, converged, eta).

    ``eta`` < 0: the displacement test (accept when the last update ``|gh dK|`` is below ``tol`` in the error
    weights ``wscale``). ``eta`` >= 0: Hairer and Wanner's rate-based test (Solving ODEs II, IV.8, (8.10)-(8.11)):
    the error of the iterate is estimated as ``eta |gh dK|`` with ``eta = theta / (1 - theta)``, ``theta`` the
    contraction rate of the last two updates (the first update uses the previous stage's ``eta``, raised to 0.8
    and floored at the rounding level, as in RADAU5); accept when that estimate is below ``tol``; a rate >= 1 fails
    the stage. The returned ``eta`` is the stage's last (for the next stage)."""
    n = y.size
    err_old = 0.0
    for it in range(max_newton):
        ys = base + gh * K
        G = K - model.rhs(t, ys, p)
        dK = _lu_solve(LU, piv, -G)
        K = K + dK
        err = 0.0
        for i in range(n):
            e = abs(gh * dK[i]) / wscale[i]
            if e > err:
                err = e
        if eta < 0.0:
            if err < tol:
                return K, it + 1, True, eta
            continue
        if it == 0:
            eta = max(eta, 1e-16) ** 0.8
        else:
            theta = err / err_old if err_old > 0.0 else 0.0
            if theta >= 1.0:
                return K, it + 1, False, eta
            eta = theta / (1.0 - theta)
        if eta * err < tol or err == 0.0:
            return K, it + 1, True, eta
        err_old = err
    return K, max_newton, False, eta


def element_columns(n_plates: int) -> int:
    """Columns of one sample's force elements (:func:`_sample_elements`) for ``n_plates`` plates."""
    return 3 * n_plates + 2 * (1 + 2 * n_plates) + 3 * n_plates


def split_elements(E: np.ndarray, n_plates: int):
    """(mesh_f, mesh_d, bearing, contacts, mesh_w) of :func:`lumped.compiled.postprocess_compiled` from the rows
    ``E`` (n_t, :func:`element_columns`) of :func:`_sample_elements`."""
    n, n_t = n_plates, E.shape[0]
    nb = 2 * (1 + 2 * n)
    return (E[:, :n], E[:, n : 2 * n], E[:, 2 * n : 2 * n + nb].reshape(n_t, 1 + 2 * n, 2),
            E[:, 2 * n + nb : 3 * n + nb], E[:, 3 * n + nb :].reshape(n_t, n, 3))


@numba.njit(cache=True)
def _sample_elements(t, y, p, row):
    """The force elements of :func:`lumped.model.evaluate` at the state ``y`` into ``row`` (the layout of
    :func:`split_elements`)."""
    n_dof = y.size // 2
    n = p.n_plates
    gen, f, d, b, c, w = model.evaluate(t, y[:n_dof].copy(), y[n_dof:].copy(), p)
    row[:n] = f
    row[n : 2 * n] = d
    nb = 2 * (1 + 2 * n)
    row[2 * n : 2 * n + nb] = b.ravel()
    row[2 * n + nb : 3 * n + nb] = c
    row[3 * n + nb :] = w.ravel()


@numba.njit(cache=True)
def sdirk_integrate(y0, t_out, n_sub, p, scale, rtol, max_newton, jac_every, limit_q, LU, piv, lu_state, kstate,
                    predictor, kappa, elements):
    """Integrate from t_out[0] with y0; returns (Y (n_out, n), R (n_out, n), status, t_stop, steps, jac_evals,
    newton, halved, LU, piv): ``R`` the derivative of the state at each sample from the method (the last stage's
    ``K2``: the method is stiffly accurate, its new state is the last stage's, so ``K2`` is the derivative the step
    ends with, not ``f`` at the state amplified by the Newton residual; ``R[0]`` is ``kstate[0]``), ``newton`` the
    Newton iterations of the accepted and failed stages (one right-hand side each), ``halved`` the steps halved,
    ``LU``, ``piv`` the last iteration matrix's factors.

    ``LU``, ``piv``, ``lu_state`` (2,: its step and the steps taken since its Jacobian; updated in place): the
    iteration matrix a previous call left (an empty ``LU`` to start afresh), so that consecutive calls over
    consecutive samples reuse it. The matrix ``I - gamma h J`` is reused while the step differs from the one it
    was built for by at most :data:`REUSE_STEP_RTOL` (a simplified Newton iteration converges with it all the
    same; the last substep of a sample differs from the others only by the rounding of ``t``).

    ``kstate`` (3, n) and ``lu_state[2:5]`` carry the stages across calls (updated in place): ``kstate[0]`` the
    derivative at ``y0`` (the previous call's last ``K2``; ``f(t, y0)`` when ``lu_state[2]`` is 0), ``kstate[1]``
    the last step's first stage, ``lu_state[3]`` that step's size, ``lu_state[4]`` the last Newton rate estimate.
    ``predictor``: 0 each stage starts from the last stage derivative (``K2`` for stage 1, ``K1`` for stage 2);
    1 stage 1 starts from the previous step's two stages extrapolated linearly to its time (``K2 + (K2 - K1) g h /
    ((1 - g) h_prev)``); 2 also stage 2 from ``K2_prev`` and ``K1`` extrapolated to its time. ``kappa`` < 0: the
    displacement test of :func:`_stage` at 1 (the Newton tolerance ``rtol``); ``kappa`` > 0: the rate-based test
    at ``kappa`` (the estimated iterate error below ``kappa rtol``).

    ``elements`` (n_out, m): when m > 0, row k >= 1 receives :func:`_sample_elements` at the sample (the force
    elements of :func:`lumped.model.evaluate` right after the step that reached it, while the tooth-pair mesh's
    kept contacts are those of the step's last Newton iteration, within the Newton residual of the sample: they
    serve it instead of a full search, ``reducer.ltca.table_mesh_forces``); row 0 is left to the caller.

    ``n_sub`` nominal steps per output interval. A step whose Newton iteration fails even with a fresh
    Jacobian is halved (down to 2^-MAX_HALVINGS of the nominal step; the kinks of the dead zones need this)
    and grows back by doubling. status 0 ok, 1 non-finite state, 2 runaway (|q| above ``limit_q``),
    3 Newton failed at the smallest step; on status 1 and 2 the last row of Y is the diverged state at t_stop.
    ``scale`` (n,): typical magnitudes (floor of the error weights).
    """
    n = y0.size
    n_dof = n // 2
    n_out = t_out.size
    Y = np.empty((n_out, n))
    R = np.empty((n_out, n))
    Y[0] = y0
    y = y0.copy()
    g = 1.0 - math.sqrt(0.5)
    t = t_out[0]
    h_nom = (t_out[1] - t_out[0]) / n_sub if n_out > 1 else 0.0
    hh = h_nom
    if LU.shape[0] == n:
        h_lu = lu_state[0]
        since_jac = int(lu_state[1])
        jac_evals = 0
    else:
        LU, piv = _iteration_matrix(t, y, p, g * hh, scale)
        h_lu = hh
        since_jac = 0
        jac_evals = 1
    steps = 0
    newton = 0
    halved = 0
    have_prev = lu_state[2] > 0.0
    if have_prev:
        K1 = kstate[0].copy()
        K1_prev = kstate[1].copy()
        h_prev = lu_state[3]
    else:
        K1 = model.rhs(t, y, p)
        K1_prev = K1.copy()
        h_prev = 0.0
    eta = (lu_state[4] if have_prev else 1.0) if kappa > 0.0 else -1.0
    tol = kappa if kappa > 0.0 else 1.0
    R[0] = K1
    wscale = np.empty(n)
    for k in range(1, n_out):
        t_end = t_out[k]
        h_nom = (t_out[k] - t_out[k - 1]) / n_sub
        hh = min(hh, h_nom)
        while t_end - t > 1e-9 * h_nom:
            h = min(hh, t_end - t)
            if t_end - t - h < 1e-6 * h_nom:
                h = t_end - t
            for i in range(n):
                wscale[i] = rtol * max(abs(y[i]), scale[i])
            ok = False
            for attempt in range(2):
                if since_jac >= jac_every or attempt == 1 or abs(h - h_lu) > REUSE_STEP_RTOL * h_nom:
                    LU, piv = _iteration_matrix(t, y, p, g * h, scale)
                    h_lu = h
                    since_jac = 0
                    jac_evals += 1
                if predictor >= 1 and h_prev > 0.0 and attempt == 0:
                    K1g = K1 + (K1 - K1_prev) * (g * h / ((1.0 - g) * h_prev))
                else:
                    K1g = K1
                K1s, it1, c1, eta1 = _stage(t + g * h, y, y, K1g, g * h, LU, piv, p, wscale, tol, max_newton, eta)
                newton += it1
                if not c1:
                    continue
                base = y + h * (1.0 - g) * K1s
                if predictor >= 2 and attempt == 0:
                    K2g = K1s + (K1s - K1) * ((1.0 - g) / g)
                else:
                    K2g = K1s
                K2, it2, c2, eta2 = _stage(t + h, y, base, K2g, g * h, LU, piv, p, wscale, tol, max_newton, eta1)
                newton += it2
                if not c2:
                    continue
                ok = True
                eta = eta2
                if it1 + it2 > 6:
                    since_jac = jac_every  # refresh next step
                break
            if not ok:
                hh = 0.5 * h
                halved += 1
                h_prev = 0.0  # no extrapolation across a failed step
                if hh < h_nom / 2.0**MAX_HALVINGS:
                    return Y[:k], R[:k], 3, t, steps, jac_evals, newton, halved, LU, piv
                continue
            y = base + h * g * K2
            K1_prev = K1s
            h_prev = h
            K1 = K2
            t += h
            steps += 1
            since_jac += 1
            if hh < h_nom:
                hh = min(2.0 * hh, h_nom)
            for i in range(n):
                if not math.isfinite(y[i]):
                    Y[k] = y  # the diverged state, so that the message names where it went
                    R[k] = K1
                    return Y[: k + 1], R[: k + 1], 1, t, steps, jac_evals, newton, halved, LU, piv
            for i in range(n_dof):
                if abs(y[i]) > limit_q[i]:
                    Y[k] = y  # the diverged state, so that the message names where it went
                    R[k] = K1
                    return Y[: k + 1], R[: k + 1], 2, t, steps, jac_evals, newton, halved, LU, piv
        t = t_end
        Y[k] = y
        R[k] = K1
        if elements.shape[1] > 0:
            _sample_elements(t, y, p, elements[k])
    lu_state[0] = h_lu
    lu_state[1] = since_jac
    lu_state[2] = 1.0
    lu_state[3] = h_prev
    lu_state[4] = max(eta, 0.0)
    kstate[0] = K1
    kstate[1] = K1_prev
    return Y, R, 0, t, steps, jac_evals, newton, halved, LU, piv


class SDIRK(Integrator):
    """The compiled SDIRK of this module (the registry's ``"sdirk"``); ``rtol`` is its Newton tolerance relative to
    the state's scale, ``substeps`` its steps per output sample. ``predictor`` and ``newton_kappa``: the stage
    predictor and the Newton stopping test of :func:`sdirk_integrate` (class defaults :data:`PREDICTOR`,
    :data:`NEWTON_KAPPA`; an instance may set others, as the benchmarks' comparisons do).

    Its info carries ``rates`` (n_t, 2 n_dof): the derivative of the state at each sample from the method (the
    last stage, :func:`sdirk_integrate`), which :func:`lumped.solve.run` reports as the acceleration, and (with
    ``sample_elements``) ``elements`` (n_t, :func:`element_columns`): the force elements at the samples from
    within the integration (:func:`split_elements`; row 0 left unset: the caller's)."""

    name = "sdirk"
    compiled_rhs = True
    predictor = PREDICTOR
    newton_kappa = NEWTON_KAPPA
    sample_elements = True

    def first_use_compiles(self) -> bool:
        return not sdirk_integrate.signatures

    def integrate(self, p, t_out, y0, *, rtol, scale, limits, advance, substeps, jac_every, max_newton):
        if substeps < 1:
            raise DesignError(f"substeps: {substeps} is not allowed; must be an integer >= 1")
        n = y0.size
        chunks = np.array_split(np.arange(t_out.size), min(200, max(1, t_out.size // 50)))
        Y = np.empty((t_out.size, n))
        R = np.empty((t_out.size, n))
        Y[0] = y0
        y = y0
        steps = jac_evals = newton = halved = 0
        LU, piv, lu_state = np.empty((0, 0)), np.empty(0, dtype=np.int64), np.zeros(5)
        kstate = np.zeros((2, n))
        E = np.empty((t_out.size, element_columns(p.n_plates) if self.sample_elements else 0))
        for idx in chunks:
            lo = max(idx[0] - 1, 0)
            seg = t_out[lo : idx[-1] + 1]
            if seg.size < 2:
                continue
            Ys, Rs, status, t_stop, s, je, ne, ha, LU, piv = sdirk_integrate(
                y, seg, substeps, p, scale, rtol, max_newton, jac_every, limits, LU, piv, lu_state, kstate,
                int(self.predictor), float(self.newton_kappa), E[lo : idx[-1] + 1]
            )
            steps += s
            jac_evals += je
            newton += ne
            halved += ha
            if status != 0:
                check_divergence(status, t_stop, Ys[-1] if len(Ys) else y, p, limits)
            Y[lo : idx[-1] + 1] = Ys
            R[lo : idx[-1] + 1] = Rs  # Rs[0] is the previous call's last K2 (kstate), the same row
            y = Ys[-1].copy()
            if advance is not None:
                advance(seg[-1] - seg[0])
        return Y, {"steps": steps, "jacobians": jac_evals, "newton_iterations": newton, "halved_steps": halved,
                   "substeps": substeps, "rtol": rtol, "predictor": int(self.predictor),
                   "newton_kappa": float(self.newton_kappa), "rates": R,
                   **({"elements": E} if self.sample_elements else {})}
