"""``"sdirk"``, the fast path: a two-stage, L-stable, stiffly accurate SDIRK method of order 2 (Alexander 1977;
gamma = 1 - 1/sqrt 2) compiled with numba over the *same* :func:`lumped.model.rhs` source as the reference.

Fixed substeps per output sample; simplified Newton with a finite-difference Jacobian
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
def _stage(t, y, base, K, gh, LU, piv, p, wscale, tol, max_newton):
    """Solve K = f(t, base + gh K) by simplified Newton; returns (K, iterations, converged)."""
    n = y.size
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
        if err < tol:
            return K, it + 1, True
    return K, max_newton, False


@numba.njit(cache=True)
def sdirk_integrate(y0, t_out, n_sub, p, scale, rtol, max_newton, jac_every, limit_q, LU, piv, lu_state):
    """Integrate from t_out[0] with y0; returns (Y (n_out, n), status, t_stop, steps, jac_evals, newton, halved,
    LU, piv): ``newton`` the Newton iterations of the accepted and failed stages (one right-hand side each),
    ``halved`` the steps halved, ``LU``, ``piv`` the last iteration matrix's factors.

    ``LU``, ``piv``, ``lu_state`` (2,: its step and the steps taken since its Jacobian; updated in place): the
    iteration matrix a previous call left (an empty ``LU`` to start afresh), so that consecutive calls over
    consecutive samples reuse it. The matrix ``I - gamma h J`` is reused while the step differs from the one it
    was built for by at most :data:`REUSE_STEP_RTOL` (a simplified Newton iteration converges with it all the
    same; the last substep of a sample differs from the others only by the rounding of ``t``).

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
    K1 = model.rhs(t, y, p)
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
                K1s, it1, c1 = _stage(t + g * h, y, y, K1, g * h, LU, piv, p, wscale, 1.0, max_newton)
                newton += it1
                if not c1:
                    continue
                base = y + h * (1.0 - g) * K1s
                K2, it2, c2 = _stage(t + h, y, base, K1s, g * h, LU, piv, p, wscale, 1.0, max_newton)
                newton += it2
                if not c2:
                    continue
                ok = True
                if it1 + it2 > 6:
                    since_jac = jac_every  # refresh next step
                break
            if not ok:
                hh = 0.5 * h
                halved += 1
                if hh < h_nom / 2.0**MAX_HALVINGS:
                    return Y[:k], 3, t, steps, jac_evals, newton, halved, LU, piv
                continue
            y = base + h * g * K2
            K1 = K2
            t += h
            steps += 1
            since_jac += 1
            if hh < h_nom:
                hh = min(2.0 * hh, h_nom)
            for i in range(n):
                if not math.isfinite(y[i]):
                    Y[k] = y  # the diverged state, so that the message names where it went
                    return Y[: k + 1], 1, t, steps, jac_evals, newton, halved, LU, piv
            for i in range(n_dof):
                if abs(y[i]) > limit_q[i]:
                    Y[k] = y  # the diverged state, so that the message names where it went
                    return Y[: k + 1], 2, t, steps, jac_evals, newton, halved, LU, piv
        t = t_end
        Y[k] = y
    lu_state[0] = h_lu
    lu_state[1] = since_jac
    return Y, 0, t, steps, jac_evals, newton, halved, LU, piv


class SDIRK(Integrator):
    """The compiled SDIRK of this module (the registry's ``"sdirk"``); ``rtol`` is its Newton tolerance relative to
    the state's scale, ``substeps`` its steps per output sample."""

    name = "sdirk"
    compiled_rhs = True

    def first_use_compiles(self) -> bool:
        return not sdirk_integrate.signatures

    def integrate(self, p, t_out, y0, *, rtol, scale, limits, advance, substeps, jac_every, max_newton):
        if substeps < 1:
            raise DesignError(f"substeps: {substeps} is not allowed; must be an integer >= 1")
        n = y0.size
        chunks = np.array_split(np.arange(t_out.size), min(200, max(1, t_out.size // 50)))
        Y = np.empty((t_out.size, n))
        Y[0] = y0
        y = y0
        steps = jac_evals = newton = halved = 0
        LU, piv, lu_state = np.empty((0, 0)), np.empty(0, dtype=np.int64), np.zeros(2)
        for idx in chunks:
            lo = max(idx[0] - 1, 0)
            seg = t_out[lo : idx[-1] + 1]
            if seg.size < 2:
                continue
            Ys, status, t_stop, s, je, ne, ha, LU, piv = sdirk_integrate(
                y, seg, substeps, p, scale, rtol, max_newton, jac_every, limits, LU, piv, lu_state
            )
            steps += s
            jac_evals += je
            newton += ne
            halved += ha
            if status != 0:
                check_divergence(status, t_stop, Ys[-1] if len(Ys) else y, p, limits)
            Y[lo : idx[-1] + 1] = Ys
            y = Ys[-1].copy()
            if advance is not None:
                advance(seg[-1] - seg[0])
        return Y, {"steps": steps, "jacobians": jac_evals, "newton_iterations": newton, "halved_steps": halved,
                   "substeps": substeps, "rtol": rtol}
