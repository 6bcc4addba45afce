"""``"sdirk"``, the fast path: a two-stage, L-stable, stiffly accurate SDIRK method of order 2 (Alexander 1977;
gamma = 1 - 1/sqrt 2) compiled with numba over the *same* :func:`lumped.model.rhs` source as the reference.

Fixed substeps per output sample; simplified Newton (stages started from the last two stage derivatives
extrapolated, a rate-based stopping test: :data:`PREDICTOR`, :data:`NEWTON_KAPPA`) with a finite-difference Jacobian
of the acceleration (:func:`lumped.compiled.acceleration_jacobian_into`) refreshed every ``jac_every`` steps (and
whenever Newton is slow); each Newton iteration's linear system reduced from the 2 n_dof unknowns of the first-order
state to the n_dof of the accelerations (:func:`_iteration_matrix_into`), solved by a small LU with partial pivoting
written out here (numba has no scipy.linalg); no allocation per step (the right-hand sides are
:func:`lumped.model.acceleration_into` into arrays allocated once per call). A step whose Newton iteration fails
even with a fresh Jacobian is halved (down to 2^-:data:`MAX_HALVINGS` of the nominal step: the kinks of the dead
zones need this) and grows back by doubling.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from lumped import model
from lumped.compiled import acceleration_jacobian_into, rhs_compiled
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
the tooth-pair model and 36% fewer on the Table-2 mesh (``comparison/lumped_convergence.py``, docs/benchmarks.md)."""
NEWTON_KAPPA = 0.1
"""The Newton stopping test (:func:`sdirk_integrate`'s ``kappa``): the rate-based test accepting an iterate whose
estimated error is below 0.1 of the Newton tolerance (< 0: the displacement test, the scheme before). Larger
values (0.3, 1) save a further 8-18% of the iterations and move the tooth-pair goldens by 1-1.5 of their bounds
without bringing them closer to a refined run (docs/benchmarks.md, "The judged lumped model")."""


@numba.njit(cache=True)
def _lu_factor_into(LU, piv):
    """LU factorisation with partial pivoting of the matrix in ``LU``, in place; the row order into ``piv``. The
    diagonal of ``U`` is stored as its reciprocals (:func:`_lu_solve_into` multiplies by them: no division on the
    back substitution's chain)."""
    n = LU.shape[0]
    for k in range(n):
        piv[k] = k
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
    for k in range(n):
        LU[k, k] = 1.0 / LU[k, k]


@numba.njit(cache=True)
def _lu_solve_into(LU, piv, b, x):
    """``x`` = the solution of ``A x = b`` from :func:`_lu_factor_into`'s factors of ``A`` (``x`` not ``b``)."""
    n = b.size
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
        x[i] = s * LU[i, i]


@numba.njit(cache=True)
def _reduced_matrix_into(Jq, Jv, gh, LU, piv):
    """The reduced iteration matrix ``I - gh Jv - gh^2 Jq`` (n_dof, n_dof) factored into ``LU``, ``piv``
    (:func:`_lu_factor_into`). For ``y = (q, v)`` the Jacobian of the right-hand side is ``J = [[0, I], [Jq,
    Jv]]`` (``Jq`` = d acc / d q, ``Jv`` = d acc / d v), and ``(I - gh J) (dq, dv) = (r1, r2)`` is, eliminating
    ``dq = r1 + gh dv``, ``(I - gh Jv - gh^2 Jq) dv = r2 + gh Jq r1`` (:func:`_reduced_solve_into`): an n_dof
    system in place of the 2 n_dof one (4x fewer operations per solve, 8x fewer per factorisation), the same
    Newton iterates."""
    m = Jq.shape[0]
    gh2 = gh * gh
    for i in range(m):
        for k in range(m):
            LU[i, k] = -gh * Jv[i, k] - gh2 * Jq[i, k]
        LU[i, i] += 1.0
    _lu_factor_into(LU, piv)


@numba.njit(cache=True, inline="always")
def _reduced_solve_into(LU, piv, Jq, gh, r1, r2, b, dq, dv):
    """The solution ``(dq, dv)`` of ``(I - gh J) (dq, dv) = (r1, r2)`` from :func:`_reduced_matrix_into`'s factors
    (``Jq`` the block it was built with; ``b`` (n_dof,) scratch)."""
    m = r1.size
    for i in range(m):
        s = 0.0
        for k in range(m):
            s += Jq[i, k] * r1[k]
        b[i] = r2[i] + gh * s
    _lu_solve_into(LU, piv, b, dv)
    for i in range(m):
        dq[i] = r1[i] + gh * dv[i]


@numba.njit(cache=True)
def _iteration_matrix_into(t, y, p, gh, scale, LU, piv, Jq, Jv, a0, a1, yp, work):
    """:func:`_reduced_matrix_into` with ``Jq``, ``Jv`` the acceleration's finite-difference Jacobian at ``(t, y)``
    (:func:`lumped.compiled.acceleration_jacobian_into`, into ``Jq`` and ``Jv``; ``Jq`` is kept for
    :func:`_reduced_solve_into`; ``a0``, ``a1``, ``yp``, ``work`` its scratch)."""
    acceleration_jacobian_into(t, y, p, scale, Jq, Jv, a0, a1, yp, work)
    _reduced_matrix_into(Jq, Jv, gh, LU, piv)


@numba.njit(cache=True, inline="always")
def _stage(t, base, K, gh, LU, piv, Jq, p, wscale, tol, max_newton, eta, ys, a, r1, r2, b, dq, dv, work):
    """Solve K = f(t, base + gh K) by simplified Newton, ``K`` (2 n_dof,) the starting value, updated in place;
    returns (iterations, converged, eta). The linear system of each iteration, ``(I - gh J) dK = -G`` with
    ``G = K - f(t, base + gh K)``, is solved reduced to n_dof unknowns (:func:`_iteration_matrix_into`: ``-G =
    (r1, r2)``, :func:`_reduced_solve_into`). Scratch: ``ys`` (2 n_dof,), ``a``, ``r1``, ``r2``, ``b``, ``dq``, ``dv``
    (n_dof,), ``work`` (:func:`lumped.model.evaluate_into`'s).

    ``eta`` < 0: the displacement test (accept when the last update ``|gh dK|`` is below ``tol`` in the error
    weights, ``wscale`` their reciprocals). ``eta`` >= 0: Hairer and Wanner's rate-based test (Solving ODEs II, IV.8,
    (8.10)-(8.11)): the error of the iterate is estimated as ``eta |gh dK|`` with ``eta = theta / (1 - theta)``,
    ``theta`` the contraction rate of the last two updates (the first update uses the previous stage's ``eta``,
    raised to 0.8 and floored at the rounding level, as in RADAU5); accept when that estimate is below ``tol``; a rate
    >= 1 fails the stage. The returned ``eta`` is the stage's last (for the next stage)."""
    n = K.size
    m = n // 2
    err_old = 0.0
    for it in range(max_newton):
        for i in range(n):
            ys[i] = base[i] + gh * K[i]
        model.acceleration_into(t, ys[:m], ys[m:], p, a, work)
        for i in range(m):  # -G = f(t, ys) - K
            r1[i] = ys[m + i] - K[i]
            r2[i] = a[i] - K[m + i]
        _reduced_solve_into(LU, piv, Jq, gh, r1, r2, b, dq, dv)
        err = 0.0
        for i in range(m):
            K[i] += dq[i]
            K[m + i] += dv[i]
            e = abs(gh * dq[i]) * wscale[i]
            if e > err:
                err = e
            e = abs(gh * dv[i]) * wscale[m + i]
            if e > err:
                err = e
        if eta < 0.0:
            if err < tol:
                return it + 1, True, eta
            continue
        if it == 0:
            eta = max(eta, 1e-16) ** 0.8
        else:
            theta = err / err_old if err_old > 0.0 else 0.0
            if theta >= 1.0:
                return it + 1, False, eta
            eta = theta / (1.0 - theta)
        if eta * err < tol or err == 0.0:
            return it + 1, True, eta
        err_old = err
    return max_newton, False, eta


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
def _sample_elements(t, y, p, row, work):
    """The force elements of :func:`lumped.model.evaluate` at the state ``y`` into ``row`` (the layout of
    :func:`split_elements`); ``work`` the scratch of :func:`lumped.model.evaluate_into`."""
    n_dof = y.size // 2
    n = p.n_plates
    model.evaluate_into(t, y[:n_dof], y[n_dof:], p, work)
    gen, f, d, b, c, w, law = work
    nb = 2 * (1 + 2 * n)
    for i in range(n):
        row[i] = f[i]
        row[n + i] = d[i]
        row[2 * n + nb + i] = c[i]
        for k in range(3):
            row[3 * n + nb + 3 * i + k] = w[i, k]
    for i in range(1 + 2 * n):
        row[2 * n + 2 * i] = b[i, 0]
        row[2 * n + 2 * i + 1] = b[i, 1]


@numba.njit(cache=True)
def sdirk_integrate(y0, t_out, n_sub, p, scale, rtol, max_newton, jac_every, limit_q, LU, piv, Jq, lu_state, kstate,
                    predictor, kappa, Y, R, elements, chunk_ends):
    """Integrate from t_out[0] with y0 into ``Y`` (n_out, n) and ``R`` (n_out, n), the caller's; returns (status,
    t_stop, last, steps, jac_evals, newton, halved): ``R`` the derivative of the state at each sample from the
    method (the last stage's ``K2``: the method is stiffly accurate, its new state is the last stage's, so ``K2`` is
    the derivative the step ends with, not ``f`` at the state amplified by the Newton residual; ``R[0]`` is
    ``kstate[0]``), ``last`` the last row written (on status 1 and 2 the diverged state at t_stop; on status 3 the
    last sample reached), ``newton`` the Newton iterations of the accepted and failed stages (one right-hand side
    each), ``halved`` the steps halved. No allocation per step: the stages, the Newton iterations and the Jacobians
    work in arrays allocated once per call.

    ``chunk_ends`` (increasing sample indices, the last ``n_out - 1``): the step, when halved, grows back towards the
    nominal one by doubling, and restarts at the nominal step after each of these samples (the integrator's chunks
    of samples between progress reports: one call over several chunks gives the results of one call per chunk).

    ``LU``, ``piv``, ``Jq`` (n_dof, n_dof), (n_dof,), (n_dof, n_dof) and ``lu_state`` (6,: its step, the steps
    taken since its Jacobian, ..., ``lu_state[5]`` 1 when ``LU`` holds a matrix): the reduced iteration matrix
    (:func:`_iteration_matrix_into`) a previous call left, updated in place, so that consecutive calls over
    consecutive samples reuse it. The matrix is reused while the step differs from the one it was built for by at
    most :data:`REUSE_STEP_RTOL` (a simplified Newton iteration converges with it all the same; the last substep of
    a sample differs from the others only by the rounding of ``t``).

    ``kstate`` (2, n) and ``lu_state[2:5]`` carry the stages across calls (updated in place): ``kstate[0]`` the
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
    3 Newton failed at the smallest step.
    ``scale`` (n,): typical magnitudes (floor of the error weights).
    """
    n = y0.size
    m = n // 2
    n_out = t_out.size
    # the work arrays of every step (allocated once per call)
    work = (np.empty(m), np.empty(p.n_plates), np.empty(p.n_plates), np.empty((1 + 2 * p.n_plates, 2)),
            np.empty(p.n_plates), np.empty((p.n_plates, 3)), np.empty(6))
    Jv = np.empty((m, m))
    ys = np.empty(n)
    yp = np.empty(n)
    a = np.empty(m)
    a1 = np.empty(m)
    r1 = np.empty(m)
    r2 = np.empty(m)
    b = np.empty(m)
    dq = np.empty(m)
    dv = np.empty(m)
    base = np.empty(n)
    K1 = np.empty(n)
    K1_prev = np.empty(n)
    K1s = np.empty(n)
    K2 = np.empty(n)
    wscale = np.empty(n)
    y = y0.copy()
    for i in range(n):
        Y[0, i] = y0[i]
    g = 1.0 - math.sqrt(0.5)
    t = t_out[0]
    h_nom = (t_out[1] - t_out[0]) / n_sub if n_out > 1 else 0.0
    hh = h_nom
    if lu_state[5] > 0.0:
        h_lu = lu_state[0]
        since_jac = int(lu_state[1])
        jac_evals = 0
    else:
        _iteration_matrix_into(t, y, p, g * hh, scale, LU, piv, Jq, Jv, a, a1, yp, work)
        h_lu = hh
        since_jac = 0
        jac_evals = 1
    steps = 0
    newton = 0
    halved = 0
    have_prev = lu_state[2] > 0.0
    if have_prev:
        for i in range(n):
            K1[i] = kstate[0, i]
            K1_prev[i] = kstate[1, i]
        h_prev = lu_state[3]
    else:
        for i in range(m):
            K1[i] = y[m + i]
        model.acceleration_into(t, y[:m], y[m:], p, a, work)
        for i in range(m):
            K1[m + i] = a[i]
        for i in range(n):
            K1_prev[i] = K1[i]
        h_prev = 0.0
    eta = (lu_state[4] if have_prev else 1.0) if kappa > 0.0 else -1.0
    tol = kappa if kappa > 0.0 else 1.0
    for i in range(n):
        R[0, i] = K1[i]
    chunk = 0
    for k in range(1, n_out):
        t_end = t_out[k]
        h_nom = (t_out[k] - t_out[k - 1]) / n_sub
        hh = min(hh, h_nom)
        while t_end - t > 1e-9 * h_nom:
            h = min(hh, t_end - t)
            if t_end - t - h < 1e-6 * h_nom:
                h = t_end - t
            for i in range(n):
                wscale[i] = 1.0 / (rtol * max(abs(y[i]), scale[i]))  # the error weights' reciprocals
            ok = False
            for attempt in range(2):
                if since_jac >= jac_every or attempt == 1 or abs(h - h_lu) > REUSE_STEP_RTOL * h_nom:
                    _iteration_matrix_into(t, y, p, g * h, scale, LU, piv, Jq, Jv, a, a1, yp, work)
                    h_lu = h
                    since_jac = 0
                    jac_evals += 1
                if predictor >= 1 and h_prev > 0.0 and attempt == 0:
                    c = g * h / ((1.0 - g) * h_prev)
                    for i in range(n):
                        K1s[i] = K1[i] + (K1[i] - K1_prev[i]) * c
                else:
                    for i in range(n):
                        K1s[i] = K1[i]
                it1, c1, eta1 = _stage(t + g * h, y, K1s, g * h, LU, piv, Jq, p, wscale, tol, max_newton, eta,
                                       ys, a, r1, r2, b, dq, dv, work)
                newton += it1
                if not c1:
                    continue
                c = h * (1.0 - g)
                for i in range(n):
                    base[i] = y[i] + c * K1s[i]
                if predictor >= 2 and attempt == 0:
                    c = (1.0 - g) / g
                    for i in range(n):
                        K2[i] = K1s[i] + (K1s[i] - K1[i]) * c
                else:
                    for i in range(n):
                        K2[i] = K1s[i]
                it2, c2, eta2 = _stage(t + h, base, K2, g * h, LU, piv, Jq, p, wscale, tol, max_newton, eta1,
                                       ys, a, r1, r2, b, dq, dv, work)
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
                    return 3, t, k - 1, steps, jac_evals, newton, halved
                continue
            c = h * g
            for i in range(n):
                y[i] = base[i] + c * K2[i]
                K1_prev[i] = K1s[i]
                K1[i] = K2[i]
            h_prev = h
            t += h
            steps += 1
            since_jac += 1
            if hh < h_nom:
                hh = min(2.0 * hh, h_nom)
            diverged = 0
            for i in range(n):
                if not math.isfinite(y[i]):
                    diverged = 1
                    break
            if diverged == 0:
                for i in range(m):
                    if abs(y[i]) > limit_q[i]:
                        diverged = 2
                        break
            if diverged != 0:
                for i in range(n):  # the diverged state, so that the message names where it went
                    Y[k, i] = y[i]
                    R[k, i] = K1[i]
                return diverged, t, k, steps, jac_evals, newton, halved
        t = t_end
        for i in range(n):
            Y[k, i] = y[i]
            R[k, i] = K1[i]
        if elements.shape[1] > 0:
            _sample_elements(t, y, p, elements[k], work)
        if chunk < chunk_ends.size and k == chunk_ends[chunk]:
            chunk += 1
            hh = math.inf  # each chunk starts at the nominal step (the results of one call per chunk)
    lu_state[0] = h_lu
    lu_state[1] = since_jac
    lu_state[2] = 1.0
    lu_state[3] = h_prev
    lu_state[4] = max(eta, 0.0)
    lu_state[5] = 1.0
    for i in range(n):
        kstate[0, i] = K1[i]
        kstate[1, i] = K1_prev[i]
    return 0, t, n_out - 1, steps, jac_evals, newton, halved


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
        m = n // 2
        chunks = np.array_split(np.arange(t_out.size), min(200, max(1, t_out.size // 50)))
        ends = [int(idx[-1]) for idx in chunks if idx[-1] >= 1]  # the samples after which the step restarts
        Y = np.empty((t_out.size, n))
        R = np.empty((t_out.size, n))
        Y[0] = y0
        steps = jac_evals = newton = halved = 0
        LU, piv, Jq, lu_state = np.empty((m, m)), np.empty(m, dtype=np.int64), np.empty((m, m)), np.zeros(6)
        kstate = np.zeros((2, n))
        E = np.empty((t_out.size, element_columns(p.n_plates) if self.sample_elements else 0))
        # one call over every chunk when nothing reports progress (the same results: the step restarts at each
        # chunk's end all the same), else one call per chunk
        spans = [(0, ends[-1], np.array(ends, dtype=np.int64))] if advance is None and ends else [
            (lo, hi, np.array([hi - lo], dtype=np.int64)) for lo, hi in zip([0] + ends[:-1], ends, strict=True)]
        if not ends:  # a single sample: its derivative, for the caller's acceleration
            R[0] = rhs_compiled(t_out[0], y0, p)
        for lo, hi, chunk_ends in spans:
            if advance is None:
                chunk_ends = chunk_ends - lo
            status, t_stop, last, s, je, ne, ha = sdirk_integrate(
                Y[lo].copy(), t_out[lo : hi + 1], substeps, p, scale, rtol, max_newton, jac_every, limits, LU, piv,
                Jq, lu_state, kstate, int(self.predictor), float(self.newton_kappa), Y[lo : hi + 1], R[lo : hi + 1],
                E[lo : hi + 1], chunk_ends)
            steps += s
            jac_evals += je
            newton += ne
            halved += ha
            if status != 0:
                check_divergence(status, t_stop, Y[lo + last], p, limits)
            if advance is not None:
                advance(t_out[hi] - t_out[lo])
        return Y, {"steps": steps, "jacobians": jac_evals, "newton_iterations": newton, "halved_steps": halved,
                   "substeps": substeps, "rtol": rtol, "predictor": int(self.predictor),
                   "newton_kappa": float(self.newton_kappa), "rates": R,
                   **({"elements": E} if self.sample_elements else {})}
