"""``threering compare``: run both solvers on one case, compare them with the statics, write the report.

Results are cached in ``OUT/cache/<solver>-<key>.nc`` (:func:`studies.cache.run_or_load`); the key hashes the design's
full content, the case, the suite version, the source of ``reducer/`` and of the solver's package, and the solver
options, so a rerun with the same inputs reuses them (``--no-cache`` recomputes). The default duration is short (ramp +
settle + :data:`comparison.metrics.DEFAULT_WINDOW_REVOLUTIONS` crank revolutions: enough whole revolutions for the order
analysis to measure its own floor between the crank orders) so that the whole comparison takes a minute or two;
``--full`` runs the case's own duration.

Which runs are judged and which are only shown is :data:`comparison.columns.COLUMNS` (today: the lumped solver
with the LTCA mesh and the support crank free, and MuJoCo with the involute contact, judged: both take their
tooth physics from the one tooth-pair model of ``reducer/``; the Table-2 lumped models and the convex-piece
contacts shown). ``--lumped-support-crank prescribed`` swaps the judged lumped column's support crank (the other
one shown as ``lumped_free``); ``--mbsim-contact mesh|planar`` judges that contact and shows the involute one.
``--csv`` adds every run's time histories as ``csv/<column>.csv`` to the report folder.

Exit status: 0 when the report was written, whatever the verdicts (the verdict table is printed: a failed
metric is a finding to read, not an error of the command); 1 with ``--strict`` when any verdict fails;
2 for errors (bad input, a diverged run).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

from cli.options import (
    add_case_options,
    add_compliance_option,
    add_contact_option,
    add_design_option,
    add_no_cache_option,
    add_out_option,
    add_settle_option,
    add_support_crank_option,
    resolve_case,
)
from comparison.columns import JUDGED_CONTACT
from comparison.solvers import SOLVERS, SUPPORT_CRANKS, short_duration

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "compare", help="cross-check the MuJoCo prototype against the lumped solver and the statics",
        description="Run the lumped solver and the MuJoCo virtual prototype on the same case (or reuse their "
        "cached results), compare them with the quasi-static reference and write report.html, report.md, "
        "metrics.json and the figures. Exit 0 when the report is written (verdicts are printed); "
        "--strict exits 1 when any verdict fails.",
    )
    add_design_option(p)
    add_case_options(p, default_case="vp360")
    p.add_argument("--full", action="store_true", help="run the case's full duration (default: a short run)")
    add_out_option(p, holds="report folder (default reports/CASE)")
    p.add_argument("--solvers", default=",".join(SOLVERS),
                   help="comma-separated solvers to run: lumped, mbsim (default both)")
    add_settle_option(p)
    add_support_crank_option(p, help="the lumped variant that is judged: free (13 DOF, the support crank turned by "
                             "the plates as in the mechanism, the statics and MuJoCo; default) or prescribed (the "
                             "paper's 12 DOF, both cranks driven); the other one is run too and shown as "
                             "lumped_<other>, judging nothing")
    p.add_argument("--no-show-other-lumped", action="store_true",
                   help="do not run the other lumped variant (no lumped_<other> column)")
    add_contact_option(p, "--mbsim-contact", default=None, marked=JUDGED_CONTACT,
                       what="the judged MuJoCo tooth contact (the others are shown beside it, judging nothing)")
    add_compliance_option(p, what="the lumped tooth-pair mesh, the involute contact and the tooth-pair statics")
    p.add_argument("--no-show-other-contact", action="store_true",
                   help="do not run MuJoCo with the other tooth contact (no mbsim_<other> column)")
    p.add_argument("--mbsim-timestep", type=float, default=None, metavar="S",
                   help="the judged MuJoCo column's timestep, s (default: its contact's, 2e-5 s for involute; 1e-5 "
                   "halves the involute contact's discretisation error of the mesh dynamics: "
                   "docs/mbsim-convergence.md)")
    add_no_cache_option(p, help="recompute even when cached results match")
    p.add_argument("--speed-unit", choices=("rpm", "deg/s"), default="rpm",
                   help="unit of the output-speed figure: rpm (r/min and rad/s^2, default) or deg/s (deg/s, deg/s^2)")
    p.add_argument("--csv", action="store_true",
                   help="also write every run's time histories as csv/<column>.csv in the report folder")
    p.add_argument("--strict", action="store_true", help="exit 1 when any metric fails its tolerance")
    p.set_defaults(func=run)


def verdict_table(result: dict, *, width: int = 100) -> str:
    """The console summary (at most ``width`` columns): per kind of metric, each judged metric with the judged
    columns, its reference (closed form or statics) and its verdict; the full table is in the report."""
    names = [s for s in result["sources"] if s != "statics"]
    lines = [result.get("verdict_line", result["verdict"])]
    key_w = min(max((len(k) for k in result["metrics"]), default=6), width - 14 * (len(names) + 1) - 18)
    for kind in result.get("kinds", {}):
        rows = [(k, m) for k, m in result["metrics"].items() if m["kind"] == kind and m["verdict"] != "info"]
        if not rows:
            continue
        ref = "closed form" if kind == "invariant" else "statics" if kind == "quasi_static" else ""
        lines.append("")
        lines.append(f"{kind.replace('_', '-') + ':':<{key_w}}" + "".join(f" {n[:13]:>13}" for n in names)
                     + f" {ref:>13}  verdict")
        for key, m in rows:
            refv = m["values"].get("closed_form", m["values"].get("statics")) if ref else None
            vals = "".join(f" {_num(m['values'].get(n)):>13}" for n in names)
            lines.append(f"{key[:key_w]:<{key_w}}{vals} {_num(refv):>13}  {m['verdict']}")
    return "\n".join(line[:width] for line in lines)


def _num(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.6g}"


def column_runs(names: list[str], args) -> list:
    """The runs of this comparison (:func:`comparison.columns.select` with the command's options)."""
    from comparison import columns

    runs = columns.select(
        names,
        option_overrides={"lumped": ("support_crank", args.lumped_support_crank, None),
                          **({"mbsim": ("contact_model", args.mbsim_contact, None)}
                             if args.mbsim_contact is not None else {})},
        show_others={"lumped": not args.no_show_other_lumped, "mbsim": not args.no_show_other_contact},
    )
    if getattr(args, "compliance_model", None) is not None:  # every tooth-pair column: the lumped ones, involute
        runs = [columns.with_option(r, "compliance_model", args.compliance_model, None)
                if r.solver == "lumped" or r.option_dict().get("contact_model") == "involute" else r for r in runs]
    if args.mbsim_timestep is None:
        return runs
    return [columns.with_option(r, "timestep", float(args.mbsim_timestep), None) if r.solver == "mbsim" and r.judged
            else r for r in runs]



def run(args: argparse.Namespace) -> int:
    from reducer.io import OutputDir

    design, case_name, case, settle, names, runs, out = _validate(args)
    with OutputDir(out, command="compare") as out_dir:
        from comparison.report import FIGURES

        for name in ("report.html", "report.md", "metrics.json", *(f"figures/{k}.png" for k in FIGURES)):
            out_dir.path(name)  # a foreign file of a report's name is refused now, not after the solvers ran
        if not args.no_cache:
            out_dir.owned_folder("cache")
        return _run(args, design, case_name, case, settle, names, runs, out_dir)


def _validate(args: argparse.Namespace):
    """Every option checked and the runs planned before any solver starts (options named as typed)."""
    from cli.options import check_number, require_sampling, require_steady_window
    from comparison import metrics
    from comparison.solvers import check_run_size
    from reducer.errors import DesignError, SolverError

    check_number("--settle", args.settle, "s", minimum=0)
    check_number("--mbsim-timestep", args.mbsim_timestep, "s", minimum=1e-8, maximum=1e-3)
    names = [s.strip() for s in args.solvers.split(",") if s.strip()]
    if not names or len(names) > 2 or len(set(names)) < len(names) or any(n not in SOLVERS for n in names):
        raise DesignError(f"--solvers {args.solvers}: not allowed; one or two of {', '.join(SOLVERS)}, "
                          "comma-separated")
    settle = metrics.DEFAULT_SETTLE_S if args.settle is None else args.settle

    def checks(design, case):
        # the lumped solver records at 20 kHz (lumped.solve.DEFAULT_SAMPLE_RATE_HZ), MuJoCo at 25 kHz
        # (1 / mbsim.run.DEFAULT_RECORD_INTERVAL_S): the lower rate bounds the speed
        require_sampling(args, design, case, rate_hz=20_000.0, what="the solvers' output")
        for name in names:
            check_run_size(name, case, what=f"the {name} run of {case.duration_s:.4g} s simulated")
        if "mbsim" in names and args.mbsim_timestep is not None:  # the run's own check, before any solver runs
            from mbsim import contacts
            from mbsim.run import check_timestep

            cls = contacts.get(args.mbsim_contact or JUDGED_CONTACT)
            try:
                check_timestep(design, args.mbsim_timestep, mesh_stiffness_N_per_m=cls.stiffness_bound(design, case))
            except SolverError as exc:
                raise DesignError(f"--mbsim-timestep {args.mbsim_timestep:g}: {exc}") from None

    design, case_name, case = resolve_case(args, steady_start=lambda c: c.ramp_time_s + settle,
                                           what="the comparison (ramp + --settle)", checks=checks)
    if args.duration is None and not args.full:
        case = case.with_changes(duration_s=min(case.duration_s, short_duration(
            case, settle_s=settle, revolutions=metrics.DEFAULT_WINDOW_REVOLUTIONS)))
    require_steady_window(args, design, case, case_name, start_s=case.ramp_time_s + settle,
                          what="the comparison (ramp + --settle)")
    out = args.out or Path("reports") / case_name
    checks(design, case)  # again for the short run's duration
    column_runs(names, args)  # the run plan (a bad contact or crank option refuses here, before any solver)
    return design, case_name, case, settle, names, None, out


def _run(args, design, case_name, case, settle, names, runs, out_dir) -> int:
    from comparison import metrics, report
    from comparison.statics import solve_statics
    from studies.cache import run_or_load

    cache_dir = None if args.no_cache else out_dir.owned_folder("cache")
    judged_crank = args.lumped_support_crank
    results, shown = {}, {}
    for spec in column_runs(names, args):
        column, name, options = spec.column, spec.solver, spec.option_dict()
        label = column + (f" (support crank {options.get('support_crank')})" if column == "lumped" else "")
        print(f"threering compare: running {label} ({case.duration_s:.4g} s simulated) ...", file=sys.stderr)
        ds, cached = run_or_load(name, design, case, case_name, cache_dir=cache_dir, progress=True,
                                 options=options)
        if cached:
            print(f"threering compare: {column}: reused cached result", file=sys.stderr)
        (results if spec.judged else shown)[column] = ds
    other_crank = next(v for v in SUPPORT_CRANKS if v != judged_crank)
    # the reference takes the judged lumped column's mesh (the tooth pairs for ltca, else a spring: statics_mesh_of)
    from comparison import columns
    from comparison.statics import statics_mesh_of

    lumped_options = columns.judged_spec("lumped").option_dict()
    if getattr(args, "compliance_model", None) is not None:
        lumped_options["compliance_model"] = args.compliance_model
    mesh = statics_mesh_of(design, case, lumped_options)
    statics = solve_statics(design, case, **mesh)
    held = solve_statics(design, case, support_crank="fixed", **mesh)
    ds_list = list(results.values())
    comparison = metrics.compare(ds_list[0], ds_list[1] if len(ds_list) > 1 else None, statics, design=design,
                                 settle_s=settle, names=tuple(results), shown_statics={"statics_held": held},
                                 shown_results=shown)
    shows_lumped = any(k.startswith("lumped_") for k in shown)
    extra = {
        "lumped_support_crank": ({"judged": judged_crank, **({"shown": other_crank} if shows_lumped else {})}
                                 if "lumped" in names else None),
        "solver_wall_time_s": {k: float(v.attrs.get("wall_time_s", float("nan")))
                               for k, v in {**results, **shown}.items()},
        "short_run": bool(args.duration is None and not args.full),
        "mbsim_contact": (args.mbsim_contact or JUDGED_CONTACT) if "mbsim" in names else None,
        "mbsim_timestep_s": (float(results["mbsim"].attrs.get("timestep_s", float("nan"))) if "mbsim" in results
                             else None),
        "lumped_stiffness_model": (results["lumped"].attrs.get("lumped_stiffness_model") if "lumped" in results
                                   else None),
    }
    html = report.write_report(out_dir, results=results, design=design, case=case, case_name=case_name,
                               statics=statics, comparison=comparison, extra_meta=extra, shown=shown,
                               csv=args.csv, speed_unit=args.speed_unit)
    print(verdict_table(comparison))
    print(f"report: {html.resolve()}")
    failed = metrics.failed(comparison)
    print(f"verdict: {comparison['verdict']}" + (f" ({len(failed)} failed; see the report)" if failed else ""))
    if args.strict and comparison["verdict"] == "fail":
        return 1
    return 0
