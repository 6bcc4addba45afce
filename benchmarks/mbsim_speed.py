"""Real-time factor of the full three-plate virtual prototype at the chosen timestep, per contact model.

    python benchmarks/mbsim_speed.py [--design PATH] [--sim-time 0.02] [--timestep 1e-5]
                                     [--contact mesh|planar|both] [--no-prune] [--flank-points N] [--gap-um G]

Runs the model case (default vp360) from rest for ``--sim-time`` seconds after a warm-up of 0.005 s at full
load (the ramp shortened to the warm-up), stepping and measuring as ``mbsim.run.run`` does (MuJoCo steps one
record interval, then the measures are read), and prints per-step wall time, the share of collision detection
(MuJoCo timers), the number of contacts and the real-time factor. ``--contact both`` (default) times the mesh
contact (MuJoCo collides the tooth prisms; pruned unless ``--no-prune``) and then the planar contact
(:mod:`mbsim.planar`) in the same process, and prints the ratio planar / mesh last.
"""

from __future__ import annotations

import argparse
import platform
import time

import mujoco


def _time_one(design, case, args, contact_model: str) -> dict:
    from mbsim import builder, calibrate, pruning
    from mbsim.builder import BuildOptions
    from mbsim.run import DEFAULT_RECORD_INTERVAL_S, Prototype

    warm = 0.005
    contact = calibrate.contact_for(design, builder.model_case(design))
    prune = not args.no_prune and contact_model == "mesh"
    win = None
    if args.gap_um is not None:
        win = pruning.windows(design, case, g_max=args.gap_um * 1e-6)
    slots = pruning.pair_slots(design, case, win=win) if (prune and args.filter == "pairs") else 0
    proto = Prototype(design, case, options=BuildOptions(timestep_s=args.timestep, contact=contact,
                                                         flank_points=args.flank_points, pair_slots=slots,
                                                         contact_model=contact_model))
    if prune:
        cls = pruning.PairFilter if args.filter == "pairs" else pruning.SectorFilter
        proto.filter = cls(proto.model, design, case, win=win)
    m, d = proto.model, proto.data
    if args.threads > 0:
        mujoco.mju_threadpool(d, args.threads)
    every = max(1, int(round(DEFAULT_RECORD_INTERVAL_S / args.timestep)))
    for _ in range(int(round(warm / args.timestep)) // every):  # warm-up (and numba compile of the kernel)
        proto.advance(every)
        proto.measure()
    for t in range(len(d.timer)):
        d.timer[t].duration = 0.0
        d.timer[t].number = 0
    n = int(round(args.sim_time / args.timestep)) // every * every
    t0 = time.perf_counter()
    for _ in range(n // every):  # as mbsim.run.run: MuJoCo steps a record interval, then the measures
        proto.advance(every)
        proto.measure()
    wall = time.perf_counter() - t0
    timer = mujoco.mjtTimer
    contacts = d.ncon if proto.planar is None else int(proto.planar.stats[:, 4].sum())
    return {"model": contact_model, "pruned": prune, "ngeom": m.ngeom, "steps": n, "wall": wall,
            "step_us": wall / n * 1e6, "mj_step_us": d.timer[timer.mjTIMER_STEP].duration / n * 1e6,
            "collision_us": d.timer[timer.mjTIMER_POS_COLLISION].duration / n * 1e6, "contacts": contacts,
            "rtf": args.sim_time / wall,
            "filter": (f" (enabled {proto.filter.enabled_fraction:.0%} of the pieces)" if proto.filter else "")}


def main() -> int:
    from mbsim import builder
    from reducer.design import DEFAULT_DESIGN, load_design

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--design", default=str(DEFAULT_DESIGN))
    p.add_argument("--sim-time", type=float, default=0.02)
    p.add_argument("--timestep", type=float, default=builder.DEFAULT_TIMESTEP_S)
    p.add_argument("--contact", choices=("mesh", "planar", "both"), default="both")
    p.add_argument("--no-prune", action="store_true", help="mesh contact: every pair in the broad phase")
    p.add_argument("--flank-points", type=int, default=None)
    p.add_argument("--gap-um", type=float, default=None, help="pruning gap threshold (default from the case)")
    p.add_argument("--threads", type=int, default=0, help="MuJoCo engine thread pool (mju_threadpool) workers")
    p.add_argument("--filter", choices=("pairs", "bits"), default="pairs",
                   help="mesh pruning by explicit pair slots (default) or by collision bits")
    args = p.parse_args()
    design = load_design(args.design)
    warm = 0.005
    case = builder.model_case(design).with_changes(ramp_time_s=warm, duration_s=warm + args.sim_time)
    models = ("mesh", "planar") if args.contact == "both" else (args.contact,)
    print(f"machine: {platform.node()} {platform.processor() or platform.machine()}, "
          f"python {platform.python_version()}, mujoco {mujoco.__version__}; "
          f"date {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    results = []
    for model in models:
        r = _time_one(design, case, args, model)
        results.append(r)
        print(f"design {design.name}, contact {model}, {r['ngeom']} geoms, timestep {args.timestep:g} s, "
              f"{r['steps']} steps, pruned: {r['pruned']}{r['filter']}")
        rest = ("planar kernel, measures and Python" if model == "planar" else "measures, filter and Python")
        print(f"  contacts now: {r['contacts']}; per step: {r['step_us']:.0f} us wall, {r['mj_step_us']:.0f} us in "
              f"MuJoCo's step (collision {r['collision_us']:.0f} us), {r['step_us'] - r['mj_step_us']:.0f} us {rest}")
        print(f"  real-time factor ({model}): {r['rtf']:.4f}")
    if len(results) == 2:
        print(f"speed ratio planar / mesh (same process): {results[0]['wall'] / results[1]['wall']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
