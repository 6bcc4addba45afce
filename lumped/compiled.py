"""The compiled twins (numba) of :mod:`lumped.model`'s functions, over the same source: the right-hand side, its
finite-difference Jacobian (the full one for scipy's integrators; the acceleration's blocks alone for the SDIRK's
reduced Newton solve) and the force elements at the samples (the run's post-processing)."""

from __future__ import annotations

import numba
import numpy as np

from lumped import model
from reducer import jitcache

jitcache.install()  # before the cache=True decorators: the suite's cache stamp (reducer/jitcache.py)


@numba.njit(cache=True)
def rhs_compiled(t, y, p):
    """Compiled twin of :func:`lumped.model.rhs` (same source)."""
    return model.rhs(t, y, p)


@numba.njit(cache=True)
def _fd_jacobian(t, y, f0, p, scale):
    n = y.size
    J = np.empty((n, n))
    yp = y.copy()
    for j in range(n):
        h = 1e-7 * max(abs(y[j]), scale[j])
        yp[j] = y[j] + h
        f1 = model.rhs(t, yp, p)
        for i in range(n):
            J[i, j] = (f1[i] - f0[i]) / h
        yp[j] = y[j]
    return J


@numba.njit(cache=True)
def jacobian_compiled(t, y, p, scale):
    """Finite-difference Jacobian d rhs / d y, shape (2 n_dof, 2 n_dof); ``scale`` (2 n_dof,) floors the
    differencing steps (1e-7 of ``max(|y_j|, scale_j)``)."""
    return _fd_jacobian(t, y, model.rhs(t, y, p), p, scale)


@numba.njit(cache=True)
def acceleration_jacobian_into(t, y, p, scale, Jq, Jv, a0, a1, yp, work):
    """The acceleration's rows of :func:`jacobian_compiled` (the others, ``d v / d (q, v) = (0, I)``, are known):
    ``d acc / d q`` into ``Jq`` and ``d acc / d v`` into ``Jv`` (n_dof, n_dof), the same forward differences (the
    same steps, the columns in the same order) with :func:`lumped.model.acceleration_into` and no allocation.
    Scratch: ``a0`` (n_dof,) receives the acceleration at ``y``, ``a1`` (n_dof,), ``yp`` (2 n_dof,), ``work`` the
    scratch of :func:`lumped.model.evaluate_into`."""
    n = y.size
    m = n // 2
    model.acceleration_into(t, y[:m], y[m:], p, a0, work)
    for j in range(n):
        yp[j] = y[j]
    for j in range(n):
        h = 1e-7 * max(abs(y[j]), scale[j])
        yp[j] = y[j] + h
        model.acceleration_into(t, yp[:m], yp[m:], p, a1, work)
        if j < m:
            for i in range(m):
                Jq[i, j] = (a1[i] - a0[i]) / h
        else:
            for i in range(m):
                Jv[i, j - m] = (a1[i] - a0[i]) / h
        yp[j] = y[j]


@numba.njit(cache=True)
def postprocess_compiled(t, Y, p):
    """Force elements and accelerations at each sample: shapes (n_t, N), (n_t, N), (n_t, 1+2N, 2), (n_t, N),
    (n_t, n_dof), (n_t, N, 3) (each mesh's force and torque on W)."""
    n_t = t.size
    n = p.n_plates
    n_dof = model.dof_count(p)
    mesh_f = np.empty((n_t, n))
    mesh_d = np.empty((n_t, n))
    bear = np.empty((n_t, 1 + 2 * n, 2))
    cont = np.empty((n_t, n))
    acc = np.empty((n_t, n_dof))
    mesh_w = np.empty((n_t, n, 3))
    for k in range(n_t):
        q = Y[k, :n_dof].copy()
        v = Y[k, n_dof:].copy()
        gen, f, d, b, c, w = model.evaluate(t[k], q, v, p)
        mesh_f[k] = f
        mesh_d[k] = d
        bear[k] = b
        cont[k] = c
        mesh_w[k] = w
        acc[k] = model.acceleration_from(t[k], gen, p)
    return mesh_f, mesh_d, bear, cont, acc, mesh_w
