"""Does a variant of the lumped SDIRK (stage predictor, Newton stopping test, step) converge to the same judged
statistics as a refined run of the same equations? In one process, no timing beyond each run's own.

    python benchmarks/sdirk_convergence.py [--design PATH] [--run lumped_ltca] [--variants NAME,...]
                                           [--ref-substeps 8] [--ref-rtol 1e-9]

Each variant runs golden run ``--run``'s short case (:data:`comparison.regress.SHORT_RUNS`: 0.25 s of vp360) and its
guarded statistics (:func:`comparison.regress.statistics`: output speed mean and mesh-band ripple, output
acceleration mesh band, mesh force mean, crank order and mesh band, loaded TE, bearing loads) are compared with the
reference: the same model integrated by the unchanged scheme (no predictor, displacement test) at ``--ref-substeps``
steps per 50 us sample (h/4 at the default 8) and Newton tolerance ``--ref-rtol``. Printed per statistic: the
variant's deviation from the reference as a fraction of the golden's bound (``comparison.regress.guard_bound``), the
worst of them, and the run's counts. A variant meets the reference when every statistic is within half its golden's
bound farther from it than the scheme before (no predictor, displacement test, two steps per sample) is
(:data:`ACCEPT_FRACTION`): at the shipped step (25 us) that scheme's own distance from the reference (1.9% of the
output acceleration's mesh band) is far beyond the goldens' bounds (1e-4 of it), so the goldens check that the
scheme is unchanged and this script that a changed one converges to the same equations. ``f(y)`` in a variant's
name: its output acceleration is recomputed as the right-hand side at the sampled state (the scheme before the
stage-derivative output), for comparison."""

from __future__ import annotations

import argparse
import time

import numpy as np

from comparison import regress
from lumped import compiled, model, solve
from lumped.integrators.sdirk import SDIRK
from reducer import kinematics as kin
from reducer.design import DEFAULT_DESIGN, load_design

ACCEPT_FRACTION = 0.5
"""A variant meets the reference when every statistic is within this fraction of its golden bound of the distance
of the scheme before (``before``) from it."""

# name: (substeps, predictor, newton kappa (< 0 displacement test), acceleration from f(y))
VARIANTS = {
    "before-f(y)": (2, 0, -1.0, True),
    "before": (2, 0, -1.0, False),
    "p1": (2, 1, -1.0, False),
    "p2": (2, 2, -1.0, False),
    "p1-rate1": (2, 1, 1.0, False),
    "p1-rate0.1": (2, 1, 0.1, False),
    "p2-rate0.1": (2, 2, 0.1, False),
    "p2-rate0.3": (2, 2, 0.3, False),
    "p2-rate1": (2, 2, 1.0, False),
    "p1-1step": (1, 1, -1.0, False),
    "p1-rate0.1-1step": (1, 1, 0.1, False),
    "p1-rate1-1step": (1, 1, 1.0, False),
}


def _run(design, run_name, *, substeps, predictor, kappa, rtol=None, fy=False):
    short = regress.SHORT_RUNS[run_name]
    case_name, case = short.apply(design)
    integ = SDIRK()
    integ.predictor, integ.newton_kappa = predictor, kappa
    saved = solve.METHODS["sdirk"]
    solve.METHODS["sdirk"] = integ
    try:
        t0 = time.perf_counter()
        ds = solve.run(design, case, case_name=case_name, substeps=substeps, rtol=rtol, **dict(short.options))
        wall = time.perf_counter() - t0
    finally:
        solve.METHODS["sdirk"] = saved
    if fy:  # the output acceleration as the right-hand side at the sampled state (the scheme before)
        opts = dict(short.options)
        p = model.build_params(design, case, stiffness_model=opts.get("stiffness_model"),
                               support_crank=opts.get("support_crank", "prescribed"))
        t = np.array(ds["time"].values)
        Y = np.ascontiguousarray(np.concatenate([ds["displacement"].values, ds["velocity"].values], axis=1))
        acc = compiled.postprocess_compiled(t, Y, p)[4]
        ds["output_acceleration"].values[:] = p.ratio * p.omega_c * kin.step_ramp_rate(t, p.ramp_time) + acc[:, 2]
    return ds, regress.statistics(ds, design, extra=short.extra)["values"], wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default=str(DEFAULT_DESIGN))
    ap.add_argument("--run", default="lumped_ltca", choices=[n for n in regress.GOLDEN_RUNS if n.startswith("lumped")])
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated names of VARIANTS")
    ap.add_argument("--ref-substeps", type=int, default=8)
    ap.add_argument("--ref-rtol", type=float, default=1e-9)
    args = ap.parse_args(argv)
    design = load_design(args.design)
    golden = regress.load_golden(design, args.run)["statistics"]
    _run(design, args.run, substeps=2, predictor=0, kappa=-1.0)  # warm-up (numba)
    ref_ds, ref, wall = _run(design, args.run, substeps=args.ref_substeps, predictor=0, kappa=-1.0,
                             rtol=args.ref_rtol)
    print(f"design {design.name}, golden run {args.run}; reference: {args.ref_substeps} steps per sample, Newton "
          f"rtol {args.ref_rtol:g}, {ref_ds.attrs['lumped_newton_iterations']} Newton iterations, {wall:.1f} s")
    ref_rows = sorted(((abs(entry["value"] - ref[key]) / regress.guard_bound(key, entry), key) for key, entry in
                       golden.items() if key in ref), reverse=True)
    print(f"the golden against the reference: worst |golden - reference| / bound {ref_rows[0][0]:.3g} "
          f"({ref_rows[0][1]})")
    before = _run(design, args.run, substeps=2, predictor=0, kappa=-1.0)[1]
    for name in args.variants.split(","):
        substeps, predictor, kappa, fy = VARIANTS[name]
        ds, stats, wall = _run(design, args.run, substeps=substeps, predictor=predictor, kappa=kappa, fy=fy)
        excess = max((abs(stats[k] - ref[k]) - abs(before[k] - ref[k])) / regress.guard_bound(k, e)
                     for k, e in golden.items() if k in stats and k in ref)
        rows = []
        for key, entry in golden.items():
            if key not in stats or key not in ref:
                continue
            bound = regress.guard_bound(key, entry)
            rows.append((abs(stats[key] - ref[key]) / bound, key, stats[key], ref[key], entry["value"], bound))
        rel = max(abs(stats[k] - ref[k]) / max(abs(ref[k]), 1e-300) for k in golden if k in stats and k in ref)
        rows.sort(reverse=True)
        worst = rows[0]
        gold_dev = max(abs(s - g) / b for _, _, s, _, g, b in rows)
        a = ds.attrs
        print(f"\n{name}: {a['lumped_steps']} steps, {a['lumped_jacobians']} Jacobians, "
              f"{a['lumped_newton_iterations']} Newton iterations, {wall:.2f} s; worst |variant - reference| / bound "
              f"{worst[0]:.3g} ({worst[1]}: {worst[2]:.8g} against {worst[3]:.8g}, bound {worst[5]:.3g}); "
              f"worst |variant - golden| / bound {gold_dev:.3g}; worst relative deviation from the reference "
              f"{rel:.3g}; "
              f"farther from it than the scheme before by at most {excess:.3g} of a bound: "
              f"{'meets' if excess <= ACCEPT_FRACTION else 'does NOT meet'} the reference")
        for frac, key, s, r, g, b in rows[:4]:
            print(f"    {key}: {s:.9g} (reference {r:.9g}, golden {g:.9g}, bound {b:.3g}): {frac:.3g} of the bound")
        for _frac, key, s, r, g, b in rows:
            if abs(s - g) > b:
                print(f"    beyond its golden's bound: {key}: {s:.9g}, golden {g:.9g} ({abs(s - g) / b:.3g} of the "
                      f"bound), reference {r:.9g}: |variant - reference| {abs(s - r):.4g}, |before - reference| "
                      f"{abs(before[key] - r):.4g}, |golden - reference| {abs(g - r):.4g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
