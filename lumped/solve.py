"""Time integration of the 12-DOF model (and its 13-DOF free-support-crank variant) and the run contract.

Integrators: :data:`METHODS` maps each name of :mod:`lumped.integrators.registry` to its integrator (scipy's
``METHODS`` is the model: one module per method under :mod:`lumped.integrators`, one mapping): ``"sdirk"`` (the fast
path, default: a two-stage L-stable SDIRK compiled with numba over the same :func:`lumped.model.rhs` source,
:mod:`lumped.integrators.sdirk`), ``"rk45"`` (the reference: scipy's RK45, the paper's method, with the numpy
right-hand side), ``"lsoda"`` and ``"radau"`` (scipy's stiff integrators with the compiled right-hand side and
Jacobian), :mod:`lumped.integrators.scipy_ivp`.

Output is sampled at a fixed rate, ``sample_rate_hz`` (default 20 kHz: 114 samples per mesh period at
164.75 r/min, 52 at 360 r/min, and a Nyquist frequency of 10 kHz above the highest natural frequency of the
paper's design, 7.1 kHz). The sdirk integration step does not follow the sampling: it is at most
``DEFAULT_MAX_STEP_S`` (25 us; 12.5 us for the Ishikawa stiffness), reached with a whole number of steps per
sample, so a lower sample rate thins the output without coarsening the integration.

The sampled acceleration of an sdirk run is the derivative the step ends with, the last stage ``K2`` of the
stiffly accurate method (its info's ``rates``), not the right-hand side at the sampled state: that would be the
forces of the state, whose Newton residual (a displacement of about ``rtol`` times the state's scale) the bearing
and mesh stiffnesses turn into an acceleration error of the size of the mesh band. The sampled force elements
(mesh forces and deflections, bearing forces, contacts) are those of the sampled state: forces are the stiffness
times a converged displacement, so the residual moves them by the same small relative amount as the state; only
the acceleration is the small difference of large forces. The acceleration and ``M^-1`` times the sampled
forces therefore differ by the Newton residual (docs/benchmarks.md, "The judged lumped model").

A run that produces a non-finite state or runs away (a translation larger than the eccentricity a_w or a
rotation larger than one tooth pitch 2 pi / z1 - far outside any elastic deflection) stops with
:class:`reducer.errors.SolverError` naming the simulated time.
"""

from __future__ import annotations

import logging
import math
import time as _time

import numpy as np

from lumped import model
from lumped.compiled import jacobian_compiled, postprocess_compiled, rhs_compiled  # noqa: F401 - re-exported
from lumped.integrators import registry
from lumped.integrators.base import Integrator
from reducer import kinematics as kin
from reducer.compliance import FEPairLaw, check_compliance_model
from reducer.errors import DesignError
from reducer.results import make_result

log = logging.getLogger(__name__)

METHODS: dict[str, Integrator] = {name: registry.load(name)() for name in registry.names()}
"""Integrator by name (:mod:`lumped.integrators.registry`, the one place an integrator is added)."""
DEFAULT_METHOD = registry.DEFAULT
DEFAULT_SAMPLE_RATE_HZ = 20_000.0
DEFAULT_MAX_STEP_S = 1.0 / (2 * DEFAULT_SAMPLE_RATE_HZ)  # sdirk: 2 steps per sample at the default rate
SETTLING_TIME_CONSTANTS = 10.0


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
    """Integrate the model over the sample times ``t_out`` (n_t,) with the integrator ``METHODS[method]``; returns
    (Y (n_t, 2 n_dof), info).

    ``rtol``: the relative tolerance (rk45/lsoda/radau; for sdirk the Newton tolerance), default the integrator's
    (1e-6 for each). ``substeps``, ``jac_every``, ``max_newton``: sdirk's steps per output sample, steps per
    Jacobian and Newton iterations per stage.
    """
    integrator = METHODS.get(method) if isinstance(method, str) else None
    if integrator is None:
        raise DesignError(f"lumped solver method {method!r} is not allowed; one of {tuple(METHODS)}")
    if not integrator.compiled_rhs and p.stiff_model == model.STIFFNESS_LTCA:
        compiled = ", ".join(n for n, m in METHODS.items() if m.compiled_rhs)
        raise DesignError(f"lumped solver method {method!r} is not allowed with stiffness_model 'ltca': its Python "
                          "right-hand side evaluates every tooth pair in Python at microsecond steps (hours); use "
                          f"{compiled} (compiled)")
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
    compiling = bar is not None and integrator.first_use_compiles()
    if compiling:  # the first call compiles (or loads from numba's cache): say so instead of a bar stuck at 0%
        bar.set_description_str(f"lumped {method}: compiling the solver (first use: about a minute, more on a "
                                "loaded machine; then cached)")

    def advance(dt: float) -> None:
        nonlocal compiling
        if compiling:
            bar.set_description_str(f"lumped {method}")
            compiling = False
        bar.update(dt)

    try:
        Y, done = integrator.integrate(p, t_out, y0, rtol=integrator.default_rtol if rtol is None else rtol,
                                       scale=scale, limits=limits, advance=None if bar is None else advance,
                                       substeps=substeps, jac_every=jac_every, max_newton=max_newton)
        info.update(done)
    finally:
        if bar is not None:
            bar.close()
    info["integration_wall_time_s"] = _time.perf_counter() - t0
    return Y, info


# ---------------------------------------------------------------------------------------------------------------
# The run contract
# ---------------------------------------------------------------------------------------------------------------


def compliance_model_of(p: model.ModelParams, requested: str | None) -> str | None:
    """The tooth-pair compliance model of a run with params ``p`` (``requested``: the one they were built with, None
    when the params came ready): for ``ltca`` the law's type says it, for ``ltca_linear`` (its tables made with the
    law) only ``requested``; None when the mesh has no tooth pairs (the Table-2 models) or it is not known."""
    if p.stiff_model == model.STIFFNESS_LTCA:
        return "fe" if isinstance(p.pair_compliance, FEPairLaw) else "potential_energy"
    return requested if p.stiff_model == model.STIFFNESS_LTCA_LINEAR else None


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
    requested = None  # the tooth-pair compliance model asked for, for the result's attributes
    if params is None:
        params = model.build_params(design, case, stiffness_model=stiffness_model, damping_model=damping_model,
                                    support_crank=support_crank, **param_overrides)
        requested = check_compliance_model(param_overrides.get("compliance_model"))
    elif param_overrides:
        params = model.with_overrides(params, **param_overrides)
    p = params
    compliance = compliance_model_of(p, requested)
    if substeps is None:
        max_step = DEFAULT_MAX_STEP_S / (2 if p.stiff_model == model.STIFFNESS_ISHIKAWA else 1)
        substeps = max(1, math.ceil(1.0 / (sample_rate_hz * max_step) - 1e-9))
    n_t = int(round(case.duration_s * sample_rate_hz)) + 1
    t = np.linspace(0.0, n_t - 1, n_t) / sample_rate_hz
    Y, info = integrate(p, t, method=method, rtol=rtol, substeps=substeps, progress=progress)
    elements = info.pop("elements", None)
    if elements is not None:  # sdirk: the force elements at the samples from within the integration
        from lumped.integrators.sdirk import split_elements

        first = postprocess_compiled(t[:1], Y[:1], p)
        mesh_f, mesh_d, bear, cont, mesh_w = split_elements(elements, p.n_plates)
        for out, row0 in zip((mesh_f, mesh_d, bear, cont, mesh_w), first[:4] + first[5:], strict=True):
            out[0] = row0[0]
        acc = np.empty((t.size, model.dof_count(p)))
        acc[0] = first[4][0]
    else:
        mesh_f, mesh_d, bear, cont, acc, mesh_w = postprocess_compiled(t, Y, p)
    n_dof = model.dof_count(p)
    rates = info.pop("rates", None)
    if rates is not None:  # sdirk: the last stage's derivative, not f at the state (Newton residual x stiffness)
        acc = rates[:, n_dof:]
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
        **({"lumped_compliance_model": compliance} if compliance is not None else {}),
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
