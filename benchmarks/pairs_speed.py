"""Where the time of the lumped tooth-pair model goes (``stiffness_model = "ltca"``, the judged column), in one process.

    python benchmarks/pairs_speed.py [--design PATH] [--duration 0.5] [--repeats 3] [--no-record]
    python benchmarks/pairs_speed.py --compliance both [--design PATH] [--duration 0.5] [--repeats 5]

The vp360 case (360 r/min, 1100 N m), free support crank, numba SDIRK. After a warm-up run (numba compile or cache
load, reported), ``--repeats`` runs interleaved with the fixed reference kernel (``bench_results.reference_seconds``);
the fastest of each counts (the machine is shared). Prints the run's split: the integration (its steps, Jacobians,
Newton iterations and halved steps, from the run's attributes) and the rest of the run (post-processing at the
samples, the result); then the cost of one right-hand side (a full tooth-pair evaluation, at the run's own samples
in order: an upper bound of the calls inside the integration, whose exact skipping gains more from their nearness)
and of one finite-difference Jacobian (at every tenth sample), so that the integration splits into Jacobians x
Jacobian and, by difference, the Newton iterations with the rest (LU solves, stage arithmetic). The ratio reference
kernel / run goes to ``benchmarks/results.json`` (``--no-record`` skips it); ``python benchmarks/check.py`` reruns
0.15 s (:func:`check_measurements`).

``--compliance both``: the tooth-pair compliances against each other instead (issue 20 item 5, "the lumped
tooth-pair mesh within 10% of today's"): after a warm-up of each, ``--repeats`` runs with the potential-energy
compliance and with the design's committed FE pair law (``compliance_model = "fe"``) alternated (each round in turn
first), then one right-hand side of each at the potential-energy run's samples; the ratio potential energy's run
time over the FE law's (the median of the rounds' ratios; higher is faster, >= 0.909 within 10%) is recorded.
``--compliance fe`` times the FE law's run alone against the reference kernel, as the default does.
"""

from __future__ import annotations

import argparse
import platform
import time
from datetime import UTC, datetime
from pathlib import Path

import bench_results
import numba
import numpy as np

from lumped import compiled, model, solve
from reducer.design import DEFAULT_DESIGN, load_design

BENCHMARK = "benchmarks/pairs_speed.py"


@numba.njit
def _rhs_along(t, Y, p):
    s = 0.0
    for k in range(t.size):
        s += model.rhs(t[k], Y[k], p)[0]
    return s


@numba.njit
def _jacobians_along(t, Y, p, scale, every):
    s = 0.0
    for k in range(0, t.size, every):
        s += compiled.jacobian_compiled(t[k], Y[k], p, scale)[0, 0]
    return s


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default=str(DEFAULT_DESIGN))
    ap.add_argument("--duration", type=float, default=0.5, help="simulated seconds of vp360 (default 0.5)")
    ap.add_argument("--repeats", type=int, default=3, help="runs and reference kernels, interleaved (default 3)")
    ap.add_argument("--no-split", action="store_true", help="time the run only (what check.py runs)")
    ap.add_argument("--no-record", action="store_true", help="do not write benchmarks/results.json")
    ap.add_argument("--compliance", choices=("potential_energy", "fe", "both"), default="potential_energy",
                    help="the tooth-pair compliance model (default potential_energy); both: the two against each "
                         "other, same process")
    return ap


def _command(args) -> str:
    cmd = ["python", BENCHMARK]
    if Path(args.design).resolve() != Path(DEFAULT_DESIGN).resolve():
        cmd += ["--design", args.design]
    if args.compliance != "potential_energy":
        cmd += ["--compliance", args.compliance, "--repeats", str(args.repeats)]
    return " ".join(cmd + ["--duration", f"{args.duration:g}"] + (["--no-split"] if args.no_split else []))


def measure(args, *, out=print) -> list[bench_results.Measurement]:
    """Time the run (and unless ``args.no_split`` its split); returns the ratio reference kernel / run."""
    design = load_design(args.design)
    case = design.case("vp360").with_changes(duration_s=args.duration)
    out(f"machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}, "
        f"python {platform.python_version()}; {datetime.now(UTC):%Y-%m-%d %H:%M} UTC")
    p = model.build_params(design, case, stiffness_model="ltca", support_crank="free",
                           compliance_model=args.compliance)
    t0 = time.perf_counter()
    solve.run(design, case.with_changes(duration_s=min(args.duration, 0.12)), case_name="warm", params=p)
    out(f"warm-up (numba compile or cache load): {time.perf_counter() - t0:.2f} s")
    t_run, t_kernel, ds = np.inf, np.inf, None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        r = solve.run(design, case, case_name="bench", params=p)
        dt = time.perf_counter() - t0
        if dt < t_run:
            t_run, ds = dt, r
        t_kernel = min(t_kernel, bench_results.reference_seconds())
    a = ds.attrs
    integ = float(a["lumped_integration_wall_time_s"])
    counts = {k: int(a[f"lumped_{k}"]) for k in ("steps", "jacobians", "newton_iterations", "halved_steps")
              if f"lumped_{k}" in a}
    out(f"design {design.name}, vp360, {args.duration:g} s simulated, ltca, free support crank; fastest of "
        f"{args.repeats}: run {t_run:.3f} s ({args.duration / t_run:.3f}x real time), integration {integ:.3f} s, "
        f"the rest (post-processing, result) {t_run - integ:.3f} s")
    out("integration counts: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    details = {"run_s": round(t_run, 4), "integration_s": round(integ, 4), "real_time_factor":
               round(args.duration / t_run, 4), "reference_kernel_s": round(t_kernel, 4), **counts}
    if not args.no_split:
        Y = np.ascontiguousarray(np.concatenate([ds["displacement"].values, ds["velocity"].values], axis=1))
        t = np.array(ds["time"].values)
        q = model.with_overrides(p, pair_state=np.zeros_like(p.pair_state))
        _rhs_along(t[:3], Y[:3], q)
        t0 = time.perf_counter()
        _rhs_along(t, Y, q)
        us_rhs = (time.perf_counter() - t0) / t.size * 1e6
        scale = solve.state_scale(q)
        _jacobians_along(t[:3], Y[:3], q, scale, 1)
        t0 = time.perf_counter()
        _jacobians_along(t, Y, q, scale, 10)
        us_jac = (time.perf_counter() - t0) / len(range(0, t.size, 10)) * 1e6
        jac_s = counts["jacobians"] * us_jac * 1e-6
        out(f"one right-hand side {us_rhs:.1f} us, one finite-difference Jacobian {us_jac:.1f} us (at the samples)")
        per_stage = counts.get("newton_iterations", 0) / (2 * counts["steps"])
        out(f"split of the integration: Jacobians {jac_s:.3f} s ({100 * jac_s / integ:.0f}%), Newton iterations "
            f"({per_stage:.2f} per stage) and the rest by difference {integ - jac_s:.3f} s "
            f"({100 * (integ - jac_s) / integ:.0f}%)")
        details.update(rhs_us=round(us_rhs, 2), jacobian_us=round(us_jac, 1), jacobian_share=round(jac_s / integ, 3))
    out(f"{bench_results.REFERENCE_KERNEL}: {t_kernel:.3f} s; ratio reference kernel / run {t_kernel / t_run:.3g}")
    where = f"design {design.name}, case vp360, stiffness_model ltca, support crank free, {args.duration:g} s simulated"
    if args.compliance != "potential_energy":
        where += f", compliance_model {args.compliance}"
    return [bench_results.Measurement(
        benchmark=BENCHMARK, what=f"reference kernel / lumped ltca run wall time, {where}", ratio=t_kernel / t_run,
        reference=f"{bench_results.REFERENCE_KERNEL}, same process, interleaved", command=_command(args),
        details=details)]


def measure_compliances(args, *, out=print) -> list[bench_results.Measurement]:
    """The lumped ltca run with the potential-energy compliance against the FE pair law, alternated in one process
    (``--compliance both``); returns the ratio potential energy's run time over the FE law's."""
    import os
    import statistics

    design = load_design(args.design)
    case = design.case("vp360").with_changes(duration_s=args.duration)
    out(f"machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}, "
        f"python {platform.python_version()}; {datetime.now(UTC):%Y-%m-%d %H:%M} UTC, load {os.getloadavg()[0]:.1f}")
    laws = ("potential_energy", "fe")
    params = {c: model.build_params(design, case, stiffness_model="ltca", support_crank="free", compliance_model=c)
              for c in laws}
    for c in laws:
        t0 = time.perf_counter()
        solve.run(design, case.with_changes(duration_s=min(args.duration, 0.12)), case_name="warm", params=params[c])
        out(f"warm-up {c} (numba compile or cache load): {time.perf_counter() - t0:.2f} s")
    times = {c: [] for c in laws}
    runs = {}
    for r in range(args.repeats):
        for c in laws if r % 2 == 0 else laws[::-1]:
            t0 = time.perf_counter()
            ds = solve.run(design, case, case_name="bench", params=params[c])
            times[c].append(time.perf_counter() - t0)
            if times[c][-1] == min(times[c]):
                runs[c] = ds  # the fastest run's attributes
    ratios = [a / b for a, b in zip(times["potential_energy"], times["fe"], strict=True)]
    median = statistics.median(ratios)
    best = min(times["potential_energy"]) / min(times["fe"])
    details = {"load_average": round(os.getloadavg()[0], 2), "best_over_best_ratio": round(best, 4)}
    for c in laws:
        a = runs[c].attrs
        counts = {k: int(a[f"lumped_{k}"]) for k in ("steps", "jacobians", "newton_iterations") if f"lumped_{k}" in a}
        out(f"{c}: run {min(times[c]):.3f} s (fastest of {args.repeats}), integration "
            f"{float(a['lumped_integration_wall_time_s']):.3f} s; " + ", ".join(f"{k} {v}" for k, v in counts.items()))
        details[f"run_s_{c}"] = round(min(times[c]), 4)
        details.update({f"{k}_{c}": v for k, v in counts.items()})
    ds = runs["potential_energy"]
    Y = np.ascontiguousarray(np.concatenate([ds["displacement"].values, ds["velocity"].values], axis=1))
    t = np.array(ds["time"].values)
    for c in laws:
        q = model.with_overrides(params[c], pair_state=np.zeros_like(params[c].pair_state))
        _rhs_along(t[:3], Y[:3], q)
        t0 = time.perf_counter()
        _rhs_along(t, Y, q)
        us = (time.perf_counter() - t0) / t.size * 1e6
        details[f"rhs_us_{c}"] = round(us, 2)
        out(f"{c}: one right-hand side {us:.1f} us (full tooth-pair evaluations at the potential-energy run's samples)")
    out(f"ratio potential energy / FE law run time: {median:.3f} median of the rounds, {best:.3f} best over best "
        "(>= 0.909: within 10%)")
    where = f"design {design.name}, case vp360, stiffness_model ltca, support crank free, {args.duration:g} s simulated"
    return [bench_results.Measurement(
        benchmark=BENCHMARK, what=f"lumped ltca run, FE pair law against the potential-energy compliance, {where}",
        ratio=median, reference="the same run with the potential-energy compliance, same process, alternated (median "
                                "of the rounds' ratios)", command=_command(args), details=details)]


def check_measurements(out=print) -> list[bench_results.Measurement]:
    """What ``python benchmarks/check.py`` compares with its record: 0.15 s of vp360, the run only."""
    return measure(_parser().parse_args(["--duration", "0.15", "--no-split"]), out=out)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.repeats < 1:
        raise SystemExit("--repeats: must be at least 1")
    measurements = measure_compliances(args) if args.compliance == "both" else measure(args)
    if not args.no_record:
        bench_results.record_all(measurements)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
