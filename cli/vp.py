"""``threering vp``: run the MuJoCo virtual prototype (paper section 4.3), write the result and figures."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from cli.options import (
    add_case_options,
    add_compliance_option,
    add_contact_option,
    add_design_option,
    add_json_option,
    add_out_option,
    add_slices_option,
    add_timestep_option,
    print_json,
    resolve_case,
)
from reducer.units import rad_per_s_to_rpm

# Section 4.4 of the paper (ADAMS, 360 r/min input): ranges quoted without units. The output speed's
# nominal value is 360/63 = 5.71 r/min = 0.598 rad/s = 34.3 deg/s, so r/min is the likeliest unit of the
# first range; the acceleration's unit is not stated (deg/s^2 or rad/s^2).
PAPER_OUTPUT_SPEED_RANGE = (1.4527, 15.9817)
PAPER_OUTPUT_ACCELERATION_RANGE = (26909.8303, 59615.0215)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "vp", help="run the MuJoCo virtual prototype (contact gears)",
        description="Simulate the virtual prototype of the paper's section 4.3 (MuJoCo, contact gears) from "
        "rest with a smooth ramp; write the result (netCDF) and figures; print the paper's section 4.4 ADAMS "
        "ranges beside ours.",
    )
    add_design_option(p)
    add_case_options(p, default_case="vp360")
    add_out_option(p, default=Path("out") / "vp", holds="output folder (result file and figures)")
    add_json_option(p)
    add_timestep_option(p)
    p.add_argument("--no-prune", action="store_true", help="collision-check every tooth pair (slow reference; "
                   "mesh contact only)")
    add_contact_option(p)
    add_compliance_option(p, what="the involute contact")
    add_slices_option(p)
    p.add_argument("--no-figures", action="store_true", help="write the result file only")
    p.set_defaults(func=run)


def _range_table(summary: dict) -> str:
    w0, w1 = summary["output_speed_range_rad_per_s"]
    a0, a1 = summary["output_acceleration_range_rad_per_s2"]
    rpm = 60 / (2 * math.pi)
    deg = 180 / math.pi
    pw, pa = PAPER_OUTPUT_SPEED_RANGE, PAPER_OUTPUT_ACCELERATION_RANGE
    return "\n".join([
        "output shaft, steady window          paper S4.4 (ADAMS, units not given)   ours",
        f"  angular velocity                   {pw[0]:g} .. {pw[1]:g}".ljust(74)
        + f"{w0 * rpm:.4g} .. {w1 * rpm:.4g} r/min = {w0:.4g} .. {w1:.4g} rad/s"
        + f" = {w0 * deg:.4g} .. {w1 * deg:.4g} deg/s",
        f"  angular acceleration               {pa[0]:g} .. {pa[1]:g}".ljust(74)
        + f"{a0:.4g} .. {a1:.4g} rad/s^2 = {a0 * deg:.4g} .. {a1 * deg:.4g} deg/s^2",
    ])


def run(args: argparse.Namespace) -> int:
    from cli.options import check_number, require_sampling
    from comparison.solvers import check_run_size
    from reducer.errors import DesignError
    from reducer.io import OutputDir

    check_number("--timestep", args.timestep, "s", minimum=1e-8, maximum=1e-3)  # 1e-8: 1e8 steps per second
    if args.slices is not None and not 1 <= args.slices <= 64:
        raise DesignError(f"--slices {args.slices}: not allowed; must be an integer in 1..64")
    from mbsim import contacts
    from mbsim import run as vp

    timestep = args.timestep if args.timestep is not None else contacts.get(args.contact).default_timestep_s
    interval = max(timestep, vp.DEFAULT_RECORD_INTERVAL_S)

    def checks(design, case):
        require_sampling(args, design, case, rate_hz=1 / interval, what="the vp records")
        check_run_size("mbsim", case, what=f"the vp run of {case.duration_s:g} s simulated",
                       record_interval_s=interval)

    design, case_name, case = resolve_case(args, steady_start=vp.steady_start, what="the vp summary",
                                           checks=checks)
    with OutputDir(args.out, command="vp") as out:
        result_name = f"vp_{case_name}.nc"
        figures = () if args.no_figures else _FIGURES
        for name in (result_name, *(f"{n}.png" for n, _ in figures)):
            out.path(name)  # refused before the run when the folder holds someone else's file of that name
        return _run(args, design, case_name, case, out, result_name, figures)


# the figures of mbsim.plots.write_figures, written through the command's output folder
_FIGURES = (("fig16_output_motion", "plot_output_motion"), ("fig17_mesh_force", "plot_mesh_forces"),
            ("active_contacts", "plot_contacts"), ("bearing_forces", "plot_bearing_forces"))


def _run(args, design, case_name, case, out, result_name, figures) -> int:
    from mbsim import run as vp

    options = {"prune": not args.no_prune, "contact_model": args.contact, "n_slices": args.slices}
    if args.compliance_model is not None:
        options["compliance_model"] = args.compliance_model
    if args.timestep is not None:
        options["timestep"] = args.timestep
    # what this command imports after the run, imported while it steps (mbsim.run.prefetch_modules)
    prefetch = ("mbsim.convergence",) + (("mbsim.plots",) if figures else ())
    ds = vp.run(design, case, case_name=case_name, progress=not args.json, prefetch=prefetch, **options)
    from reducer.results import save_result

    with out.transaction():  # the files of this result move into place together
        result_path = out.save(result_name, lambda p: save_result(ds, p))
        if figures:
            from mbsim import plots  # matplotlib: only when figures are drawn
        for name, fn in figures:
            out.save(f"{name}.png", lambda p, fn=fn: plots.save_figure(getattr(plots, fn)(ds), p))
        out.prune()
    from mbsim.convergence import mesh_dynamics

    summary = vp.steady_summary(ds)
    dyn = mesh_dynamics(ds, design, start_s=summary["steady_start_s"])
    summary.update(mesh_band_rms_N=dyn["mesh_band_rms_N"],
                   output_speed_ripple_rms_rad_per_s=dyn["output_speed_ripple_rms_rad_per_s"],
                   mesh_band_revolutions=dyn["revolutions"])
    summary.update(result_file=str(result_path), case=case_name, design=design.name,
                   paper_output_speed_range=list(PAPER_OUTPUT_SPEED_RANGE),
                   paper_output_acceleration_range=list(PAPER_OUTPUT_ACCELERATION_RANGE))
    if args.json:
        print_json(summary)
        return 0
    n = design.layout.n_plates
    rpm = rad_per_s_to_rpm(case.input_speed_rad_per_s)
    print(f"vp (MuJoCo, {args.contact} contact): {design.name}, case {case_name}: {rpm:g} r/min, "
          f"{case.load_torque_N_m:g} N m, {case.duration_s:g} s simulated in {summary['wall_time_s']:.1f} s wall "
          f"(real-time factor {summary['real_time_factor']:.3g})")
    print(f"steady window {summary['steady_start_s']:.4g} .. {summary['steady_end_s']:.4g} s")
    print(f"mean output speed {summary['mean_output_speed_rpm']:.6g} r/min "
          f"(input {summary['mean_input_speed_rpm']:.6g});"
          f" mean mesh torque {summary['mean_mesh_torque_Nm']:.6g} N m (load {summary['mean_load_torque_Nm']:.6g} N m)")
    for i in range(n):
        print(f"  n{i + 1}: mesh force mean {summary['mesh_force_mean_N'][i]:.6g} N, rms of the varying part "
              f"{summary['mesh_force_rms_N'][i]:.4g} N, active contacts {summary['active_contacts_mean'][i]:.3g}")
    if dyn["revolutions"]:
        print(f"mesh band RMS (k f_m + j f_c, k <= 3, |j| <= 3; last {dyn['revolutions']} crank revolutions): "
              + ", ".join(f"n{i + 1} {b:.4g} N" for i, b in enumerate(dyn["mesh_band_rms_N"]))
              + f"; output-speed ripple RMS {dyn['output_speed_ripple_rms_rad_per_s']:.4g} rad/s")
    print()
    print(_range_table(summary))
    print(f"\nresult: {result_path}")
    return 0
