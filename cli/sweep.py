"""``threering sweep``: operating-point sweeps (input speed x load torque) through the solvers and the statics.

Every (r/min, N m) pair of ``--rpm`` x ``--torque`` is one case of the design (the base ``--case`` with that
speed and torque), run by each solver of ``--solvers`` as ``threering compare`` runs it by default (ramp +
settle + one crank revolution at the point's speed; ``--full``: the case's duration), with the quasi-static
reference beside it. Results are cached in ``OUT/cache`` (keys of :func:`studies.cache.cache_key`), so
a rerun reuses them. Writes ``OUT/sweep.csv``, ``OUT/sweep.json`` and three figures; logic in
:mod:`studies.sweep`; docs/sweeps.md. ``--compliance-model`` goes to every run with tooth pairs (the involute
contact, a design's LTCA mesh) and into its key only when given (:mod:`studies.compliance`).

Exit status: 0 when the files are written; 2 for bad input or a diverged run.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from cli.options import (
    STUDY_COMPLIANCE_NOTE,
    add_case_option,
    add_compliance_option,
    add_contact_option,
    add_design_option,
    add_duration_option,
    add_json_option,
    add_no_cache_option,
    add_out_option,
    add_settle_option,
    add_support_crank_option,
    print_json,
)
from mbsim.contacts import registry as contacts
from studies import distributed


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="sweep operating points (input speed x load torque) through the solvers and the statics",
        description="Run every (speed, torque) pair of --rpm x --torque through the lumped solver and/or the MuJoCo "
        "prototype (short runs as threering compare makes them, cached under OUT/cache) and the quasi-static "
        "reference; write OUT/sweep.csv, OUT/sweep.json (one row per point and solver) and figures. "
        "See docs/sweeps.md.",
    )
    add_design_option(p)
    add_case_option(p, default_case="vp360", help="base operating case of the design; its ramp, gravity and "
                    "friction are kept, its speed and torque replaced by each point's (default vp360)")
    p.add_argument("--rpm", required=True, metavar="LIST",
                   help="comma-separated input crank speeds in r/min, each > 0 (e.g. 120,240,360)")
    p.add_argument("--torque", required=True, metavar="LIST",
                   help="comma-separated load torques in N m, each >= 0 (> 0 with mbsim, whose contact is "
                   "calibrated at the load; e.g. 550,1100)")
    p.add_argument("--solvers", default="lumped,mbsim", help="comma-separated: lumped, mbsim (default both)")
    add_contact_option(p, "--mbsim-contact", what="MuJoCo tooth contact, as vp's (a calibrated one is calibrated "
                       "once per load torque)")
    add_support_crank_option(p, help="lumped variant: free (13 DOF, the mechanism, as the statics and MuJoCo; "
                             "default) or prescribed (the paper's 12 DOF)")
    add_compliance_option(
        p, what="every run of the sweep with tooth pairs (MuJoCo's involute contact; the lumped solver when the "
        "design's mesh.stiffness_model is ltca or ltca_linear)",
        note=STUDY_COMPLIANCE_NOTE + "; the sweep's statics use the design's k_m spring either way (docs/sweeps.md)")
    length = p.add_mutually_exclusive_group()
    add_duration_option(length, help="simulated time of every point, s (default: ramp + settle + 1.05 crank "
                        "revolutions at the point's speed)")
    length.add_argument("--full", action="store_true", help="simulate the case's own duration at every point")
    add_settle_option(p)
    distributed.add_options(p, jobs_alias=True)
    add_no_cache_option(p, help="recompute every run (no OUT/cache)")
    add_out_option(p, required=True, holds="output folder (sweep.csv, sweep.json, the figures, cache/)")
    add_json_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from cli.options import check_settle, check_study_duration, resolve_case
    from studies import sweep as S

    # validate everything before running anything
    solvers = S.parse_solvers(args.solvers)
    rpms = S.parse_values("--rpm", args.rpm, unit="r/min", positive=True, example="120,240,360")
    # MuJoCo's contact is calibrated at the load (the secant mesh stiffness): a zero load has none
    # (and every MuJoCo contact is checked against the statics' mesh stiffness at the load): > 0 with mbsim,
    # as --help says, whatever the contact
    calibrated = "mbsim" in solvers and contacts.entry(args.mbsim_contact).calibrated
    torques = S.parse_values("--torque", args.torque, unit="N m", positive="mbsim" in solvers, example="550,1100",
                             reason=(f"with mbsim's {args.mbsim_contact} contact: it is calibrated at the load"
                                     if calibrated else "with mbsim" if "mbsim" in solvers else ""))
    spec = distributed.resolve(args.workers, args.scheduler)
    settle = check_settle(args)
    check_study_duration(args)
    options = {s: S.solver_options(s, lumped_support_crank=args.lumped_support_crank,
                                   mbsim_contact=args.mbsim_contact) for s in solvers}
    # the base case (with --duration and its ramp fitted as every other command fits it)
    design, case_name, base = resolve_case(argparse.Namespace(design=args.design, case=args.case,
                                                              duration=args.duration))
    from studies import compliance

    # a sweep varies no design field: under fe only the design's own FE table is checked here, before any run
    compliance_model = compliance.check_study(design, list(options.items()), args.compliance_model)
    options = {s: compliance.run_options(s, o, design, args.compliance_model) for s, o in options.items()}
    points = S.grid(rpms, torques)
    cases = [S.point_case(base, pt, settle_s=settle, duration_s=args.duration, full=args.full) for pt in points]
    from reducer.io import OutputDir

    out = Path(args.out)
    out_dir = OutputDir(out, command="sweep")  # checked now, before any solver runs
    with out_dir:
        for name in S.output_names():
            out_dir.path(name)  # a foreign file of an output's name is refused before the sweep, not after
        cache_dir = None if args.no_cache else out_dir.owned_folder("cache")
        return _run(args, S, design, case_name, base, solvers, options, rpms, torques, points, cases, settle, spec,
                    out, out_dir, cache_dir, compliance_model)


def _run(args, S, design, case_name, base, solvers, options, rpms, torques, points, cases, settle, spec, out,
         out_dir, cache_dir, compliance_model) -> int:
    runs = tuple((s, tuple(sorted(options[s].items()))) for s in solvers)
    tasks = [S.PointTask(index=j, point=pt, design=design, case_name=case_name, case=c, runs=runs,
                         settle_s=settle) for j, (pt, c) in enumerate(zip(points, cases, strict=True))]
    from tqdm import tqdm

    from studies import orchestrate

    t0 = time.perf_counter()
    print(f"threering sweep: {len(points)} point(s) x {len(solvers)} solver(s) ({', '.join(solvers)}) on a "
          f"{spec.describe()}, output in {out}", file=sys.stderr)
    if "mbsim" in solvers and contacts.entry(args.mbsim_contact).calibrated:
        print(f"threering sweep: MuJoCo contact '{args.mbsim_contact}', calibrated once per load torque (the "
              "committed calibration where it matches, else about 10 s of static runs; kept in the cache)",
              file=sys.stderr)
    calibrated: list[float] = []

    try:
        with distributed.interruptible(), distributed.open_client(spec) as client:
            workers = distributed.wait_for_workers(client, spec)
            with tqdm(total=len(tasks), unit="point", desc="sweep", file=sys.stderr) as bar:
                def calibrating(task) -> None:
                    torque = task.point.load_torque_N_m
                    calibrated.append(torque)
                    bar.write(f"threering sweep: calibrating the MuJoCo contact at {torque:g} N m", file=sys.stderr)

                results = orchestrate.run_tasks(tasks, S.run_point, client=client, cache_dir=cache_dir,
                                                on_done=lambda _res: bar.update(1), on_calibration=calibrating)
    except distributed.Interrupted as exc:
        print(f"threering sweep: interrupted by {exc}: tasks cancelled, cluster closed, no table written",
              file=sys.stderr)
        return exc.exit_code
    rows = [r for res in results for r in res.rows]
    run_info = [r for res in results for r in res.runs]
    wall = time.perf_counter() - t0
    meta = {
        "case": case_name,
        "grid": {"input_speed_rpm": list(rpms), "load_torque_N_m": list(torques)},
        "solvers": list(solvers),
        "lumped_support_crank": args.lumped_support_crank if "lumped" in solvers else None,
        "mbsim_contact": args.mbsim_contact if "mbsim" in solvers else None,
        # the tooth pairs' compliance model (given or the default); None: no run of the sweep has tooth pairs
        "compliance_model": compliance_model,
        "settle_s": settle,
        "duration": ("given" if args.duration is not None else "full" if args.full else "short"),
        "base_case": {"ramp_time_s": base.ramp_time_s, "gravity_m_per_s2": base.gravity_m_per_s2,
                      "friction_coefficient": base.friction_coefficient, "duration_s": base.duration_s},
        "cache": str(cache_dir) if cache_dir is not None else None,
    }
    paths = S.write_outputs(out_dir, rows, design=design, meta=meta, runs=run_info)
    cached = sum(1 for r in run_info if r["from_cache"])
    summary = {
        "out": str(out),
        "files": {k: str(v) for k, v in paths.items()},
        "points": len(points),
        "rows": len(rows),
        "runs_computed": len(run_info) - cached,
        "runs_from_cache": cached,
        "contact_calibrations_N_m": calibrated,
        "compliance_model": compliance_model,
        "workers": workers,
        "scheduler": spec.scheduler,
        "wall_time_s": wall,
        "max_relative_error_mean_mesh_force_vs_closed_form": _max_rel(
            rows, [f"mesh_force_mean_{p}_N" for p in S.plate_labels(design)], "closed_form_mean_mesh_force_N"),
        "max_relative_error_output_speed_vs_kinematics": _max_rel(
            rows, ["output_speed_mean_rad_per_s"], "kinematic_output_speed_rad_per_s"),
    }
    if args.json:
        print_json(summary)
    else:
        print(_text_table(rows, S.plate_labels(design)))
        print(f"{len(rows)} row(s): {cached} run(s) from the cache, {len(run_info) - cached} computed, "
              f"{len(calibrated)} contact calibration(s), {wall:.1f} s wall")
        print(f"table: {paths['sweep.csv'].resolve()}")
    return 0


def _max_rel(rows, keys, ref) -> float | None:
    errs = [abs(r[k] - r[ref]) / abs(r[ref]) for r in rows for k in keys
            if r[ref] and math.isfinite(r[k]) and math.isfinite(r[ref])]
    return max(errs) if errs else None


def _text_table(rows, plates) -> str:
    head = f"{'r/min':>8} {'N m':>8} {'solver':>7} {'F mean [N]':>11} {'statics':>11} {'F rms [N]':>10} " \
           f"{'w mean [rad/s]':>15} {'ripple rms':>11}"
    lines = [head]
    for r in rows:
        f = sum(r[f"mesh_force_mean_{p}_N"] for p in plates) / len(plates)
        fs = sum(r[f"statics_mesh_force_mean_{p}_N"] for p in plates) / len(plates)
        rms = sum(r[f"mesh_force_rms_varying_{p}_N"] for p in plates) / len(plates)
        lines.append(f"{r['input_speed_rpm']:>8.6g} {r['load_torque_N_m']:>8.6g} {r['solver']:>7} {f:>11.6g} "
                     f"{fs:>11.6g} {rms:>10.4g} {r['output_speed_mean_rad_per_s']:>15.6g} "
                     f"{r['output_speed_ripple_rms_rad_per_s']:>11.4g}")
    return "\n".join(lines)
