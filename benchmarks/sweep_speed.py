"""Wall time of ``threering sweep`` with one and with two worker processes, in one process.

    python benchmarks/sweep_speed.py [--rpm 240,360] [--torque 1100] [--solvers lumped,mbsim]

Runs the same sweep twice without the result cache (``--no-cache``), first with ``--jobs 1`` (the baseline),
then with ``--jobs 2``, checks that both tables are identical, and prints the two wall times and their ratio
last. The default grid uses the committed calibration's torque (1100 N m), so no contact calibration runs.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import platform
import tempfile
import time
from pathlib import Path


def _timed_sweep(args, jobs: int, out: Path) -> tuple[float, str]:
    from comparison.cli import main

    argv = ["sweep", "--rpm", args.rpm, "--torque", args.torque, "--solvers", args.solvers, "--no-cache",
            "--jobs", str(jobs), "--out", str(out), "--json"]
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    wall = time.perf_counter() - t0
    if code != 0:
        raise SystemExit(f"threering sweep exited {code}")
    return wall, (out / "sweep.csv").read_text()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rpm", default="240,360")
    p.add_argument("--torque", default="1100")
    p.add_argument("--solvers", default="lumped,mbsim")
    args = p.parse_args()
    print(f"machine: {platform.node()} {platform.machine()}, python {platform.python_version()}; "
          f"date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    with tempfile.TemporaryDirectory() as tmp:
        w1, t1 = _timed_sweep(args, 1, Path(tmp) / "j1")
        w2, t2 = _timed_sweep(args, 2, Path(tmp) / "j2")
    print(f"sweep --rpm {args.rpm} --torque {args.torque} --solvers {args.solvers}: "
          f"--jobs 1 {w1:.1f} s, --jobs 2 {w2:.1f} s; tables identical: {t1 == t2}")
    print(f"speed ratio jobs 2 / jobs 1 (same process): {w1 / w2:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
