"""``threering montecarlo``: a tolerance study. Design fields are drawn from distributions, one short run per sample.

Every ``--vary FIELD=DIST`` names a real-valued design-file field (dotted as in the TOML) and a distribution of its
*deviation* from the nominal value, in the field's units; ``--samples`` sets of values are drawn from one generator
seeded with ``--seed`` before anything runs, every sample's design is built and checked by the normal loader (a bad
field, distribution or drawn value stops the command with one line, exit 2, before any work), and each sample runs the
solver (lumped by default) on the short run of ``compare`` at the case's (or --rpm / --torque) point, through
:func:`studies.orchestrate.run_tasks` on the Dask layer. The nominal design runs once beside them. Writes
``OUT/montecarlo.csv``, ``OUT/montecarlo.nc``, ``OUT/percentiles.csv``, ``OUT/montecarlo.json`` and two figures; logic
in :mod:`studies.montecarlo`; docs/montecarlo.md.

``--compliance-model`` goes to every run with tooth pairs (the LTCA mesh, the involute contact) and into its key only
when given; under ``fe`` (given or the default) a varied field of the FE pair law is refused with the other checks
(:mod:`studies.compliance`: no FE table is committed for a varied tooth geometry).

Every check is made before any run (the steady window by a dry run, the seed, ``--samples`` against the client's
memory estimate, ``--workers`` against the cores and memory). Each finished run is journaled in ``OUT/resume/`` as it
finishes (:class:`studies.montecarlo.Journal`); the same command run again after a stop resumes from it. The files
are staged and moved into place together (:meth:`reducer.io.OutputDir.transaction`). docs/reliability.md.

Exit status: 0 when the files are written; 2 for bad input, a failing sample (named), or a study that cannot
progress (no worker, scheduler gone: one line naming the cause and the runs kept; no table is written); 130 / 143
when interrupted by Ctrl-C / SIGTERM (the runs kept are named too).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from cli.options import (
    STUDY_COMPLIANCE_NOTE,
    add_case_option,
    add_compliance_option,
    add_design_option,
    add_duration_option,
    add_json_option,
    add_no_cache_option,
    add_operating_point_options,
    add_out_option,
    add_settle_option,
    print_json,
)
from mbsim.contacts import registry as contacts
from studies import distributed


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "montecarlo", help="Monte Carlo tolerance study: design fields drawn from distributions, one run per sample",
        description="Draw --samples values of each --vary FIELD=DIST (a deviation ADDED to the field's nominal "
        "value, in the field's units: normal(MEAN, SD) or uniform(LOW, HIGH), e.g. "
        "planetary_bearing.radial_clearance=uniform(0 um, 10 um), layout.bearing_offset=normal(0, 20 um)) from "
        "one generator seeded with --seed, run each sample's design (short run: ramp + settle + one crank "
        "revolution) and write OUT/montecarlo.csv, .nc, .json, percentiles.csv and figures of the plate "
        "load-sharing factor, the mesh-band amplitude and the bearing loads. Finished runs are kept in OUT/resume "
        "as they finish: after an interrupt or a lost worker/scheduler the same command resumes from them. See "
        "docs/montecarlo.md and docs/reliability.md.",
    )
    add_design_option(p)
    add_case_option(p, default_case="vp360")
    add_operating_point_options(p)
    p.add_argument("--samples", type=int, required=True, metavar="N", help="number of samples, >= 1")
    p.add_argument("--seed", type=int, required=True, metavar="S", help="seed of the one random generator, >= 0 "
                   "(the same seed gives the same table, whatever the workers)")
    p.add_argument("--vary", action="append", required=True, metavar="FIELD=DIST",
                   help="a design field, dotted as in the TOML (cases.NAME.KEY for a case, KEY[i] for a list "
                   "element), and the distribution of its deviation from the nominal value in the field's units: "
                   "normal(MEAN, SD) or uniform(LOW, HIGH); a bare number takes the other argument's unit; "
                   "iso1328(grade=1..11) draws per-tooth pitch deviations for tooth_errors.output_pitch_deviations "
                   "or tooth_errors.plate_pitch_deviations (read by the lumped solver with "
                   "--lumped-stiffness-model ltca). Repeat for several fields (they are drawn in the order given)")
    p.add_argument("--solvers", choices=("lumped", "mbsim"), default="lumped",
                   help="the solver of every sample: lumped (default; support crank free) or mbsim (MuJoCo with "
                   f"vp's default contact, {contacts.DEFAULT}; a calibrated contact would be calibrated once per "
                   "distinct geometry/bearings/mesh stiffness unless committed or cached)")
    from reducer.design import MESH_STIFFNESS_MODELS

    p.add_argument("--lumped-stiffness-model", choices=MESH_STIFFNESS_MODELS, default=None,
                   help="mesh stiffness model of the lumped solver instead of the design's mesh.stiffness_model; "
                   "ltca (the loaded tooth contact analysis) is the one that reads [tooth_errors], so pitch errors "
                   "move the statistics only with it")
    add_compliance_option(
        p, what="every run of the study with tooth pairs (the lumped solver with --lumped-stiffness-model ltca or "
        "ltca_linear, or a design whose mesh.stiffness_model is one of them; MuJoCo's involute contact)",
        note=STUDY_COMPLIANCE_NOTE + "; under fe a --vary of a field the FE pair law depends on (either gear's tooth "
        "geometry, face width or body radius, E, nu) is refused before any run: the law's tables are computed per "
        "tooth geometry and none is committed for a varied one (docs/montecarlo.md)")
    add_duration_option(p, help="simulated time of every sample, s (default: ramp + settle + 1.05 crank "
                        "revolutions)")
    add_settle_option(p)
    distributed.add_options(p)
    add_no_cache_option(p, help="keep no results in OUT/cache (each is a few MB: use this for large studies)")
    add_out_option(p, required=True, holds="output folder (montecarlo.csv, .nc, .json, percentiles.csv, the "
                   "figures, cache/)")
    add_json_option(p)
    p.set_defaults(func=run)


def _check_int(option: str, value, low: int) -> None:
    from reducer.errors import DesignError

    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise DesignError(f"{option}: {value!r} is not allowed; an integer >= {low}")


def run(args: argparse.Namespace) -> int:
    import tomllib

    from cli.options import check_settle, check_study_duration, resolve_case
    from reducer.errors import DesignError
    from studies import montecarlo as M
    from studies import sweep as S
    from studies.montecarlo import check_study_size, require_crank_revolution

    # everything is checked before anything runs
    _check_int("--samples", args.samples, 1)
    _check_int("--seed", args.seed, 0)
    spec = distributed.resolve(args.workers, args.scheduler)
    if args.lumped_stiffness_model is not None and args.solvers != "lumped":
        raise DesignError(f"--lumped-stiffness-model: {args.lumped_stiffness_model!r} is not allowed with "
                          f"--solvers {args.solvers}; it sets the lumped solver's mesh stiffness model")
    settle = check_settle(args)
    check_study_duration(args)
    check_study_size(args.samples, len(args.vary))
    design, case_name, base = resolve_case(argparse.Namespace(design=args.design, case=args.case, rpm=args.rpm,
                                                              torque=args.torque, duration=args.duration))
    with open(design.path, "rb") as fh:
        data = tomllib.load(fh)
    varies = M.parse_vary(args.vary, design)
    options = S.solver_options(args.solvers)
    if args.lumped_stiffness_model is not None:
        options["stiffness_model"] = args.lumped_stiffness_model
    from studies import compliance

    # a sample whose varied field the FE pair law depends on has no committed table: refused now, not at sample 0
    compliance_model = compliance.check_study(design, [(args.solvers, options)], args.compliance_model,
                                              varied=[(v.field.name, v.field.path) for v in varies])
    options = compliance.run_options(args.solvers, options, design, args.compliance_model)
    nominal_case = design.case(case_name)
    overrides = {k: getattr(base, k) for k in ("input_speed_rad_per_s", "load_torque_N_m", "duration_s",
                                               "ramp_time_s") if getattr(base, k) != getattr(nominal_case, k)}

    def case_of(d):
        c = d.case(case_name).with_changes(**overrides)
        pt = S.Point(c.input_speed_rad_per_s, c.load_torque_N_m, c.input_speed_rad_per_s * 60 / (2 * math.pi))
        return S.point_case(c, pt, settle_s=settle, duration_s=args.duration)

    require_crank_revolution(args, case_of(design), settle)  # a dry run of the window: before the nominal run
    values = M.draw(varies, args.samples, args.seed)
    model_check = None
    if args.solvers == "mbsim":
        # what the generated MuJoCo model cannot represent (a bearing clearance: its bushings are linear), for every
        # sample before any run, not at the first sample after the nominal run
        from mbsim.builder import check_design_for_model as model_check

        model_check(design)

    def sample(j: int):
        """Sample ``j``'s (design, case), built and checked by the loader (a bad drawn value named) and, for MuJoCo,
        by the model's own check."""
        drawn = {v.field: values[k][j] for k, v in enumerate(varies)}
        try:
            d = M.sample_design(data, drawn)
            if model_check is not None:
                model_check(d)
            return d, case_of(d)
        except DesignError as exc:
            told = ", ".join(f"{f.name} = {M.table_value(f, x):.6g}" + (" (F_p)" if f.whole_list else "")
                             for f, x in drawn.items())
            raise DesignError(f"sample {j} ({told}): {exc}") from None

    for j in range(args.samples):  # every sample checked before any work; none kept (memory: one at a time)
        sample(j)
    from reducer.io import OutputDir

    out = Path(args.out)
    out_dir = OutputDir(out, command="montecarlo")  # checked now, before any sample runs
    with out_dir:
        for name in M.output_names():
            out_dir.path(name)  # a foreign file of an output's name is refused before the study, not after
        cache_dir = None if args.no_cache else out_dir.owned_folder("cache")
        return _study(args, M, design, case_name, case_of, sample, options, settle, spec, varies, values, out,
                      out_dir, cache_dir, compliance_model)


def _study(args, M, design, case_name, case_of, sample, options, settle, spec, varies, values, out, out_dir,
           cache_dir, compliance_model) -> int:
    from tqdm import tqdm

    from reducer.errors import ThreeRingError
    from studies import orchestrate

    runs = ((args.solvers, tuple(sorted(options.items()))),)
    nominal_task = M.SampleTask(index=-1, design=design, case_name=case_name, case=case_of(design), runs=runs,
                                settle_s=settle)
    journal = M.Journal.open(out_dir, M.study_key(design, nominal_task, varies, samples=args.samples,
                                                  seed=args.seed))
    kept = journal.done()  # sample index (-1: the nominal run) -> SampleResult of an earlier, stopped run
    todo = [j for j in range(-1, args.samples) if j not in kept]
    t0 = time.perf_counter()
    print(f"threering montecarlo: {args.samples} sample(s) + the nominal run, {args.solvers}, on a "
          f"{spec.describe()}, output in {out}"
          + (f"; resuming: {len(kept)} run(s) kept from a stopped study" if kept else ""), file=sys.stderr)

    def task(j: int):
        if j < 0:
            return nominal_task
        d, c = sample(j)
        return M.SampleTask(index=j, design=d, case_name=case_name, case=c, runs=runs, settle_s=settle)

    def stopped(reason: str, code: int) -> int:
        n = len(journal.done())
        print(f"threering montecarlo: {reason}; {n} of {args.samples + 1} run(s) kept in "
              f"{journal.path}: rerun the same command to resume (no table written)", file=sys.stderr)
        return code

    try:
        with distributed.interruptible(), distributed.open_client(spec) as client:
            workers = distributed.wait_for_workers(client, spec)
            started = time.perf_counter() - t0
            chunk = max(8, 4 * workers)  # tasks in flight at once: the client's memory does not grow with --samples
            with tqdm(total=args.samples + 1, initial=len(kept), unit="sample", desc="montecarlo",
                      file=sys.stderr) as bar:
                def done(result) -> None:
                    journal.append(result)  # on disk as it finishes: a stopped study keeps it
                    bar.update(1)

                for k in range(0, len(todo), chunk):
                    orchestrate.run_tasks([task(j) for j in todo[k:k + chunk]], M.run_sample, client=client,
                                          cache_dir=cache_dir, on_done=done)
            tasks_wall = time.perf_counter() - t0 - started
    except distributed.Interrupted as exc:
        return stopped(f"interrupted by {exc}: tasks cancelled, cluster closed", exc.exit_code)
    except distributed.StudyStalled as exc:
        return stopped(str(exc), 2)
    except ThreeRingError as exc:  # a failing sample: one line (by cli.main) saying what is kept
        n = len(journal.done())
        raise type(exc)(f"{exc}; {n} of {args.samples + 1} run(s) kept in {journal.path}") from None
    finally:
        journal.close()
    wall = time.perf_counter() - t0
    results = journal.done()
    nominal, samples = results[-1], [results[j] for j in range(args.samples)]
    columns, rows = M.study_table(design, varies, values, samples, bearings=nominal.bearings)
    pct = M.percentiles(rows, [c for c, _ in columns if c != "sample"])
    cached = sum(1 for r in results.values() if r.from_cache)
    doc = M.study_document(design, case_name, nominal_task.case, varies, options, solver=args.solvers,
                           samples=args.samples, seed=args.seed, spec=spec, workers=workers, wall=wall, pct=pct,
                           nominal=nominal.stats, columns=columns, cached=cached, computed=len(results) - cached)
    doc["compliance_model"] = compliance_model  # the tooth pairs' (given or the default); None: the runs have none
    doc["runs_resumed"] = len(kept)  # finished by an earlier, stopped run of this study (its journal)
    doc["cluster_start_s"] = started  # a local cluster's start (or the connection to a scheduler)
    doc["tasks_wall_s"] = tasks_wall  # from the first submission to the last result
    doc["solver_wall_time_s_sum"] = float(sum(r.solver_wall_time_s for r in results.values() if not r.from_cache
                                              and math.isfinite(r.solver_wall_time_s)))
    arrays = M.drawn_lists(varies, values)
    paths = M.write_outputs(out_dir, rows, columns, doc=doc, varies=varies, nominal=nominal.stats,
                            bearings=nominal.bearings, arrays=arrays)
    journal.remove()  # the table is in place: the journal of this study is done
    doc["files"] = {k: str(v) for k, v in paths.items()}
    if args.json:
        print_json({k: v for k, v in doc.items() if k not in ("columns", "percentiles")})
    else:
        ls = pct["load_sharing_max"]
        print(f"{args.samples} sample(s), seed {args.seed}: load-sharing factor max p50 {ls['p50']:.5f}, p95 "
              f"{ls['p95']:.5f}, p99 {ls['p99']:.5f} (nominal {nominal.stats['load_sharing_max']:.5f}); "
              f"{cached} run(s) from the cache, {len(results) - cached} computed, {workers} worker(s), "
              f"{wall:.1f} s wall")
        print(f"table: {paths['montecarlo.csv'].resolve()}")
    return 0
