"""``threering shaker``: the paper's vibration test (section 3): random base vibration from an ASD table in both
solvers, with or without load; the response PSDs and grms, the linear prediction, tooth rattle; the report.

The drive is a PSD table (``--psd FILE``, CSV of Hz and g^2/Hz) or the built-in NASA-STD-7001A workmanship profile
(``--profile workmanship``, the default), raised by ``--level`` dB, along ``--axis``, seeded by ``--seed``
(:mod:`reducer.asd`). Each solver runs the case's ramp, the drive's settling (``--drive-settle``) and
``--duration`` s of record, streamed (:mod:`comparison.shaker`); ``--segment S`` cuts the record into segments
of S s, each a run of its own over its stretch of the one drive, on a Dask cluster with ``--workers`` /
``--scheduler``, the PSDs
averaged over the segments. Each run is paired with the same run without the drive (``--no-background`` skips it):
the difference is the response to the drive that the linear prediction predicts.

Writes ``shaker.json``, ``report.md``, ``report.html``, ``figures/drive.png`` (the paper's Fig. 9) and
``figures/response.png`` (Fig. 10) in ``--out``. Exit 0 when the report is written; 2 for bad input or a diverged
run. docs/shaker.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cli.options import (
    add_case_option,
    add_design_option,
    add_json_option,
    add_out_option,
    add_support_crank_option,
    check_number,
    print_json,
    resolve_case,
)
from reducer.design import MESH_STIFFNESS_MODELS

SOLVERS = ("lumped", "mbsim")
DEFAULT_LUMPED_STIFFNESS = "ltca"  # comparison.columns' judged lumped column (tests/cli/test_shaker.py holds it)
DEFAULT_DURATION_S = 1.0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "shaker", help="random base vibration from an ASD table in both solvers (the paper's shaker test)",
        description="Shake the reducer's housing with a random acceleration synthesised from an ASD table, in the "
        "lumped solver and the MuJoCo prototype; write the response PSDs, the linear prediction, the tooth-rattle "
        "statistics and the report (docs/shaker.md).",
    )
    add_design_option(p)
    add_case_option(p, default_case=None, help="operating case of the design (default: its first)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--psd", type=Path, default=None, metavar="FILE",
                     help="ASD table: CSV of frequency (Hz) and ASD (g^2/Hz), log-log interpolated")
    src.add_argument("--profile", choices=("workmanship",), default=None,
                     help="built-in table: workmanship = NASA-STD-7001A minimum workmanship level (6.8 grms; default)")
    p.add_argument("--level", type=float, default=0.0, metavar="DB", help="level relative to the table, dB (default 0)")
    p.add_argument("--axis", choices=("x", "y"), default="x", help="drive axis in the housing frame (default x)")
    load = p.add_mutually_exclusive_group()
    load.add_argument("--torque", type=float, default=None, metavar="T",
                      help="load torque in N m (default: the case's)")
    load.add_argument("--no-load", action="store_true", help="no load torque (the teeth free to rattle)")
    p.add_argument("--rpm", type=float, default=None, metavar="N",
                   help="input crank speed, r/min (default: the case's)")
    p.add_argument("--duration", type=float, default=DEFAULT_DURATION_S, metavar="D",
                   help=f"recorded time per solver, s (default {DEFAULT_DURATION_S:g}; a test specification's 60-120 s "
                   "streams without holding the history)")
    p.add_argument("--drive-settle", type=float, default=None, metavar="S",
                   help="drive time before the record starts, s (default 0.05)")
    p.add_argument("--segment", type=float, default=None, metavar="S",
                   help="cut the record into runs of S s of it (each starts from rest; default: one run)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the drive's phases (default 0)")
    p.add_argument("--solvers", default=",".join(SOLVERS), help="comma-separated: lumped, mbsim (default both)")
    p.add_argument("--mbsim-timestep", type=float, default=None, metavar="S",
                   help="MuJoCo timestep, s (default: the contact's, 2e-5 s; must divide the 4e-5 s record interval)")
    p.add_argument("--lumped-timestep", type=float, default=None, metavar="S",
                   help="lumped sdirk step, s (default 2e-5 s)")
    p.add_argument("--no-background", action="store_true",
                   help="skip the paired run without the drive (half the work; the response then includes what the "
                   "turning reducer makes without the drive: the mesh-frequency lines)")
    add_support_crank_option(p, help="lumped support crank: free (13 DOF, as MuJoCo; default) or prescribed")
    p.add_argument("--lumped-stiffness-model", choices=MESH_STIFFNESS_MODELS, default=DEFAULT_LUMPED_STIFFNESS,
                   help=f"the lumped mesh (default {DEFAULT_LUMPED_STIFFNESS}: the tooth-pair model with its exact "
                   "gaps, as the judged lumped column of `threering compare` and as MuJoCo's involute contact; the "
                   "Table-2 models have the design's backlash, zero for the shipped designs, and cannot separate). "
                   "The linear prediction takes its mean stiffness and damping")
    from studies import distributed

    distributed.add_options(p)
    add_out_option(p, holds="report folder", required=True)
    add_json_option(p, what="the summary (without the PSD arrays)")
    p.set_defaults(func=run)


def _validate(args):
    from comparison import shaker
    from reducer import asd
    from reducer.errors import DesignError

    check_number("--level", args.level, "dB", minimum=-40, maximum=40)
    check_number("--duration", args.duration, "s", above=0, maximum=3600)
    check_number("--drive-settle", args.drive_settle, "s", minimum=0)
    check_number("--segment", args.segment, "s", above=0)
    check_number("--mbsim-timestep", args.mbsim_timestep, "s", minimum=1e-7, maximum=4e-5)
    check_number("--lumped-timestep", args.lumped_timestep, "s", minimum=1e-7, maximum=4e-5)
    if args.seed < 0:
        raise DesignError(f"--seed {args.seed}: not allowed; an integer >= 0")
    names = [s.strip() for s in args.solvers.split(",") if s.strip()]
    if not names or len(set(names)) < len(names) or any(n not in SOLVERS for n in names):
        raise DesignError(f"--solvers {args.solvers}: not allowed; one or two of {', '.join(SOLVERS)}, comma-separated")
    table = asd.read_asd_csv(args.psd) if args.psd is not None else asd.workmanship()
    ns = argparse.Namespace(design=args.design, case=args.case, rpm=args.rpm,
                            torque=0.0 if args.no_load else args.torque, duration=None)
    if ns.case is None:
        from reducer.design import load_design

        ns.case = next(iter(load_design(args.design).cases))
    design, case_name, case = resolve_case(ns)
    drive = asd.Drive(table, level_db=float(args.level), axis=args.axis, seed=int(args.seed))
    if "mbsim" in names and args.mbsim_timestep is not None:  # before any solver runs
        per = (1.0 / drive.sample_rate_hz) / args.mbsim_timestep
        if abs(per - round(per)) > 1e-6:
            raise DesignError(f"--mbsim-timestep {args.mbsim_timestep:g}: not allowed; must divide the record "
                              f"interval {1.0 / drive.sample_rate_hz:g} s (2e-5, 1e-5, 5e-6 s, ...)")
        from mbsim import contacts
        from mbsim.run import check_timestep
        from reducer.errors import SolverError

        cls = contacts.get(contacts.DEFAULT)
        try:
            check_timestep(design, args.mbsim_timestep, mesh_stiffness_N_per_m=cls.stiffness_bound(design, case))
        except SolverError as exc:
            raise DesignError(f"--mbsim-timestep {args.mbsim_timestep:g}: {exc}") from None
    settle = shaker.DEFAULT_SETTLE_S if args.drive_settle is None else args.drive_settle
    h = 1.0 / drive.sample_rate_hz
    if args.duration < 16 * 8 * h:
        raise DesignError(f"--duration {args.duration:g} s: too short; at least {16 * 8 * h:g} s (16 Welch segments)")
    return design, case_name, case, drive, settle, names


def run(args: argparse.Namespace) -> int:
    from comparison import shaker, shaker_report
    from reducer.io import OutputDir

    design, case_name, case, drive, settle, names = _validate(args)
    with OutputDir(args.out, command="shaker") as out_dir:
        for name in shaker_report.OUTPUT_NAMES:
            out_dir.path(name)  # a foreign file of an output's name is refused before any solver runs
        recorders = {}
        n_segments = 0
        lumped_options = {"stiffness_model": args.lumped_stiffness_model}
        for solver in names:
            kw = {"settle_s": settle, "background": not args.no_background, "support_crank": args.lumped_support_crank,
                  "timestep": args.mbsim_timestep if solver == "mbsim" else args.lumped_timestep,
                  "options": lumped_options if solver == "lumped" else {}}
            segs = shaker.segments(solver, drive, args.duration, segment_s=args.segment, **kw)
            n_segments = len(segs)
            print(f"threering shaker: {solver}: {args.duration:g} s of record in {len(segs)} segment(s), drive "
                  f"{drive.scaled_table().grms():.3g} grms along {drive.axis}, load {case.load_torque_N_m:g} N m",
                  file=sys.stderr)
            recorders[solver] = _run_segments(design, case, segs, args)
        summary = shaker.summarise(design, case, drive, recorders, support_crank=args.lumped_support_crank,
                                   lumped_options=lumped_options)
        from reducer.units import rad_per_s_to_rpm

        summary.update(design=design.name, case=case_name, load_torque_N_m=case.load_torque_N_m,
                       input_speed_rpm=rad_per_s_to_rpm(case.input_speed_rad_per_s), record_s=args.duration,
                       segments=n_segments, settle_s=settle, lumped_support_crank=args.lumped_support_crank,
                       lumped_stiffness_model=args.lumped_stiffness_model,
                       mbsim_timestep_s=args.mbsim_timestep, lumped_timestep_s=args.lumped_timestep)
        shaker_report.write(out_dir, summary)
    if args.json:
        print_json(_short(summary))
    else:
        print(shaker_report.markdown(summary))
    print(f"report: {(Path(args.out) / 'report.html').resolve()}", file=sys.stderr)
    return 0


def _short(summary: dict) -> dict:
    drop = {"psd", "random_psd", "drive_psd_g2_per_hz", "bands"}
    out = {k: v for k, v in summary.items() if k not in ("frequency_hz", "linear_psd")}
    out["solvers"] = {s: {k: v for k, v in e.items() if k not in drop} for s, e in summary["solvers"].items()}
    for e in (out, *out["solvers"].values()):
        for key in ("drive_check", "drive_synthesis_check"):
            if key in e:
                e[key] = {k: v for k, v in e[key].items() if k != "bands"}
    return out


def _run_segments(design, case, segs, args):
    from tqdm import tqdm

    from comparison import shaker
    from studies import distributed
    from studies.shaker import code_versions, run_segment_task

    h = 1.0 / segs[0].drive.sample_rate_hz
    total = sum(int(round(s.record_s / h)) for s in segs)
    local = args.workers is None and args.scheduler is None and len(segs) == 1
    if local or (args.workers == 1 and args.scheduler is None):
        rec = None
        with tqdm(total=total, unit="rec", unit_scale=True, desc=segs[0].solver, file=sys.stderr) as bar:
            for seg in segs:
                r = shaker.run_segment(design, case, seg, progress=bar.update)
                rec = r if rec is None else (rec.merge(r) or rec)
        return rec
    spec = distributed.resolve(args.workers, args.scheduler)
    portable = distributed.portable(design)
    with distributed.interruptible(), distributed.open_client(spec) as client:
        distributed.wait_for_workers(client, spec)
        expected = code_versions(segs[0].solver, design)
        futures = [client.submit(run_segment_task, portable, case, seg, expected, pure=False) for seg in segs]
        with tqdm(total=len(segs), unit="segment", desc=segs[0].solver, file=sys.stderr) as bar:
            def done(_j, _r) -> None:
                bar.update(1)

            parts = distributed.gather(client, futures, labels=[f"segment {j}" for j in range(len(segs))],
                                       on_done=done)
    rec = parts[0]
    for r in parts[1:]:
        rec.merge(r)
    return rec

