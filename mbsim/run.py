"""Stepping the virtual prototype, measuring it, and the result: ``run(design, case, *, case_name) -> Dataset``.

The case drives the input crank through the ramp of :func:`reducer.kinematics.step_ramp`: the speed
``omega step_ramp(t, T)`` is the control of the ``intvelocity`` servo ``input_drive`` (MuJoCo integrates it
into the target angle, so the target follows ``omega step_ramp_integral(t, T)``) and of the rate servo
``input_drive_rate``; the load torque is ramped the same way (actuator ``load`` on the output hinge, ``+T``
= counter-clockwise, against the clockwise output). Gravity comes from the case. :func:`run` sets the
controls once per recorded sample, at the sample interval's mid-time, and lets MuJoCo step the interval.

Measures per recorded sample (frames and signs of :mod:`reducer.frames`):

* output angle, speed, acceleration (hinge ``output``), crank angle and speed (hinge ``input_crank``);
* per plate: the contact normal forces between the output's teeth and the plate's teeth, summed
  (``mesh_force``), their vector sum on the output (``mesh_force_vector``), its torque about the output
  axis (``mesh_torque``), the equivalent force on the base circle ``-mesh_torque / r_b1``
  (``mesh_force_tangential``), the number of contacts carrying force (``active_contacts``) and the mesh
  deflection along the line of action from the joint states (``mesh_deflection``);
* bearing forces (of the bushing on its body, world frame) for the output and both bearings of each plate;
* the 12 deviation coordinates of the lumped model (``displacement``/``velocity`` over ``dof`` = ``x_w, y_w,
  theta_w, x_n1, y_n1, theta_n1, ...``: deviations from the nominal motion at the measured crank angle).

They are computed by :class:`mbsim.prototype.Prototype` (one compiled function into a row per record), the tooth
forces through the contact model (:mod:`mbsim.contacts`); the run steps the physics-only model.
"""

from __future__ import annotations

import importlib
import logging
import math
import sys
import threading
import time as _time
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from mbsim import builder, calibrate, contacts
from mbsim.builder import BuildOptions, ContactParams
from mbsim.prototype import Indices, MeasureLayout, Prototype  # noqa: F401 - re-exported (tests, benchmarks)
from reducer.errors import SolverError
from reducer.gears import GearGeometry, InternalPair
from reducer.kinematics import crank_phase, speed_ratio
from reducer.units import rad_per_s_to_rpm

if TYPE_CHECKING:
    import xarray as xr

log = logging.getLogger(__name__)

# Thresholds on omega_max dt (omega_max: the stiffest local mode of builder.timestep_limit). On the shipped design
# with the support bushings (docs/mbsim-convergence.md, "The runner's check") every contact is stable to 4e-5 s, the
# involute contact to 5e-5 s (omega_max dt 2.14) and unstable at 6e-5 s (2.57); the refusal keeps about half of that.
OMEGA_DT_REFUSE = 1.2  # refuse a timestep with omega_max dt above this (rad)
OMEGA_DT_WARN = 1.0  # warn above this
DEFAULT_RECORD_INTERVAL_S = 4e-5  # 25 kHz: every 4 steps at 1e-5 s, every 2 at the involute contact's 2e-5 s
SLIP_FRACTION = 0.25  # a mesh deflection beyond this fraction of the base pitch means the teeth skipped
# records per call of Prototype.advance_records: 0.02 s simulated, so that the progress bar moves and an
# interrupt is seen between calls
RECORDS_PER_CALL = 500


def dof_names(design) -> list[str]:
    """The lumped model's coordinate names (lumped.model.dof_names): x_w, y_w, theta_w, x_n1, y_n1, theta_n1, ..."""
    names = ["x_w", "y_w", "theta_w"]
    for i in range(design.layout.n_plates):
        names += [f"x_n{i + 1}", f"y_n{i + 1}", f"theta_n{i + 1}"]
    return names


def bearing_names(design) -> list[str]:
    names = ["output"]
    for i in range(design.layout.n_plates):
        names += [f"n{i + 1}_input", f"n{i + 1}_support"]
    return names


def check_timestep(design, timestep_s: float, *, mesh_stiffness_N_per_m: float | None = None,
                   integrator: str | None = None, contact_model: str | None = None, case=None) -> dict[str, float]:
    """Refuse (SolverError) or warn when ``timestep_s`` cannot carry the model, before anything is stepped.

    Two checks, each refusing with one line that names the element and the largest allowed step:

    * the stiffest local mode (bushings, mesh; :func:`mbsim.builder.timestep_limit`): every spring is integrated
      explicitly (only the ``discrete`` integrator takes joint springs into its step, and the tooth forces are body
      forces or contact rows evaluated at the step's start), so the step must resolve ``omega = sqrt(k/m)``:
      refused above omega dt = :data:`OMEGA_DT_REFUSE`, warned above :data:`OMEGA_DT_WARN`;
    * every velocity-dependent force that the running MuJoCo integrates explicitly under ``integrator`` (default:
      :data:`mbsim.params.DEFAULT_INTEGRATOR`), read from the compiled tooth-free model
      (:func:`mbsim.stability.explicit_dampers`), with the tooth contacts' damping (explicit unless MuJoCo's
      ``discrete`` integrator solves the contact rows, :func:`tooth_contact_damping`): refused when
      ``h mu_max`` exceeds :data:`mbsim.stability.REFUSE_HB`.

    ``contact_model`` (default: the involute contact) and ``case`` (default: the design's model case) give the
    contact's damping. Returns the mode frequencies (rad/s)."""
    from mbsim import stability

    if not (timestep_s > 0 and math.isfinite(timestep_s)):
        raise SolverError(f"timestep: {timestep_s!r} s is not allowed; must be a finite number > 0")
    omegas = builder.timestep_limit(design, mesh_stiffness_N_per_m=mesh_stiffness_N_per_m)
    name, omega = max(omegas.items(), key=lambda kv: kv[1])
    if omega * timestep_s > OMEGA_DT_REFUSE:
        raise SolverError(
            f"timestep: {timestep_s:g} s is not allowed for this design: its stiffest mode ({name}, "
            f"omega = {omega:.4g} rad/s, period {2 * math.pi / omega:.3g} s) needs omega dt <= {OMEGA_DT_REFUSE}, "
            f"i.e. timestep <= {OMEGA_DT_REFUSE / omega:.3g} s"
        )
    if omega * timestep_s > OMEGA_DT_WARN:
        log.warning("timestep %.3g s resolves the %s mode (omega %.4g rad/s) with only omega dt = %.2f",
                    timestep_s, name, omega, omega * timestep_s)
    integrator = integrator or builder.DEFAULT_INTEGRATOR
    contact_model = contact_model or contacts.DEFAULT
    case = case if case is not None else builder.model_case(design)
    spec = builder.build_spec(design, case, options=BuildOptions(
        timestep_s=timestep_s, teeth=False, drawing=False, integrator=integrator, contact_model=contact_model))
    model = builder.compile_model(spec)
    data = mujoco.MjData(model)
    dampers = stability.explicit_dampers(model, data)
    teeth = tooth_contact_damping(design, case, model, data, contact_model=contact_model,
                                  mesh_stiffness_N_per_m=mesh_stiffness_N_per_m)
    rates = [(d.rate, d.element, d.why) for d in dampers]
    rates += [(b * stability.inverse_mass(model, data, jac), f"plate n{i + 1}'s tooth contact damping",
               "the tooth forces are evaluated at the step's start") for i, (b, jac) in enumerate(teeth)]
    mu = stability.combined_rate(model, data, dampers, teeth)
    if mu * timestep_s > stability.REFUSE_HB:
        _, element, why = max(rates)
        raise SolverError(
            f"timestep: {timestep_s:g} s is not allowed with integrator {integrator!r}: {element} is integrated "
            f"explicitly ({why}) and h b lambda_max(J M^-1 J^T) = {mu * timestep_s:.3g} exceeds "
            f"{stability.REFUSE_HB:g} (its stability limit is 2); largest allowed step "
            f"{stability.REFUSE_HB / mu:.3g} s"
            + ("" if integrator == "discrete" else ", or integrator 'discrete' (the default), which integrates "
               "joint, tendon and actuator damping implicitly"))
    return omegas


def tooth_contact_damping(design, case, model, data, *, contact_model: str,
                          mesh_stiffness_N_per_m: float | None = None) -> list[tuple[float, np.ndarray]]:
    """The tooth contacts' damping as explicit dampers ``[(b N s/m, J (nv,))]``, one per plate: the mesh damping of
    the tooth-pair model at the contact's stiffness bound (``beta k``, :func:`reducer.mesh.damping_per_stiffness`)
    along plate i's line of action (J: the closing speed of W's and the plate's points on it, at the nominal
    pose). Empty when MuJoCo's ``discrete`` integrator solves the contacts (a contact model with tooth geoms: its
    contact rows are part of the step's implicit metric)."""
    from reducer.mesh import damping_per_stiffness

    cls = contacts.get(contact_model)
    discrete = int(model.opt.integrator) == int(mujoco.mjtIntegrator.mjINT_DISCRETE)
    if cls.tooth_geoms and discrete and int(model.opt.solver) != int(mujoco.mjtSolver.mjSOL_PGS):
        return []
    k = mesh_stiffness_N_per_m or cls.stiffness_bound(design, case) or design.mesh.mean_stiffness_N_per_m
    b = damping_per_stiffness(design, case) * k
    pair = InternalPair.from_design(design)
    r_w1, alpha_w = pair.working_pitch_radius1, pair.working_pressure_angle
    mujoco.mj_forward(model, data)
    out = []
    for i in range(design.layout.n_plates):
        phi = crank_phase(i, design.layout.n_plates)
        beta = phi + math.pi - alpha_w
        normal = np.array([math.sin(beta), -math.cos(beta), 0.0])
        point = np.array([-r_w1 * math.cos(phi), -r_w1 * math.sin(phi), builder.plate_z(design, i)])
        jac = np.zeros(model.nv)
        for body, sign in (("output", 1.0), (f"n{i + 1}", -1.0)):
            jacp = np.zeros((3, model.nv))
            mujoco.mj_jac(model, data, jacp, None, point, model.body(body).id)
            jac += sign * normal @ jacp
        out.append((b, jac))
    return out


def prototype_for_run(design, case, *, timestep: float | None = None,
                      contact: ContactParams | None = None, prune: bool = True, n_slices: int | None = None,
                      integrator: str | None = None, check: bool = True, contact_model: str = contacts.DEFAULT,
                      flank_points: int | None = None, drawing: bool = False,
                      tooth_beam_points: int = 400, support_damping: bool = True,
                      compliance_model: str | None = None) -> Prototype:
    """The prototype :func:`run` steps (and ``threering view`` shows): arguments as :func:`run`'s; ``drawing``
    False is the physics-only model (no geom that only draws), True the drawing model for a viewer."""
    cls = contacts.get(contact_model)
    timestep = cls.default_timestep_s if timestep is None else timestep
    if check:
        check_timestep(design, timestep, mesh_stiffness_N_per_m=cls.stiffness_bound(design, case),
                       integrator=integrator, contact_model=contact_model, case=case)
    if contact is None and cls.calibrated:  # calibrated for these pieces and numerics (another: on the fly, a few
        # static runs; calibrate.calibration_options says which numerics a contact's calibration depends on)
        contact = calibrate.contact_for(design, case, options=calibrate.calibration_options(
            contact_model, timestep=timestep, integrator=integrator, n_slices=n_slices, flank_points=flank_points))
    options = BuildOptions(timestep_s=timestep, contact=contact, n_slices=n_slices,
                           integrator=integrator or builder.DEFAULT_INTEGRATOR,
                           contact_model=contact_model, flank_points=flank_points, drawing=drawing,
                           tooth_beam_points=tooth_beam_points, support_damping=support_damping,
                           compliance_model=compliance_model)
    return Prototype(design, case, options=options, prune=prune)


def run(
    design,
    case,
    *,
    case_name: str,
    progress: bool = False,
    timestep: float | None = None,
    record_interval: float = DEFAULT_RECORD_INTERVAL_S,
    contact: ContactParams | None = None,
    prune: bool = True,
    n_slices: int | None = None,
    integrator: str | None = None,
    check: bool = True,
    contact_model: str = contacts.DEFAULT,
    flank_points: int | None = None,
    tooth_beam_points: int = 400,
    support_damping: bool = True,
    prefetch: tuple[str, ...] = (),
    compliance_model: str | None = None,
) -> xr.Dataset:
    """Run the virtual prototype over ``case`` and return the result dataset (schema of reducer.results).

    ``timestep`` (s; None: the contact model's ``default_timestep_s``) is checked against the stiffest mode
    (:func:`check_timestep`); samples every ``record_interval`` (s, rounded to whole steps). ``contact``: per-contact
    parameters (default: the committed calibration of the design, :func:`mbsim.calibrate.contact_for`). ``prune``:
    collision-check only the tooth pairs inside their angular windows through explicit pair slots
    (:mod:`mbsim.pruning`); False checks all pairs (broad phase over every tooth piece). ``check=False`` skips the
    timestep check (convergence studies only). ``contact_model``: a name of :mod:`mbsim.contacts.registry` (default: its
    default, the involute contact; "mesh": MuJoCo collides the tooth prisms; "planar": the same pieces and candidate
    pairs collided in the plane by :mod:`mbsim.contacts.planar_kernel`, always pruned). ``n_slices`` / ``flank_points``:
    the tooth pieces' refinement (None: the defaults of :mod:`mbsim.teeth`; refinement studies only, with a contact
    calibrated for those pieces). ``tooth_beam_points``: the involute contact's tooth-compliance tables (refinement
    studies). ``support_damping=False``: the support bushings without damping (tests under a continuous-time integrator,
    with ``check=False``). ``compliance_model``: the involute contact's tooth-pair compliance
    (:data:`reducer.compliance.COMPLIANCE_MODELS`; None: :data:`reducer.compliance.DEFAULT_COMPLIANCE_MODEL`; "fe":
    the design's committed FE pair law, refused in one line for a design without one). ``prefetch``: modules the
    caller needs after the run (its figures, its summary), imported
    with the result's own in a thread while the compiled loop steps (:func:`prefetch_modules`).
    """
    proto = prototype_for_run(design, case, timestep=timestep, contact=contact, prune=prune, n_slices=n_slices,
                              integrator=integrator, check=check, contact_model=contact_model,
                              flank_points=flank_points, tooth_beam_points=tooth_beam_points,
                              support_damping=support_damping, compliance_model=compliance_model)
    contact = proto.options.contact
    timestep = proto.options.timestep_s
    every = max(1, int(round(record_interval / timestep)))
    n_steps = int(round(case.duration_s / timestep))
    n_rec = n_steps // every + 1
    rows = np.zeros((n_rec, proto.layout.width))  # one record per row (Prototype.measure_into)
    times = np.zeros(n_rec)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_steps, unit="step", desc="mbsim", unit_scale=True)
    wall0 = _time.perf_counter()
    proto.begin()
    proto.forward()
    proto.measure_into(rows[0])
    ratio = speed_ratio(design)
    slip = SLIP_FRACTION * GearGeometry(design.output_gear).base_pitch
    defl = proto.layout.columns["mesh_deflection"][0]
    plan = proto.record_plan(every, slip)
    r = 1
    imports = None
    # the interpreter's switch interval is one per process: only the main thread shortens it (runs in the threads
    # of a worker would restore each other's values)
    switch = sys.getswitchinterval() if threading.current_thread() is threading.main_thread() else None
    try:
        while r < n_rec:  # in calls of RECORDS_PER_CALL records: the progress bar moves, an interrupt is seen
            end = proto.advance_records(rows, times, r, min(n_rec, r + RECORDS_PER_CALL), plan)
            if imports is None:  # after the first call: it loaded the compiled loop (numba's dispatch needs the GIL)
                imports = prefetch_modules(prefetch)
                if switch is not None:
                    sys.setswitchinterval(1e-4)
            proto.check_finite()  # the record the call stopped after (the records before it passed the same checks)
            if np.max(np.abs(rows[end - 1, defl])) > slip:
                raise mesh_lost_error(proto, rows[end - 1], times[end - 1], slip, ratio, timestep)
            if bar is not None:
                bar.update(every * (end - r))
            r = end
        wall = _time.perf_counter() - wall0  # the stepping's (the wait for the imports below is not)
    finally:
        if switch is not None:
            sys.setswitchinterval(switch)
        if imports is not None:  # joined before any import of this thread's (two threads importing one module
            imports.join()  # can deadlock), also when the run stops with an error
    if bar is not None:
        bar.close()
    variables = proto.layout.variables(rows)
    attrs = {
        "timestep_s": timestep,
        "integrator": proto.options.integrator,
        "record_interval_s": every * timestep,
        "wall_time_s": wall,
        "real_time_factor": (times[-1]) / wall if wall > 0 else float("nan"),
        **({"contact_stiffness_N_per_m": contact.stiffness_N_per_m,  # a calibrated contact law only
            "contact_damping_N_s_per_m": contact.damping_N_s_per_m,
            "contact_impedance": contact.impedance} if contact is not None else {}),
        "pruned": int(prune),
        "contact_model": contact_model,
        **({"compliance_model": compliance_model} if compliance_model is not None else {}),
        "n_geom": proto.model.ngeom,
        "mbsim_steady_start_s": steady_start(case),
        "mbsim_z2": design.plate_gear.teeth,
    }
    from reducer.results import make_result

    return make_result(
        solver="mbsim",
        design=design,
        case=case,
        case_name=case_name,
        time=times,
        variables=variables,
        coords={"bearing": bearing_names(design), "dof": dof_names(design)},
        attrs=attrs,
    )


def mesh_lost_error(proto, row, t, slip, ratio, timestep) -> SolverError:
    """The divergence report of a run whose mesh deflection passed ``slip`` (m) at record ``row``, time ``t`` (s):
    when, the deflections, the output speed against the kinematic one, and the remedy (a smaller timestep). Raised by
    :func:`run` and by the shaker (comparison.shaker), which steps the same prototype."""
    rec = proto.layout.record(row)
    return SolverError(
        f"the MuJoCo run lost the mesh at t = {t:.6g} s: mesh deflections "
        f"{np.round(rec['mesh_deflection'] * 1e6, 1).tolist()} um exceed {slip * 1e6:.0f} um (a quarter "
        f"base pitch: teeth passed through each other; output speed {rec['output_speed']:.4g} rad/s against "
        f"the kinematic {ratio * rec['input_speed']:.4g} rad/s); reduce the timestep (now {timestep:g} s)")


def prefetch_modules(names) -> threading.Thread:
    """Import ``names`` and the result's modules in a daemon thread and return it (join it before importing
    anything else).

    The compiled stepping loops release the GIL (``nogil``: they call only MuJoCo's C functions, whose Python
    callbacks take the GIL themselves, MuJoCo's python.rst), so on a second core the imports of xarray, pandas and
    dask (docs/benchmarks.md) cost no wall time while the run steps. xarray imports its
    duck-array modules (dask) on the first array it wraps: :func:`reducer.results.warm_up` makes that happen here.
    A module that fails to import here is left to fail where it is imported for use, with its own error.
    """
    def work():
        for name in names:
            try:
                importlib.import_module(name)
            except Exception:  # noqa: BLE001 - the import for use raises it, with its own error
                log.debug("prefetch of %s failed", name, exc_info=True)
        try:
            importlib.import_module("reducer.results").warm_up()
        except Exception:  # noqa: BLE001 - as above
            log.debug("prefetch of the result's modules failed", exc_info=True)

    thread = threading.Thread(target=work, name="threering-prefetch", daemon=True)
    thread.start()
    return thread


def steady_start(case) -> float:
    """Start (s) of the steady window: the ramp plus a quarter of the rest of the run."""
    return case.ramp_time_s + 0.25 * (case.duration_s - case.ramp_time_s)


def steady_summary(ds, *, t_start: float | None = None) -> dict[str, object]:
    """Statistics over the steady window (default ``mbsim_steady_start_s``), trimmed by the one rule of
    :func:`reducer.steady.steady_part` (whole crank revolutions, else whole mesh cycles).

    Keys as the lumped summary: ``mean_output_speed_rpm``, ``mean_mesh_torque_Nm`` (``-sum_i
    mean(mesh_torque_i)``, positive against the load), per plate ``mesh_force_mean_N``,
    ``mesh_force_rms_N`` (RMS of the varying part), ``active_contacts_mean``; and ``real_time_factor``.
    """
    from reducer.steady import mean_statistics, steady_part

    if t_start is None:
        t_start = float(ds.attrs.get("mbsim_steady_start_s", 0.0))
    st, _, _ = steady_part(ds, t_start, int(ds.attrs.get("mbsim_z2", 0)))  # the one rule (reducer.steady)
    acc = st["output_acceleration"].values
    speed = st["output_speed"].values
    return {
        "steady_start_s": t_start,
        "steady_end_s": float(st["time"].values[-1]),
        **mean_statistics(st),
        "mean_input_speed_rpm": rad_per_s_to_rpm(float(st["input_speed"].mean())),
        "mean_load_torque_Nm": float(st["load_torque"].mean()),
        "active_contacts_mean": st["active_contacts"].values.mean(axis=0).tolist(),
        "output_speed_range_rad_per_s": [float(speed.min()), float(speed.max())],
        "output_acceleration_range_rad_per_s2": [float(acc.min()), float(acc.max())],
        "real_time_factor": float(ds.attrs.get("real_time_factor", float("nan"))),
        "wall_time_s": float(ds.attrs.get("wall_time_s", float("nan"))),
    }
