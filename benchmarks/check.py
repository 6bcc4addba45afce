"""Rerun the cheap benchmarks and compare each speed ratio with its record in benchmarks/results.json.

    python benchmarks/check.py [--record] [--tolerance 0.25] [--results PATH]

Run it before every landing (README, "Development"). Each benchmark of :data:`CHECKS` measures its ratios in one
process (``check_measurements()``: a fast path against its reference); each is compared with the record of the
same benchmark, the same ``what`` and this machine class (benchmarks/bench_results.py). Exit status 1, naming the
benchmark's path, when a ratio is more than ``--tolerance`` (25%) below its record; 0 otherwise. A ratio with no
record on this machine class is reported and passes; ``--record`` writes it as the record (a new machine class).
A record is refreshed on purpose by running the benchmark itself with the options its ``command`` names.

It needs numba's caches warm (any lumped run or the tests fill them): on the project's 2-core machine the whole
check then takes 3-4 s; a cold cache adds the compile (30 s or more), reported as the warm-up.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

import bench_results

CHECKS = ("lumped_speed", "pairs_speed")
"""Modules of benchmarks/ with a ``check_measurements(out=print) -> list[bench_results.Measurement]``."""


def _default_checks():
    return [importlib.import_module(name).check_measurements for name in CHECKS]


def main(argv: list[str] | None = None, *, checks=None, out=print) -> int:
    """Run ``checks`` (callables returning measurements; default: those of :data:`CHECKS`) and compare; the exit
    status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", action="store_true",
                    help="write a measured ratio that has no record on this machine class as its record")
    ap.add_argument("--tolerance", type=float, default=bench_results.TOLERANCE,
                    help="allowed fall below the record, a fraction (default 0.25)")
    ap.add_argument("--results", type=Path, default=bench_results.RESULTS, help="the records (default %(default)s)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    machine = bench_results.machine_class()
    recs = bench_results.load(args.results)
    failed: list[str] = []
    for check in _default_checks() if checks is None else checks:
        for m in check(out=lambda line: out("  " + line)):
            verdict = bench_results.compare(bench_results.find(recs, m.benchmark, m.what, machine["class"]), m,
                                            tolerance=args.tolerance)
            line = f"{verdict.status.upper()}: {verdict.message}"
            if verdict.status == "fail":
                failed.append(m.benchmark)
            elif verdict.status == "no record":
                if args.record:
                    bench_results.record(m, path=args.results)
                    line += f"; recorded in {args.results}"
                else:
                    line += " (passes; --record writes it)"
            out(line)
    out(f"machine class: {machine['class']}; {time.perf_counter() - t0:.1f} s")
    if failed:
        out("check failed: " + ", ".join(dict.fromkeys(failed)))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
