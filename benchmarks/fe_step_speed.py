"""The involute contact's step with the FE-informed pair law against the potential-energy law, same process.

    python benchmarks/fe_step_speed.py [--design PATH] [--steps 500] [--repeat 31] [--no-record]

The three-plate prototype with the involute contact (``contact_model = "involute"``, its default step 2e-5 s) is run
through its load ramp (the model case, the ramp shortened to 0.02 s) to a loaded state; from that state, restored
each time, ``--steps`` steps of the compiled loop (:meth:`mbsim.contacts.involute_kernel.InvoluteKernel.step`:
``mj_step1``, the tooth forces, ``mj_step2``) with the potential-energy compliance and with the committed FE pair law
(:func:`reducer.fe_law_tables.packaged_fe_pair_law`), alternated in ``--repeat`` rounds (each round both, in turn
first; a first round to compile and warm, not counted). The ratio (potential energy's time over the FE law's; higher
is faster, 1 the same) is the median of the rounds' ratios (the shared machine's load moves single rounds by 2x; the
best over the best is printed beside it): the issue's test "the involute contact's step within 10% of today's"
(>= 0.909). Written to benchmarks/results.json (``bench_results.record``) unless
``--no-record``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv=None) -> int:
    from mbsim import builder
    from mbsim.builder import BuildOptions
    from mbsim.contacts.involute_kernel import InvoluteKernel
    from mbsim.prototype import Prototype
    from mbsim.stepping import step_functions
    from reducer.design import DEFAULT_DESIGN, load_design
    from reducer.fe_law_tables import packaged_fe_pair_law

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default=str(DEFAULT_DESIGN))
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=31)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    design = load_design(args.design)
    case = builder.model_case(design).with_changes(ramp_time_s=0.02, duration_s=1.0)
    proto = Prototype(design, case, options=BuildOptions(contact_model="involute"))
    m, d = proto.model, proto.data
    proto.begin()
    for _ in range(30):  # 0.03 s: through the ramp, loaded
        proto.advance(50)
    state = mujoco.MjData(m)
    mujoco.mj_copyData(state, m, d)
    pe = proto.contact.kernel
    fe = InvoluteKernel(m, design, case, fe_law=packaged_fe_pair_law(design))
    fns = step_functions()
    times = {"potential_energy": [], "fe": []}
    touching = {}
    for r in range(args.repeat + 1):  # the first round compiles and warms; not counted
        for name, kernel in (("potential_energy", pe), ("fe", fe)) if r % 2 == 0 else (("fe", fe),
                                                                                       ("potential_energy", pe)):
            mujoco.mj_copyData(d, m, state)
            kernel.reset()
            t0 = time.perf_counter()
            kernel.step(m, d, args.steps, fns)
            dt = time.perf_counter() - t0
            if not np.all(np.isfinite(d.qvel)):
                raise SystemExit(f"{name}: the state diverged")
            touching[name] = int(kernel.stats[:, 4].sum())
            if r > 0:
                times[name].append(dt)
    best = {k: min(v) for k, v in times.items()}
    ratio = best["potential_energy"] / best["fe"]
    median = float(np.median(np.array(times["potential_energy"]) / np.array(times["fe"])))
    us = {k: v / args.steps * 1e6 for k, v in best.items()}
    load = os.getloadavg()[0]
    print(f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {platform.machine()}, {os.cpu_count()} cores, load {load:.1f}, "
          f"design {design.name}, {args.steps} steps from a loaded state, {args.repeat} rounds")
    print(f"involute step, potential energy: {us['potential_energy']:.2f} us ({touching['potential_energy']} "
          f"contacts carrying load at the end)")
    print(f"involute step, FE pair law:      {us['fe']:.2f} us ({touching['fe']} contacts)")
    print(f"ratio potential energy / FE law: {ratio:.3f} best over best, {median:.3f} median of the rounds "
          "(>= 0.909: within the issue's 10%)")
    if not args.no_record:
        import bench_results

        bench_results.record(bench_results.Measurement(
            benchmark="benchmarks/fe_step_speed.py",
            what=f"involute contact step with the FE pair law, {design.name}, {args.steps} steps, {args.repeat} "
                 "rounds",
            ratio=median, reference="the same steps with the potential-energy compliance, same process (median of "
                                    "the rounds' ratios: single rounds move by 2x with the shared machine's load)",
            command=f"python benchmarks/fe_step_speed.py --design {args.design} --steps {args.steps} "
                    f"--repeat {args.repeat}",
            details={"step_us_potential_energy": us["potential_energy"], "step_us_fe": us["fe"],
                     "best_over_best_ratio": ratio, "load_average": load}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
