"""The lumped SDIRK before and after a change, timed interleaved in one process (the fastest of each).

    python benchmarks/sdirk_schemes.py [paper|harmonic|ltca] [--rounds 6] [--against COMMIT]

``paper``: 0.2 s of the paper case with the Table-2 (harmonic) mesh, prescribed support crank (the fast path of
``benchmarks/lumped_speed.py``); ``harmonic``: 0.5 s of vp360 with the Table-2 mesh and the free support crank (the
cheapest mesh on the judged column's case); ``ltca``: 0.5 s of vp360 with the tooth-pair mesh and the free support
crank (the judged column of ``benchmarks/pairs_speed.py``).

Without ``--against``: issue 22's stage predictor, rate-based Newton test and in-step sample elements, "before"
``predictor = 0``, ``newton_kappa = -1`` (the displacement test), ``sample_elements = False`` (the force elements
evaluated after the integration), "after" the defaults of :class:`lumped.integrators.sdirk.SDIRK`.

``--against COMMIT``: "before" is the integrator module ``lumped/integrators/sdirk.py`` of that commit (``git show``,
written to a temporary folder and imported from there: numba compiles it once per run, not cached), with its own
defaults, over this checkout's model (``lumped.model.rhs``, ``evaluate``: the commit's integrator calls them, the
same functions); "after" this checkout's. Both over the same params in the same process.

Prints each run's time, Newton iterations and Jacobians and the ratio before / after of the fastest runs, with the
load average. Whether a scheme converges: ``comparison/lumped_convergence.py``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lumped import solve
from lumped.integrators.sdirk import SDIRK
from reducer.design import DEFAULT_DESIGN, load_design

ROOT = Path(__file__).resolve().parent.parent
INTEGRATOR = "lumped/integrators/sdirk.py"


def _integrator_of(commit: str, folder: Path):
    """The SDIRK class of :data:`INTEGRATOR` at ``commit``, imported from a copy in ``folder``."""
    try:
        src = subprocess.run(["git", "show", f"{commit}:{INTEGRATOR}"], cwd=ROOT, capture_output=True, text=True,
                             check=True, timeout=60).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise SystemExit(f"--against: {commit!r} is not a commit of this repository with {INTEGRATOR} ({exc})") from exc
    path = folder / "sdirk_before.py"
    path.write_text(src, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("sdirk_before", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["sdirk_before"] = module
    spec.loader.exec_module(module)
    return module.SDIRK()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", choices=("paper", "harmonic", "ltca"))
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--against", metavar="COMMIT", help="before: this commit's integrator module")
    args = ap.parse_args(argv)
    design = load_design(DEFAULT_DESIGN)
    if args.case == "paper":
        case, opts = design.case("paper").with_changes(duration_s=0.2), {"stiffness_model": "harmonic"}
    else:
        case, opts = design.case("vp360").with_changes(duration_s=0.5), {"stiffness_model": args.case,
                                                                          "support_crank": "free"}
    with tempfile.TemporaryDirectory() as tmp:
        if args.against:
            before = _integrator_of(args.against, Path(tmp))
        else:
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
        what = f"against {args.against}" if args.against else "scheme options"
        print(f"{args.case}: {case.duration_s:g} s simulated, {what}; load average {os.getloadavg()[0]:.2f}")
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
