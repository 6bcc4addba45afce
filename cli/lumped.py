"""``threering lumped``: run the 12-DOF lumped model (or its 13-DOF free-support-crank variant), write the result
file and the figures (Figs. 11-14)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from cli.options import (
    add_case_options,
    add_compliance_option,
    add_design_option,
    add_json_option,
    add_out_option,
    print_json,
    resolve_case,
)
from lumped.integrators import registry as integrators
from reducer.design import MESH_STIFFNESS_MODELS

# Section 4.1 of the paper: "amplitudes" of the vibration response at 164.75 r/min and 1100 N m
# (translations in m, rotations in rad), for the paper's design (three plates).
PAPER_AMPLITUDES = {
    "x_w": 1.5e-6, "y_w": 2e-6, "theta_w": 9.77e-4,
    "x_n1": 0.6e-6, "y_n1": 3e-6, "theta_n1": 5.81e-6,
    "x_n2": 15e-6, "y_n2": 15e-6, "theta_n2": 7.16e-5,
    "x_n3": 1.2e-6, "y_n3": 30e-6, "theta_n3": 1.0651e-4,
}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "lumped", help="run the 12-DOF lumped-parameter model (13 DOF with --support-crank free)",
        description="Simulate the 12-DOF nonlinear lumped model (paper section 2) from rest; write the result "
        "(netCDF) and figures; print the paper's section 4.1 amplitudes beside ours. --support-crank free adds the "
        "support crankshaft's rotation (13 DOF), see docs/lumped-model.md section 9.",
    )
    add_design_option(p)
    add_case_options(p, default_case="paper")
    add_out_option(p, default=Path("out") / "lumped", holds="output folder (result file and figures)")
    add_json_option(p)
    p.add_argument("--method", default=integrators.DEFAULT, choices=integrators.names(),
                   help="integrator: " + "; ".join(f"{e.name} ({e.description})" for e in integrators.ENTRIES))
    p.add_argument("--stiffness-model", choices=MESH_STIFFNESS_MODELS, default=None,
                   help="mesh stiffness model (default: the design's mesh.stiffness_model)")
    add_compliance_option(p, what="the tooth-pair mesh (--stiffness-model ltca or ltca_linear)")
    p.add_argument("--damping-model", choices=("table", "ratio"), default=None,
                   help="mesh damping: Table 2 value or Eq. 14 from the damping ratio (default: the design's)")
    p.add_argument("--support-crank", choices=("prescribed", "free"), default="prescribed",
                   help="prescribed: both cranks driven, the paper's 12 DOF (default); free: the support crank "
                   "turned by the plates (Table 3), 13 DOF")
    p.add_argument("--ishikawa-scaling", choices=("mean", "none"), default="mean",
                   help="Ishikawa stiffness: scale its shape to the design's mean (default) or use it as computed")
    p.add_argument("--backlash", type=float, default=None, metavar="UM",
                   help="total backlash 2 b_h of Eq. 8 in micrometres (overrides mesh.backlash)")
    p.add_argument("--transmission-error", type=float, default=None, metavar="UM",
                   help="amplitude e_r of Eq. 7 in micrometres (overrides mesh.transmission_error)")
    p.add_argument("--bearing-clearance", type=float, default=None, metavar="UM",
                   help="radial clearance of every bearing in micrometres (overrides both bearings' value)")
    p.add_argument("--sample-rate", type=float, default=20_000.0, metavar="HZ", help="output sampling rate")
    p.add_argument("--no-figures", action="store_true", help="write the result file only")
    p.set_defaults(func=run, case=None)  # None: "paper" when the design has it, else the design's first case


def _amplitude_table(summary: dict, n_plates: int) -> str:
    amp = summary["displacement_amplitude"]
    peak = summary["displacement_peak"]
    rows = [f"{'DOF':<10}{'paper S4.1':>14}{'ours: peak':>14}{'ours: steady 1/2 p-p':>22}"]
    for name in amp:
        unit, s = ("rad", 1.0) if name.startswith(("theta", "phi")) else ("um", 1e6)
        paper = PAPER_AMPLITUDES.get(name) if n_plates == 3 else None
        ptxt = f"{paper * s:.4g} {unit}" if paper is not None else "-"
        rows.append(f"{name:<10}{ptxt:>14}{peak[name] * s:>10.4g} {unit:<3}{amp[name] * s:>18.4g} {unit}")
    return "\n".join(rows)


def _force_overrides(args: argparse.Namespace) -> dict[str, float]:
    """Model-parameter overrides from the micrometre options (SI inside), refusing negative values."""
    from reducer.errors import DesignError

    out: dict[str, float] = {}
    for option, value, fields in (
        ("--backlash", args.backlash, {"b_h": 0.5}),
        ("--transmission-error", args.transmission_error, {"te_amp": 1.0}),
        ("--bearing-clearance", args.bearing_clearance, {"clr_out": 1.0, "clr_pb": 1.0}),
    ):
        if value is None:
            continue
        if not (math.isfinite(value) and value >= 0):
            raise DesignError(f"{option}: {value!r} um is not allowed; must be a number >= 0")
        out.update({f: value * 1e-6 * k for f, k in fields.items()})
    return out


def _mesh_stiffness_figure(design, ds, out, scaling: str) -> None:
    """Fig. 5: the Ishikawa cycle of the design beside the stiffness the run used (a model property)."""
    import numpy as np

    from lumped import model, plots, stiffness
    from reducer.errors import GeometryError

    try:
        cycle = stiffness.ishikawa_mesh_cycle(design)
    except GeometryError:
        return
    used_model = ds.attrs["lumped_stiffness_model"]
    case = next(iter(design.cases.values()))
    # the tooth pairs at the state ("ltca") have no table: drawn is their tangent stiffness at the LTCA's pose at
    # the case's load, which is the "ltca_linear" table
    drawn = "ltca_linear" if used_model == "ltca" else used_model
    p = model.build_params(design, case, stiffness_model=drawn, ishikawa_scaling=scaling)
    psi = 2 * np.pi * cycle.position / cycle.base_pitch
    k_used = [p.k_mesh * model.mesh_stiffness_factor(p, float(a)) for a in psi]
    pairs = None
    label = f"used by this run ({used_model})"
    if used_model in ("ltca", "ltca_linear"):  # the LTCA has its own pairs in contact (at the case's load)
        pairs = (f"pairs ({used_model})", [model.mesh_pairs(p, float(a)) for a in psi])
        if used_model == "ltca":
            label = "ltca: tangent at the LTCA pose"
    fig = plots.plot_mesh_stiffness(cycle, k_mean=design.mesh.mean_stiffness_N_per_m, used=(label, k_used),
                                    used_pairs=pairs)
    out.save("fig05_mesh_stiffness.png", lambda p: plots.save_figure(fig, p))


FIGURES = ("fig11_displacement", "fig12_velocity", "fig13_phase", "fig14_bearing_loads", "mesh_force",
           "output_motion", "support_crank", "fig05_mesh_stiffness")


def run(args: argparse.Namespace) -> int:
    from cli.options import check_number
    from comparison.solvers import check_run_size
    from reducer.design import load_design
    from reducer.errors import DesignError
    from reducer.io import OutputDir
    from reducer.kinematics import mesh_frequency_hz
    from reducer.units import rad_per_s_to_rpm

    check_number("--sample-rate", args.sample_rate, "Hz", above=0)
    if args.case is None:
        cases = load_design(args.design).cases
        args.case = "paper" if "paper" in cases else next(iter(cases))
    def checks(design, case):
        f_mesh = mesh_frequency_hz(design, case.input_speed_rad_per_s)
        if args.sample_rate < 4 * f_mesh:
            raise DesignError(f"--sample-rate {args.sample_rate:g}: not allowed; at least 4 samples per mesh cycle "
                              f"are needed here: >= {4 * f_mesh:.4g} Hz (mesh frequency {f_mesh:.4g} Hz at "
                              f"{rad_per_s_to_rpm(case.input_speed_rad_per_s):g} r/min)")
        check_run_size("lumped", case, what=f"the lumped run of {case.duration_s:g} s at {args.sample_rate:g} Hz",
                       sample_rate_hz=args.sample_rate)

    # the lumped steady start is ramp + settling, capped at half the run: the window starts no earlier than that
    design, case_name, case = resolve_case(args, steady_start=lambda c: max(c.ramp_time_s, 0.5 * c.duration_s),
                                           what="the lumped summary", checks=checks)
    overrides = _force_overrides(args)
    with OutputDir(args.out, command="lumped") as out:
        result_name = f"lumped_{case_name}.nc"
        for name in (result_name, *(() if args.no_figures else (f"{f}.png" for f in FIGURES))):
            out.path(name)  # refused before the run when the folder holds someone else's file of that name
        return _run(args, design, case_name, case, overrides, out, result_name)


def _run(args, design, case_name, case, overrides, out, result_name) -> int:
    from lumped import plots, solve
    from reducer.results import save_result

    ds = solve.run(design, case, case_name=case_name, progress=not args.json, method=args.method,
                   sample_rate_hz=args.sample_rate, stiffness_model=args.stiffness_model,
                   damping_model=args.damping_model, ishikawa_scaling=args.ishikawa_scaling,
                   support_crank=args.support_crank, **overrides,
                   **({"compliance_model": args.compliance_model} if args.compliance_model is not None else {}))
    with out.transaction():  # the files of this result move into place together
        result_path = out.save(result_name, lambda p: save_result(ds, p))
        if not args.no_figures:
            t0 = float(ds.attrs["lumped_steady_start_s"])
            for name, fig in (
                ("fig11_displacement", plots.plot_displacements(ds)),
                ("fig12_velocity", plots.plot_velocities(ds)),
                ("fig13_phase", plots.plot_phase_diagrams(ds, t_start=t0)),
                ("fig14_bearing_loads", plots.plot_bearing_loads(ds)),
                ("mesh_force", plots.plot_mesh_forces(ds)),
                ("output_motion", plots.plot_output_motion(ds)),
            ):
                out.save(f"{name}.png", lambda p, fig=fig: plots.save_figure(fig, p))
            if args.support_crank == "free":
                fig = plots.plot_support_crank(ds)
                out.save("support_crank.png", lambda p: plots.save_figure(fig, p))
            _mesh_stiffness_figure(design, ds, out, args.ishikawa_scaling)
        out.prune()
    summary = solve.steady_summary(ds)
    summary.update(result_file=str(result_path), method=args.method, case=case_name, design=design.name,
                   stiffness_model=ds.attrs["lumped_stiffness_model"])
    if args.json:
        print_json(summary)
        return 0
    n = design.layout.n_plates
    dofs = "13 DOF, free support crank" if args.support_crank == "free" else "12 DOF, both cranks prescribed"
    print(f"lumped {args.method} ({dofs}): {design.name}, case {case_name}: "
          f"{case.input_speed_rad_per_s * 60 / (2 * math.pi):g} r/min, {case.load_torque_N_m:g} N m, "
          f"{case.duration_s:g} s in {summary['wall_time_s']:.2f} s wall")
    turns = summary["whole_crank_turns"]
    print(f"steady part from t = {summary['steady_start_s']:.4f} s (ramp + 10 slowest time constants); statistics "
          f"over {f'{turns} whole crank turn(s)' if turns else 'whole mesh periods (less than one crank turn)'}")
    print(f"mean output speed {summary['mean_output_speed_rpm']:.5g} r/min; mean mesh torque "
          f"{summary['mean_mesh_torque_Nm']:.6g} N m (load {case.load_torque_N_m:g} N m)")
    order1 = summary.get("mesh_force_crank_order_1_N")
    bearings = summary["bearing_load_mean_N"]
    for i in range(n):
        o1 = f", crank order 1 {order1[i]:.4g} N" if order1 else ""
        print(f"  n{i + 1}: mesh force mean {summary['mesh_force_mean_N'][i]:.6g} N, "
              f"rms of the varying part {summary['mesh_force_rms_N'][i]:.4g} N{o1}; bearing loads (mean) input "
              f"{bearings[f'n{i + 1}_input']:.5g} N, support {bearings[f'n{i + 1}_support']:.5g} N")
    print(f"  output bearings (mean): {bearings['output']:.4g} N")
    if "mean_support_crank_torque_Nm" in summary:
        print(f"mean torque of the plates on the input crank {summary['mean_input_crank_torque_Nm']:.5g} N m, "
              f"on the support crank {summary['mean_support_crank_torque_Nm']:.3g} N m")
    print("\nvibration amplitudes (paper: section 4.1, its design at 164.75 r/min, 1100 N m):")
    print(_amplitude_table(summary, n))
    print(f"\nresult: {result_path}")
    return 0
