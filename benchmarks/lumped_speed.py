"""Wall seconds per simulated second of the lumped solvers on one case, in one process.

    python benchmarks/lumped_speed.py [--design PATH] [--case paper] [--duration 0.2] [--all]
                                      [--support-crank prescribed|free] [--repeats 5] [--no-rk45]
                                      [--no-record]

Runs the reference (RK45 + numpy RHS) and the fast path (numba-compiled SDIRK) on the same case (the
numba compile is done by a warm-up run first and reported separately), prints the agreement of the two
(max mesh-force difference over the mean force, max plate displacement difference over its peak) and the
speed ratio last. It also times a fixed reference computation (``bench_results.reference_seconds``) and prints the
fast path's ratio to it. The fast path and that kernel run ``--repeats`` times each, interleaved (one of each
before the reference, the others after it), and the fastest of each counts (the machine is shared); RK45 runs once.
``--all`` also times scipy LSODA and Radau with the compiled RHS and Jacobian. ``--support-crank free`` times the
13-DOF variant with the free support crank (default: the paper's 12 DOF).

Both ratios go to ``benchmarks/results.json`` (benchmarks/bench_results.py; ``--no-record`` skips it), keyed by
the options that set them; ``python benchmarks/check.py`` reruns the default case without RK45 (``--no-rk45``,
:func:`check_measurements`) and compares the ratio to the reference kernel with its record.
"""

from __future__ import annotations

import argparse
import platform
import time
from datetime import UTC, datetime
from pathlib import Path

import bench_results
import numpy as np

from lumped import solve
from reducer.design import DEFAULT_DESIGN, load_design

BENCHMARK = "benchmarks/lumped_speed.py"
REFERENCE = "scipy solve_ivp RK45 with the numpy right-hand side (lumped.model.rhs), same case, same process"


def _timed(design, case, method: str, support_crank: str):
    t0 = time.perf_counter()
    ds = solve.run(design, case, case_name="bench", method=method, support_crank=support_crank)
    return ds, time.perf_counter() - t0


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default=str(DEFAULT_DESIGN))
    ap.add_argument("--case", default="paper")
    ap.add_argument("--duration", type=float, default=0.2, help="simulated seconds (default 0.2)")
    ap.add_argument("--all", action="store_true", help="also time lsoda and radau (compiled RHS)")
    ap.add_argument("--support-crank", choices=("prescribed", "free"), default="prescribed",
                    help="the paper's 12 DOF (default) or the 13-DOF free support crank")
    ap.add_argument("--repeats", type=int, default=5,
                    help="fast-path and reference-kernel runs, interleaved; the fastest of each counts (default 5)")
    ap.add_argument("--no-rk45", action="store_true",
                    help="time the fast path and the reference kernel only (what check.py runs)")
    ap.add_argument("--no-record", action="store_true", help="do not write benchmarks/results.json")
    return ap


def _command(args) -> str:
    cmd = ["python", BENCHMARK]
    if Path(args.design).resolve() != Path(DEFAULT_DESIGN).resolve():
        cmd += ["--design", args.design]
    if args.case != "paper":
        cmd += ["--case", args.case]
    cmd += ["--duration", f"{args.duration:g}"]
    if args.support_crank != "prescribed":
        cmd += ["--support-crank", args.support_crank]
    if args.no_rk45:
        cmd += ["--no-rk45"]
    return " ".join(cmd)


def measure(args, *, out=print) -> list[bench_results.Measurement]:
    """Time the fast path, the reference (RK45, unless ``args.no_rk45``) and the fixed reference kernel on the case
    of ``args`` (see the module's options); ``out`` prints the figures. Returns the ratios: rk45 / sdirk (with
    RK45) and reference kernel / sdirk."""
    rk45 = not args.no_rk45
    design = load_design(args.design)
    case = design.case(args.case).with_changes(duration_s=args.duration)
    rpm = case.input_speed_rad_per_s * 60 / (2 * np.pi)
    out(f"machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}, "
        f"python {platform.python_version()}; {datetime.now(UTC):%Y-%m-%d %H:%M} UTC")
    out(f"design {design.name}, case {args.case}: {rpm:g} r/min, {case.load_torque_N_m:g} N m, {case.duration_s:g} "
        f"s simulated, mesh stiffness {design.mesh.stiffness_model}, support crank {args.support_crank}")
    t0 = time.perf_counter()
    solve.run(design, case.with_changes(duration_s=2 * case.ramp_time_s + 1e-3), case_name="warm", method="sdirk",
              support_crank=args.support_crank)
    t_warm = time.perf_counter() - t0
    out(f"warm-up (numba compile or cache load): {t_warm:.2f} s")
    fast, t_fast = _timed(design, case, "sdirk", args.support_crank)
    t_kernel = bench_results.reference_seconds()
    if args.all:
        for method in ("lsoda", "radau"):
            _, t_m = _timed(design, case, method, args.support_crank)
            out(f"{method} (scipy, compiled RHS and Jacobian): {t_m:.3f} s wall, "
                f"{t_m / case.duration_s:.3f} s per simulated s")
    ref, t_ref = _timed(design, case, "rk45", args.support_crank) if rk45 else (None, None)
    for _ in range(args.repeats - 1):  # interleaved with the kernel: both see the same moments of the machine
        t_fast = min(t_fast, _timed(design, case, "sdirk", args.support_crank)[1])
        t_kernel = min(t_kernel, bench_results.reference_seconds())
    out(f"sdirk (numba, {fast.attrs['lumped_substeps']} steps per sample, fastest of {args.repeats}): {t_fast:.3f} s "
        f"wall, {t_fast / case.duration_s:.3f} s per simulated s")
    out(f"{bench_results.REFERENCE_KERNEL}: {t_kernel:.3f} s wall, fastest of {args.repeats}")
    where = (f"design {design.name}, case {args.case} ({rpm:g} r/min, {case.load_torque_N_m:g} N m), mesh "
             f"{design.mesh.stiffness_model}, support crank {args.support_crank}, {case.duration_s:g} s simulated")
    details = {"sdirk_s": round(t_fast, 4), "sdirk_runs": args.repeats, "sdirk_steps": int(fast.attrs["lumped_steps"]),
               "warm_up_s": round(t_warm, 2), "reference_kernel_s": round(t_kernel, 4)}
    out_m = []
    if rk45:
        out(f"rk45 (scipy, numpy RHS, {ref.attrs['lumped_rhs_evaluations']} RHS calls): {t_ref:.3f} s wall, "
            f"{t_ref / case.duration_s:.3f} s per simulated s")
        f_mean = float(ref["mesh_force"].mean())
        df = float(np.abs(fast["mesh_force"] - ref["mesh_force"]).max()) / f_mean
        q_ref = ref["displacement"].values[:, 3:]
        dq = float((np.abs(fast["displacement"].values[:, 3:] - q_ref).max(axis=0)
                    / np.abs(q_ref).max(axis=0)).max())
        out(f"agreement: max |dF| / F_mean = {df:.2e}; max plate |dq| / peak = {dq:.2e}")
        out_m.append(bench_results.Measurement(
            benchmark=BENCHMARK, what=f"rk45 / sdirk wall time, {where}", ratio=t_ref / t_fast, reference=REFERENCE,
            command=_command(args),
            details={**details, "rk45_s": round(t_ref, 3), "rk45_rhs_calls": int(ref.attrs["lumped_rhs_evaluations"])}))
    out_m.append(bench_results.Measurement(
        benchmark=BENCHMARK, what=f"reference kernel / sdirk wall time, {where}", ratio=t_kernel / t_fast,
        reference=f"{bench_results.REFERENCE_KERNEL}, same process, interleaved", command=_command(args),
        details=details))
    out(f"speed ratio reference kernel / sdirk: {t_kernel / t_fast:.3g}")
    if rk45:
        out(f"speed ratio rk45 / sdirk: {t_ref / t_fast:.0f}x")
    return out_m


def check_measurements(out=print) -> list[bench_results.Measurement]:
    """The ratios that ``python benchmarks/check.py`` compares with their records: the fast path against the fixed
    reference kernel on the default case (0.2 s of the paper case), without RK45 (tens of seconds)."""
    return measure(_parser().parse_args(["--no-rk45"]), out=out)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.repeats < 1:
        raise SystemExit("--repeats: must be at least 1")
    measurements = measure(args)
    if not args.no_record:
        bench_results.record_all(measurements)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
