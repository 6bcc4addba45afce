"""LTCA speed (positions per second) and the lumped fast path with the LTCA mesh against the Table 2 mesh.

    python benchmarks/ltca_speed.py [--design PATH] [--positions 64] [--duration 0.5]

1. One mesh cycle of ``--positions`` positions at the shipped load per plate, after a warm-up (numba compile,
   reported separately): positions per second.
2. The lumped fast path (numba SDIRK, free support crank) on the vp360 case with ``stiffness_model="harmonic"``
   (Table 2's k_m with Eq. 9), ``"ltca_linear"`` (the LTCA linearised along the line of action) and ``"ltca"``
   (the tooth pairs at the state), the same case and duration, alternating three times each; the parameters are
   built before the timed runs. Prints each and its ratio to the harmonic one, and the right-hand side's cost.
"""

from __future__ import annotations

import argparse
import platform
import time
from datetime import UTC, datetime

import numpy as np

from lumped import model, solve
from reducer import ltca
from reducer.design import DEFAULT_DESIGN, load_design


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default=str(DEFAULT_DESIGN))
    ap.add_argument("--positions", type=int, default=64)
    ap.add_argument("--duration", type=float, default=0.5)
    args = ap.parse_args(argv)
    design = load_design(args.design)
    case = design.case("vp360").with_changes(duration_s=args.duration)
    torque = case.load_torque_N_m / design.layout.n_plates
    t0 = time.perf_counter()
    m = ltca.design_model(design)
    ltca.mesh_cycle(m, [torque], n_positions=8)
    compile_s = time.perf_counter() - t0
    reps = []
    for _ in range(5):
        t0 = time.perf_counter()
        ltca.mesh_cycle(m, [torque], n_positions=args.positions)
        reps.append(time.perf_counter() - t0)
    best = min(reps)
    print(f"machine: {platform.machine()} {platform.processor() or ''} | {datetime.now(UTC):%Y-%m-%d %H:%M} UTC")
    print(f"LTCA: first use (compile or cache load) {compile_s:.2f} s; {args.positions} positions at "
          f"{torque:.1f} N m per plate in {best * 1e3:.1f} ms (best of 5): {args.positions / best:.0f} positions/s")
    params = {sm: model.build_params(design, case, stiffness_model=sm, support_crank="free")
              for sm in ("harmonic", "ltca_linear", "ltca")}
    for sm in params:  # warm-up: compile the integrator for both table shapes
        solve.run(design, case.with_changes(duration_s=0.12), case_name="bench", params=params[sm])
    times = {sm: [] for sm in params}
    for _ in range(3):
        for sm, p in params.items():
            t0 = time.perf_counter()
            solve.run(design, case, case_name="bench", params=p)
            times[sm].append(time.perf_counter() - t0)
    h = min(times["harmonic"])
    print(f"lumped fast path, {args.duration:g} s of vp360, free support crank (best of 3): "
          + ", ".join(f"{sm} {min(v):.3f} s" for sm, v in times.items()))
    print("ratio to harmonic: " + ", ".join(f"{sm} {min(v) / h:.2f}" for sm, v in times.items()))
    n_dof = model.dof_count(params["ltca"])
    y = np.zeros(2 * n_dof)
    for sm in ("harmonic", "ltca"):
        solve.rhs_compiled(1.0, y, params[sm])
        t0 = time.perf_counter()
        for _ in range(2000):
            solve.rhs_compiled(1.0, y, params[sm])
        print(f"right-hand side, {sm}: {(time.perf_counter() - t0) / 2000 * 1e6:.1f} us per call (2000 calls, "
              "from Python)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
