"""The lumped SDIRK's scheme before and after issue 22's stage predictor, rate-based Newton test and in-step
sample elements, timed interleaved in one process (the fastest of each).

    python benchmarks/sdirk_schemes.py [paper|ltca] [--rounds 6]

``paper``: 0.2 s of the paper case with the Table-2 (harmonic) mesh, prescribed support crank (the fast path of
``benchmarks/lumped_speed.py``); ``ltca``: 0.5 s of vp360 with the tooth-pair mesh and the free support crank (the
judged column of ``benchmarks/pairs_speed.py``). "before": ``predictor = 0``, ``newton_kappa = -1`` (the
displacement test), ``sample_elements = False`` (the force elements evaluated after the integration); "after": the
defaults of :class:`lumped.integrators.sdirk.SDIRK`. Prints each run's time and Newton iterations and the ratio
before / after of the fastest runs. Whether the scheme converges: ``benchmarks/sdirk_convergence.py``.
"""

from __future__ import annotations

import argparse
import os
import time

from lumped import solve
from lumped.integrators.sdirk import SDIRK
from reducer.design import DEFAULT_DESIGN, load_design


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", choices=("paper", "ltca"))
    ap.add_argument("--rounds", type=int, default=6)
    args = ap.parse_args(argv)
    design = load_design(DEFAULT_DESIGN)
    if args.case == "paper":
        case, opts = design.case("paper").with_changes(duration_s=0.2), {"stiffness_model": "harmonic"}
    else:
        case, opts = design.case("vp360").with_changes(duration_s=0.5), {"stiffness_model": "ltca",
                                                                          "support_crank": "free"}
    before = SDIRK()
    before.predictor, before.newton_kappa, before.sample_elements = 0, -1.0, False
    schemes = {"before": before, "after": SDIRK()}
    saved = solve.METHODS["sdirk"]

    def run(integ):
        solve.METHODS["sdirk"] = integ
        try:
            t0 = time.perf_counter()
            ds = solve.run(design, case, case_name="bench", **opts)
            return time.perf_counter() - t0, ds
        finally:
            solve.METHODS["sdirk"] = saved

    for integ in schemes.values():  # warm-up (numba)
        run(integ)
    best = dict.fromkeys(schemes, float("inf"))
    print(f"{args.case}: {case.duration_s:g} s simulated; load average {os.getloadavg()[0]:.2f}")
    for r in range(args.rounds):
        for name in (("before", "after") if r % 2 == 0 else ("after", "before")):
            dt, ds = run(schemes[name])
            best[name] = min(best[name], dt)
            print(f"  {name}: {dt:.3f} s, {ds.attrs['lumped_newton_iterations']} Newton iterations, "
                  f"{ds.attrs['lumped_jacobians']} Jacobians", flush=True)
    rt = case.duration_s / best["after"]
    print(f"fastest: before {best['before']:.3f} s, after {best['after']:.3f} s ({rt:.2f}x real time); "
          f"before / after {best['before'] / best['after']:.2f}; load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
