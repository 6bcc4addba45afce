"""``threering regress``: recompute the golden statistics and check them (or rewrite them).

Exit status: 0 when every statistic is within its tolerance (or after ``--update``), 1 when any is out of
tolerance (each one is named), 2 for errors (no golden file, a golden made for other design data, bad input,
a diverged run). ``--update`` of a MuJoCo run also measures its noise (two more runs with the contact
stiffness moved by a round-off-sized step) and sets the absolute tolerances from it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cli.options import add_design_option


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "regress", help="check (or --update) the golden mesh-force statistics of both solvers",
        description="Run each golden run's short case (lumped: support crank free; lumped_prescribed: the "
        "paper's 12 DOF; mbsim, mbsim_planar), recompute the statistics of the judged metrics (mean forces and "
        "speed, crank-order share, bearing loads, loaded TE, mesh bands) and compare them with "
        "tests/golden/<design>/<run>.json, refusing a golden made for other design data. Exit 1 naming each "
        "statistic out of tolerance; --update rewrites the golden files on purpose (MuJoCo runs: with their "
        "measured noise, three runs each) and prints the diff.",
    )
    add_design_option(p)
    p.add_argument("--solvers", default=None,
                   help="comma-separated golden runs: lumped (support crank free, the judged variant), "
                   "lumped_prescribed (the paper's 12 DOF), mbsim, mbsim_planar (default: all)")
    p.add_argument("--update", action="store_true", help="rewrite the golden files and print what changed")
    p.add_argument("--golden-dir", type=Path, default=None, metavar="DIR", help="golden directory (tests/golden)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from comparison import regress
    from reducer.design import load_design
    from reducer.errors import DesignError
    from reducer.io import write_text_atomic
    from reducer.resources import writable_data_dir

    design = load_design(args.design)
    golden_dir = args.golden_dir or regress.GOLDEN_DIR
    if args.update and args.golden_dir is None:  # the committed goldens: a source checkout's only
        writable_data_dir("comparison.golden", "threering regress --update")
    names = [s.strip() for s in (args.solvers or ",".join(regress.GOLDEN_RUNS)).split(",") if s.strip()]
    if not names or any(n not in regress.GOLDEN_RUNS for n in names):
        raise DesignError(f"--solvers: {args.solvers!r} is not allowed; a comma-separated subset of "
                          f"{regress.GOLDEN_RUNS}")
    failures = 0
    for solver in names:
        golden = None
        if not args.update:
            golden = regress.load_golden(design, solver, golden_dir=golden_dir)  # refuse early when absent
        print(f"threering regress: {solver}: running the short case ...", file=sys.stderr)
        _, stats, case_name, case = regress.compute(design, solver, progress=True)
        if args.update:
            path = regress.golden_path(design, solver, golden_dir=golden_dir)
            old = None
            if path.exists():
                try:
                    old = regress.read_golden(path)
                except regress.CorruptGoldenError as exc:  # --update is how a corrupt golden is repaired
                    print(f"threering regress: {solver}: {exc}; rewriting it", file=sys.stderr)
            print(f"threering regress: {solver}: measuring the run's noise ...", file=sys.stderr)
            noise = regress.measure_noise(design, solver, stats, progress=True)
            doc = regress.golden_document(stats, design=design, solver=solver, case_name=case_name, case=case,
                                          noise=noise)
            write_text_atomic(path, json.dumps(doc, indent=2) + "\n")
            print(f"{solver}: wrote {path}")
            print(regress.diff_text(old, doc))
            continue
        deviations = regress.check_against(stats, golden)
        if deviations:
            failures += len(deviations)
            print(f"{solver}: {len(deviations)} statistic(s) out of tolerance "
                  f"(golden: {regress.golden_path(design, solver, golden_dir=golden_dir)})")
            for d in deviations:
                print(f"  FAIL {solver} {d}")
        else:
            print(f"{solver}: all {len(golden['statistics'])} statistics within tolerance")
    return 1 if failures else 0
