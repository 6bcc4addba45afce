"""Time integration of the 12-DOF model (and its 13-DOF free-support-crank variant) and the run contract.

Integrators (registry :data:`METHODS`, like scipy's ``METHODS``):

``"rk45"``
    The reference: ``scipy.integrate.solve_ivp`` RK45 (the paper's method) with the Python/numpy right-hand
    side :func:`lumped.model.rhs`. Explicit, so its step is stability-limited by the bearing damping
    (largest real eigenvalue of the linearised first-order system about -7.5e5 1/s for the paper's design,
    i.e. steps of a few microseconds).
``"sdirk"`` (the fast path, default)
    A two-stage, L-stable, stiffly accurate SDIRK method of order 2 (Alexander 1977; gamma = 1 - 1/sqrt 2)
    compiled with numba over the *same* :func:`lumped.model.rhs` source. Fixed substeps per output sample;
    simplified Newton with a finite-difference Jacobian refreshed every ``jac_every`` steps (and whenever
    Newton is slow); a small LU with partial pivoting written out here (numba has no scipy.linalg).
``"lsoda"``, ``"radau"``
    scipy's stiff integrators with the compiled RHS (and compiled finite-difference Jacobian), for comparison
    by measurement (benchmarks/lumped_speed.py); their per-step Python overhead keeps them slower than sdirk.

Output is sampled at a fixed rate, ``sample_rate_hz`` (default 20 kHz: 114 samples per mesh period at
164.75 r/min, 52 at 360 r/min, and a Nyquist frequency of 10 kHz above the highest natural frequency of the
paper's design, 7.1 kHz). The sdirk integration step does not follow the sampling: it is at most
``DEFAULT_MAX_STEP_S`` (25 us; 12.5 us for the Ishikawa stiffness), reached with a whole number of steps per
sample, so a lower sample rate thins the output without coarsening the integration.

A run that produces a non-finite state or runs away (a translation larger than the eccentricity a_w or a
rotation larger than one tooth pitch 2 pi / z1 - far outside any elastic deflection) stops with
:class:`reducer.errors.SolverError` naming the simulated time.
"""

from __future__ import annotations

import logging
import math
import time as _time

import numba
import numpy as np

from lumped import model
from reducer import jitcache
from reducer import kinematics as kin
from reducer.errors import DesignError, SolverError
from reducer.results import make_result

jitcache.install()  # before the cache=True decorators: the suite's cache stamp (reducer/jitcache.py)

log = logging.getLogger(__name__)

METHODS = ("sdirk", "rk45", "lsoda", "radau")
DEFAULT_METHOD = "sdirk"
DEFAULT_SAMPLE_RATE_HZ = 20_000.0
DEFAULT_MAX_STEP_S = 1.0 / (2 * DEFAULT_SAMPLE_RATE_HZ)  # sdirk: 2 steps per sample at the default rate
SETTLING_TIME_CONSTANTS = 10.0
MAX_HALVINGS = 12


# ---------------------------------------------------------------------------------------------------------------
# Compiled kernels (numba) over the one definition in lumped.model
# ---------------------------------------------------------------------------------------------------------------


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
    """Finite-difference Jacobian d rhs / d y, shape (2 n_dof, 2 n_dof)."""
    return _fd_jacobian(t, y, model.rhs(t, y, p), p, scale)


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
def sdirk_integrate(y0, t_out, n_sub, p, scale, rtol, max_newton, jac_every, limit_q):
    """Integrate from t_out[0] with y0; returns (Y (n_out, n), status, t_stop, steps, jac_evals).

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
    LU, piv = _iteration_matrix(t, y, p, g * hh, scale)
    h_lu = hh
    since_jac = 0
    steps = 0
    jac_evals = 1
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
                if since_jac >= jac_every or attempt == 1 or abs(h - h_lu) > 1e-12 * h_nom:
                    LU, piv = _iteration_matrix(t, y, p, g * h, scale)
                    h_lu = h
                    since_jac = 0
                    jac_evals += 1
                K1s, it1, c1 = _stage(t + g * h, y, y, K1, g * h, LU, piv, p, wscale, 1.0, max_newton)
                if not c1:
                    continue
                base = y + h * (1.0 - g) * K1s
                K2, it2, c2 = _stage(t + h, y, base, K1s, g * h, LU, piv, p, wscale, 1.0, max_newton)
                if not c2:
                    continue
                ok = True
                if it1 + it2 > 6:
                    since_jac = jac_every  # refresh next step
                break
            if not ok:
                hh = 0.5 * h
                if hh < h_nom / 2.0**MAX_HALVINGS:
                    return Y[:k], 3, t, steps, jac_evals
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
                    return Y[: k + 1], 1, t, steps, jac_evals
            for i in range(n_dof):
                if abs(y[i]) > limit_q[i]:
                    Y[k] = y  # the diverged state, so that the message names where it went
                    return Y[: k + 1], 2, t, steps, jac_evals
        t = t_end
        Y[k] = y
    return Y, 0, t, steps, jac_evals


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
        acc[k] = model.acceleration(t[k], q, v, p)
    return mesh_f, mesh_d, bear, cont, acc, mesh_w


# ---------------------------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------------------------


def state_scale(p: model.ModelParams) -> np.ndarray:
    """Typical magnitudes of the state (floors of the error weights), shape (2 n_dof,).

    Translations: the static mesh deflection T / (N r_b1 k_p) (at least 1 um); rotations: that over r_b1
    (r_b2 for the plates; a_w for the free support crank: a pin displacement of that size);
    rates: those times the highest undamped natural frequency.
    """
    n = p.n_plates
    delta = max(p.t_load / (n * p.rb1 * p.k_mesh), 1e-6)
    q = np.array([delta, delta, delta / p.rb1] + [delta, delta, delta / p.rb2] * n + [delta / p.a_w] * p.support_free)
    K = model.stiffness_matrix(p)
    M = model.mass_matrix(p)
    w_max = math.sqrt(float(np.max(np.diag(K) / np.diag(M))))
    return np.concatenate([q, q * w_max])


def runaway_limits(p: model.ModelParams) -> np.ndarray:
    """|q| bounds beyond which a run is called a runaway: a_w for translations, 2 pi / z1 for rotations; for
    the free support crank 1 rad (its pins displaced by the eccentricity a_w: the translations' bound; its
    loaded lag, 0.013 rad at 1100 N m for the shipped design, is far larger than the other rotations)."""
    lim = [p.a_w, p.a_w, 2 * math.pi / p.z1] + [p.a_w, p.a_w, 2 * math.pi / p.z1] * p.n_plates
    lim += [1.0] * p.support_free
    return np.array(lim)


def settling_time(p: model.ModelParams) -> float:
    """SETTLING_TIME_CONSTANTS / (slowest decay rate of the linearised damped system), s."""
    ev = np.linalg.eigvals(model.first_order_matrix(p))
    rate = float(np.min(np.abs(ev.real)))
    return SETTLING_TIME_CONSTANTS / rate if rate > 0 else math.inf


def steady_start(design, case, **model_options) -> float:
    """Start of the steady part used for statistics: ramp time plus :func:`settling_time`, s.

    Capped at half the duration so that short runs keep a window.
    """
    p = model.build_params(design, case, **model_options)
    return min(case.ramp_time_s + settling_time(p), 0.5 * case.duration_s)


def _check_divergence(status: int, t_stop: float, y: np.ndarray | None, p: model.ModelParams) -> None:
    if status == 0:
        return
    names = model.dof_names(p.n_plates, support_crank=model.support_crank_name(p))
    where = ""
    if y is not None:
        n = len(names)
        bad = np.flatnonzero(~np.isfinite(y))
        if bad.size:  # the first coordinate (or rate) that became non-finite
            j = int(bad[0])
            where = f"; first non-finite: {names[j] if j < n else 'the rate of ' + names[j - n]}"
        else:
            ratio = np.abs(y[:n]) / runaway_limits(p)
            j = int(np.argmax(ratio))
            where = f"; largest deviation in {names[j]} = {y[j]:.3g} ({ratio[j]:.3g} x its runaway bound)"
    reason = {1: "the state became non-finite (NaN/inf)", 2: "the motion ran away (deviation beyond "
              "the eccentricity or one tooth pitch)", 3: "the implicit solver's Newton iteration failed"}[status]
    raise SolverError(f"lumped run diverged at t = {t_stop:.6g} s: {reason}{where}")


def _scipy_integrate(method: str, fun, jac, t_out: np.ndarray, y0: np.ndarray, *, rtol: float, atol: np.ndarray,
                     limits: np.ndarray, p: model.ModelParams, bar) -> tuple[np.ndarray, int]:
    """Step a scipy OdeSolver and sample its dense output at ``t_out``; returns (Y (n_t, n), rhs calls).

    Divergence is judged on *accepted* steps only (an explicit method's rejected trial stages may be far off).
    """
    from scipy.integrate import LSODA, RK45, Radau

    cls = {"rk45": RK45, "lsoda": LSODA, "radau": Radau}[method]
    kw = {"jac": jac} if jac is not None else {}
    solver = cls(fun, float(t_out[0]), y0, float(t_out[-1]), rtol=rtol, atol=atol, **kw)
    n_dof = y0.size // 2
    Y = np.empty((t_out.size, y0.size))
    Y[0] = y0
    k = 1
    while k < t_out.size:
        msg = solver.step()
        if solver.status == "failed":
            raise SolverError(f"lumped run ({method}) failed at t = {solver.t:.6g} s: {msg}")
        y = solver.y
        if not np.all(np.isfinite(y)):
            _check_divergence(1, solver.t, y, p)
        if np.any(np.abs(y[:n_dof]) > limits):
            _check_divergence(2, solver.t, y, p)
        j = k
        while j < t_out.size and t_out[j] <= solver.t:
            j += 1
        if j > k:
            dense = solver.dense_output()
            Y[k:j] = dense(t_out[k:j]).T
            if bar is not None:
                bar.update(t_out[j - 1] - t_out[k - 1])
            k = j
        if solver.status == "finished" and k < t_out.size:
            Y[k:] = solver.y
            k = t_out.size
    return Y, int(solver.nfev)


# ---------------------------------------------------------------------------------------------------------------
# Integrate
# ---------------------------------------------------------------------------------------------------------------


def integrate(
    p: model.ModelParams,
    t_out: np.ndarray,
    *,
    y0: np.ndarray | None = None,
    method: str = DEFAULT_METHOD,
    rtol: float | None = None,
    substeps: int = 2,
    jac_every: int = 20,
    max_newton: int = 8,
    progress: bool = False,
) -> tuple[np.ndarray, dict]:
    """Integrate the model over the sample times ``t_out`` (n_t,); returns (Y (n_t, 2 n_dof), info).

    ``rtol``: the relative tolerance (rk45/lsoda/radau; for sdirk the Newton tolerance), defaults 1e-6 for
    the scipy methods and 1e-6 for sdirk. ``substeps``: sdirk steps per output sample.
    """
    if method not in METHODS:
        raise DesignError(f"lumped solver method {method!r} is not allowed; one of {METHODS}")
    if method == "rk45" and p.stiff_model == model.STIFFNESS_MODELS["ltca"]:
        raise DesignError("lumped solver method 'rk45' is not allowed with stiffness_model 'ltca': its Python "
                          "right-hand side evaluates every tooth pair in Python at microsecond steps (hours); use "
                          "sdirk, lsoda or radau (compiled)")
    t_out = np.ascontiguousarray(t_out, dtype=float)
    n_dof = model.dof_count(p)
    y0 = np.zeros(2 * n_dof) if y0 is None else np.ascontiguousarray(y0, dtype=float)
    scale = state_scale(p)
    limits = runaway_limits(p)
    t_end = float(t_out[-1])
    info: dict[str, object] = {"method": method}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=t_end - t_out[0], unit="s sim", desc=f"lumped {method}", leave=False,
                   bar_format="{l_bar}{bar}| {n:.4f}/{total:.4f} s [{elapsed}<{remaining}]")
    t0 = _time.perf_counter()
    compiling = bar is not None and method == "sdirk" and not sdirk_integrate.signatures
    if compiling:  # the first call compiles (or loads from numba's cache): say so instead of a bar stuck at 0%
        bar.set_description_str(f"lumped {method}: compiling the solver (first use, up to ~20 s)")
    try:
        if method == "sdirk":
            rtol = 1e-6 if rtol is None else rtol
            if substeps < 1:
                raise DesignError(f"substeps: {substeps} is not allowed; must be an integer >= 1")
            chunks = np.array_split(np.arange(t_out.size), min(200, max(1, t_out.size // 50)))
            Y = np.empty((t_out.size, 2 * n_dof))
            Y[0] = y0
            y = y0
            steps = jac_evals = 0
            for idx in chunks:
                lo = max(idx[0] - 1, 0)
                seg = t_out[lo : idx[-1] + 1]
                if seg.size < 2:
                    continue
                Ys, status, t_stop, s, je = sdirk_integrate(
                    y, seg, substeps, p, scale, rtol, max_newton, jac_every, limits
                )
                steps += s
                jac_evals += je
                if status != 0:
                    _check_divergence(status, t_stop, Ys[-1] if len(Ys) else y, p)
                Y[lo : idx[-1] + 1] = Ys
                y = Ys[-1].copy()
                if bar is not None:
                    if compiling:
                        bar.set_description_str(f"lumped {method}")
                        compiling = False
                    bar.update(seg[-1] - seg[0])
            info.update(steps=steps, jacobians=jac_evals, substeps=substeps, rtol=rtol)
        else:
            rtol = 1e-6 if rtol is None else rtol
            atol = 1e-3 * rtol * scale
            if method == "rk45":
                fun, jac = (lambda t, y: model.rhs(t, y, p)), None
            else:
                fun, jac = (lambda t, y: rhs_compiled(t, y, p)), (lambda t, y: jacobian_compiled(t, y, p, scale))
            Y, nfev = _scipy_integrate(method, fun, jac, t_out, y0, rtol=rtol, atol=atol, limits=limits, p=p,
                                       bar=bar)
            info.update(rhs_evaluations=nfev, rtol=rtol)
    finally:
        if bar is not None:
            bar.close()
    info["integration_wall_time_s"] = _time.perf_counter() - t0
    return Y, info


# ---------------------------------------------------------------------------------------------------------------
# The run contract
# ---------------------------------------------------------------------------------------------------------------


def run(
    design,
    case,
    *,
    case_name: str,
    progress: bool = False,
    method: str = DEFAULT_METHOD,
    sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ,
    stiffness_model: str | None = None,
    damping_model: str | None = None,
    support_crank: str = "prescribed",
    rtol: float | None = None,
    substeps: int | None = None,
    params: model.ModelParams | None = None,
    **param_overrides: object,
):
    """Simulate ``case`` of ``design`` from rest; returns the suite's result dataset (reducer.results).

    ``method``: one of :data:`METHODS`. ``sample_rate_hz``: output sampling. ``stiffness_model`` /
    ``damping_model``: override the design's mesh models. ``support_crank``: "prescribed" (the paper's 12 DOF,
    default) or "free" (13 DOF; the ``dof`` coordinate gains "phi_s"), see :data:`lumped.model.SUPPORT_CRANK_MODES`.
    ``params``: a ready :class:`ModelParams` (then the model options are ignored); ``param_overrides``:
    fields of it to replace. ``substeps``: sdirk steps per output sample (default: the fewest that keep the
    step at most :data:`DEFAULT_MAX_STEP_S`, half that for the Ishikawa stiffness, whose jumps at pair changes
    fall inside steps; 2 and 4 at the default sample rate), so the sample rate does not set the step.
    """
    if not (isinstance(sample_rate_hz, (int, float)) and math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise DesignError(f"sample_rate_hz: {sample_rate_hz!r} is not allowed; must be a number > 0")
    wall0 = _time.perf_counter()
    if params is None:
        params = model.build_params(design, case, stiffness_model=stiffness_model, damping_model=damping_model,
                                    support_crank=support_crank, **param_overrides)
    elif param_overrides:
        params = model.with_overrides(params, **param_overrides)
    p = params
    if substeps is None:
        max_step = DEFAULT_MAX_STEP_S / (2 if p.stiff_model == model.STIFFNESS_MODELS["ishikawa"] else 1)
        substeps = max(1, math.ceil(1.0 / (sample_rate_hz * max_step) - 1e-9))
    n_t = int(round(case.duration_s * sample_rate_hz)) + 1
    t = np.linspace(0.0, n_t - 1, n_t) / sample_rate_hz
    Y, info = integrate(p, t, method=method, rtol=rtol, substeps=substeps, progress=progress)
    mesh_f, mesh_d, bear, cont, acc, mesh_w = postprocess_compiled(t, Y, p)
    n_dof = model.dof_count(p)
    q, v = Y[:, :n_dof], Y[:, n_dof:]
    ramp = kin.step_ramp(t, p.ramp_time)
    theta_c = p.omega_c * kin.step_ramp_integral(t, p.ramp_time)
    omega = p.omega_c * ramp
    alpha_c = p.omega_c * kin.step_ramp_rate(t, p.ramp_time)
    normals = kin.mesh_normals(design, theta_c) if p.n_plates == design.layout.n_plates else None
    if normals is None:
        raise DesignError("params.n_plates must equal design.layout.n_plates")
    support = theta_c + q[:, n_dof - 1] if p.support_free else theta_c  # phi_s is the last coordinate
    variables = {
        "crank_angle": theta_c,
        "support_crank_angle": support,
        "input_speed": omega,
        "output_angle": kin.nominal_output_angle(design, theta_c) + q[:, 2],
        "output_speed": p.ratio * omega + v[:, 2],
        "output_acceleration": p.ratio * alpha_c + acc[:, 2],
        "mesh_force": mesh_f,
        "mesh_force_vector": mesh_w[:, :, :2],  # the Table-2 meshes: mesh_f along the line of action
        "mesh_force_tangential": -mesh_w[:, :, 2] / p.rb1,  # the equivalent force on the base circle
        "mesh_torque": mesh_w[:, :, 2],
        "mesh_deflection": mesh_d,
        "active_contacts": cont,
        "bearing_force": bear,
        "displacement": q,
        "velocity": v,
        "load_torque": p.t_load * ramp,
    }
    wall = _time.perf_counter() - wall0
    attrs = {
        "lumped_method": method,
        "lumped_stiffness_model": {v_: k_ for k_, v_ in model.STIFFNESS_MODELS.items()}[p.stiff_model],
        "lumped_mesh_damping_N_s_per_m": p.c_mesh,
        "lumped_support_crank": model.support_crank_name(p),
        "lumped_eccentricity_m": p.a_w,
        "lumped_sample_rate_hz": float(sample_rate_hz),
        "lumped_step_s": 1.0 / (sample_rate_hz * substeps),  # the sdirk step (nominal; halved where needed)
        "lumped_mesh_frequency_hz": kin.mesh_frequency_hz(design, p.omega_c),
        "lumped_steady_start_s": min(p.ramp_time + settling_time(p), 0.5 * case.duration_s),
        "wall_time_s": wall,
        **{f"lumped_{k}": v_ for k, v_ in info.items() if k != "method"},
    }
    log.info("lumped %s: %.3f s simulated in %.2f s wall", method, case.duration_s, wall)
    return make_result(
        solver=f"lumped-{method}",
        design=design,
        case=case,
        case_name=case_name,
        time=t,
        variables=variables,
        coords={"bearing": list(model.bearing_names(p.n_plates)),
                "dof": list(model.dof_names(p.n_plates, support_crank=model.support_crank_name(p)))},
        attrs=attrs,
    )


# ---------------------------------------------------------------------------------------------------------------
# Statistics of a result
# ---------------------------------------------------------------------------------------------------------------


def crank_torques(ds, *, eccentricity_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Torques (about +z, N m) that the plates' bearings put on the input and the support crank: shapes (n_t,).

    Pin of plate i at ``a_w (cos phi_i, sin phi_i)`` from its crank axis (nominal position), loaded by minus the
    bearing's force on the plate: ``tau = -sum_i (r_x B_y - r_y B_x)``. The drive supplies minus the input
    torque; a free support crank's torque averages to zero in steady state. ``eccentricity_m`` defaults to the
    result's ``lumped_eccentricity_m``.
    """
    e = float(ds.attrs["lumped_eccentricity_m"]) if eccentricity_m is None else eccentricity_m
    theta = ds["crank_angle"].values
    n = ds.sizes["plate"]
    labels = [str(b) for b in ds["bearing"].values]
    torques = []
    for side in ("input", "support"):
        tau = np.zeros_like(theta)
        for i in range(n):
            b = ds["bearing_force"].values[:, labels.index(f"n{i + 1}_{side}")]
            phi = theta + 2 * math.pi * i / n
            tau -= e * (np.cos(phi) * b[:, 1] - np.sin(phi) * b[:, 0])
        torques.append(tau)
    return torques[0], torques[1]


def steady_summary(ds, *, t_start: float | None = None) -> dict[str, object]:
    """Statistics over the steady part ``t >= t_start`` (default: the result's ``lumped_steady_start_s``),
    trimmed by the one rule of :func:`reducer.steady.steady_part` (whole crank revolutions, else whole mesh
    cycles), so that neither the crank-order share variation nor the mesh ripple biases the means.

    ``window_s`` (start, end), ``whole_crank_turns`` (0 when the window is shorter than one revolution),
    ``mean_output_speed_rpm`` (absolute, signed), ``mean_mesh_torque_Nm`` (the meshes' total driving torque on
    the output, positive against the load: ``-sum_i mean(mesh_torque_i)``), ``mesh_force_mean_N`` and
    ``mesh_force_rms_N`` (per plate; RMS of the part that varies), ``bearing_load_mean_N`` (mean magnitude
    per bearing label), ``displacement_amplitude`` (per DOF, half peak-to-peak in the steady part) and
    ``displacement_peak`` (per DOF, max |q| over the whole run); with whole crank revolutions also
    ``mesh_force_crank_order_1_N`` (per plate, amplitude of the varying part at the crank frequency,
    ``|2 mean((F - mean F) exp(-i theta_c))|``), ``mean_input_crank_torque_Nm`` and
    ``mean_support_crank_torque_Nm`` (:func:`crank_torques`; lumped results only).
    """
    from reducer.steady import CRANK_REVOLUTIONS, mean_statistics, steady_part

    if t_start is None:
        t_start = float(ds.attrs.get("lumped_steady_start_s", 0.0))
    f_mesh = float(ds.attrs.get("lumped_mesh_frequency_hz", 0.0))
    omega = float(ds.attrs.get("case_input_speed_rad_per_s", 0.0))
    z2 = round(f_mesh * 2 * math.pi / omega) if f_mesh > 0 and omega > 0 else 1
    st, kind, count = steady_part(ds, t_start, z2)  # the one rule (reducer.steady)
    n_turns = count if kind == CRANK_REVOLUTIONS else 0
    force = st["mesh_force"].values
    out: dict[str, object] = {
        "steady_start_s": t_start,
        **mean_statistics(st),
        "whole_crank_turns": n_turns,
        "wall_time_s": float(ds.attrs.get("wall_time_s", float("nan"))),
        "support_crank": str(ds.attrs.get("lumped_support_crank", "prescribed")),
        "bearing_load_mean_N": {str(b): float(v) for b, v in zip(
            ds["bearing"].values, np.linalg.norm(st["bearing_force"].values, axis=2).mean(axis=0), strict=True)},
    }
    if n_turns:
        phase = np.exp(-1j * st["crank_angle"].values)[:, None]
        out["mesh_force_crank_order_1_N"] = np.abs(2 * ((force - force.mean(axis=0)) * phase).mean(axis=0)).tolist()
        if "lumped_eccentricity_m" in ds.attrs:
            tau_in, tau_s = crank_torques(st)
            out["mean_input_crank_torque_Nm"] = float(tau_in.mean())
            out["mean_support_crank_torque_Nm"] = float(tau_s.mean())
    if "displacement" in ds:
        names = [str(n) for n in ds["dof"].values]
        q = st["displacement"].values
        out["displacement_amplitude"] = dict(zip(names, (0.5 * (q.max(axis=0) - q.min(axis=0))).tolist(),
                                                 strict=True))
        out["displacement_peak"] = dict(zip(names, np.abs(ds["displacement"].values).max(axis=0).tolist(),
                                            strict=True))
    return out
