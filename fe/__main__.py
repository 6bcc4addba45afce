"""``python -m fe``: the FE-LTCA beside the analytic LTCA (the table or JSON that ``threering ltca --compliance fe``
prints too), and the validation table of docs/fe-validation.md.

    python -m fe ltca [--design PATH] [--torque T[,T...]] [--positions N] [--plane stress|strain]
                      [--flank-size M] [--out DIR] [--json] [--no-pair-law]
    python -m fe validate [--json]
    python -m fe sensitivity [--design PATH] [--positions N] [--json]
    python -m fe pairlaw [--design PATH] [--write | --check]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from reducer.errors import ThreeRingError
from reducer.units import parse_positive_list


def _torques(text: str) -> list[float]:
    try:
        return parse_positive_list(text, "N m")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m fe", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    lt = sub.add_parser("ltca", help="FE-LTCA beside the analytic LTCA over one mesh cycle")
    lt.add_argument("--design", type=Path, default=None, help="design file (default: the paper's design)")
    lt.add_argument("--torque", type=_torques, default=None, metavar="T[,T...]",
                    help="output torques in N m, shared by the plates (default 275,550,1100,1650)")
    lt.add_argument("--positions", type=int, default=16, help="mesh positions per cycle (default 16, 4..1024)")
    lt.add_argument("--plane", choices=("stress", "strain"), default="stress", help="2-D model (default stress)")
    lt.add_argument("--flank-size", type=float, default=None, metavar="M",
                    help="element size at tooth 0's flanks and tips, m (default 0.00016)")
    lt.add_argument("--out", type=Path, default=None, metavar="DIR", help="write fe_ltca.json and the figures")
    lt.add_argument("--json", action="store_true", help="print the report as JSON")
    lt.add_argument("--no-pair-law", action="store_true",
                    help="leave out the analytic LTCA with the FE pair law (its tables take 15-40 s the first time)")
    va = sub.add_parser("validate", help="the validation checks of docs/fe-validation.md")
    va.add_argument("--json", action="store_true")
    se = sub.add_parser("sensitivity",
                        help="the FE-LTCA with W's bore and the ring's rim at -20%% and +20%% (and the rim doubled)")
    se.add_argument("--design", type=Path, default=None, help="design file (default: the paper's design)")
    se.add_argument("--positions", type=int, default=4, help="mesh positions per cycle (default 4, 4..1024)")
    se.add_argument("--json", action="store_true")
    pl = sub.add_parser("pairlaw", help="the FE pair law's committed tables (models/fe_tables): compare or write")
    pl.add_argument("--design", type=Path, action="append", default=None,
                    help="design file (repeatable; default: both shipped designs)")
    act = pl.add_mutually_exclusive_group()
    act.add_argument("--write", action="store_true",
                     help="write the tables into models/fe_tables of this checkout (maintainers; commit them)")
    act.add_argument("--check", action="store_true",
                     help="exit 1 unless the committed tables are the FE's of today (within 1e-9)")
    return p


PACKAGED_TOLERANCE = 1e-9


def _pairlaw(args) -> int:
    from tqdm import tqdm

    from fe import pairlaw
    from reducer import fe_law_tables as ft
    from reducer.design import load_design, shipped_designs

    paths = args.design or shipped_designs()
    bad = 0
    for path in paths:
        design = load_design(path)
        key = ft.key_of(design, pairlaw.law_options())
        with tqdm(desc=f"FE tables {design.name}", unit="solve", file=sys.stderr, disable=None, leave=False) as bar:
            if args.write:
                print(f"{design.name}: written {pairlaw.write_packaged(design, progress=bar.update)}")
                continue
            if not ft.table_path(key).is_file():
                print(f"{design.name}: no committed table (key {key})")
                bad += 1
                continue
            diff = pairlaw.packaged_difference(design, progress=bar.update)
        ok = diff <= PACKAGED_TOLERANCE
        bad += not ok
        print(f"{design.name}: committed table {key}: largest difference from today's FE {diff:.3g} "
              f"({'ok' if ok else 'STALE: rerun with --write and commit'})")
    return 1 if (args.check and bad) else 0


def _sensitivity(args) -> int:
    from fe.ltca import support_sensitivity
    from reducer.design import load_design

    if isinstance(args.positions, bool) or not 4 <= args.positions <= 1024:
        raise ThreeRingError(f"--positions: {args.positions} is not allowed; must be an integer in 4..1024")
    design = load_design(args.design)
    rows = support_sensitivity(design, n_positions=args.positions)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"FE-LTCA of {design.name}, {args.positions} positions: support radius changed, relative to the design's")
    for r in rows:
        what = "bore" if r["body"] == "output_gear" else "rim"
        print(f"{r['body']:<12} {r['support_radius_m'] * 1e3:6.1f} mm ({what} x{r['factor']:g}) {r['torque_Nm']:6.0f} "
              f"N m: TE {r['loaded_te_mean_um']:7.3f} um ({r['loaded_te_mean_rel']:+.1%}), secant k "
              f"{r['k_secant_rel']:+.1%}, tangent k {r['k_tangent_rel']:+.1%}")
    return 0


def _ltca(args) -> int:
    from tqdm import tqdm

    from fe.body import BodyOptions
    from fe.ltca import COMPARISON_TORQUES_NM, compare_report, compare_table
    from fe.mesh import MeshOptions
    from reducer.design import load_design

    if isinstance(args.positions, bool) or not 4 <= args.positions <= 1024:
        raise ThreeRingError(f"--positions: {args.positions} is not allowed; must be an integer in 4..1024")
    mesh = MeshOptions() if args.flank_size is None else MeshOptions(flank_size_m=args.flank_size)
    opts = BodyOptions(mesh=mesh, plane=args.plane)
    out = None
    if args.out is not None:
        from reducer.io import OutputDir

        out = OutputDir(args.out, command="fe")
    design = load_design(args.design)
    torques = args.torque or list(COMPARISON_TORQUES_NM)
    # disable=None: the bars draw on a terminal only; redirected stderr (a log, CI) gets nothing from them
    with tqdm(desc=f"FE tables {design.name}", unit="solve", file=sys.stderr, disable=None, leave=False) as tables, \
            tqdm(total=args.positions, desc=f"FE-LTCA {design.name}", unit="position", file=sys.stderr,
                 disable=None) as bar:
        law = None
        if not args.no_pair_law:
            from fe import pairlaw
            from fe.ltca import fe_model

            law = pairlaw.pair_law(fe_model(design, options=opts, progress=tables.update))
        report = compare_report(design, torques, n_positions=args.positions, options=opts, progress=bar.update,
                                table_progress=tables.update, fe_law=law)
    if out is not None:
        from fe import plots

        plots.write_report(out, report)
    if args.json:
        print(json.dumps({k: v for k, v in report.items() if k != "cycle"}, indent=1))
        return 0
    print(compare_table(report))
    return 0


def _validate(args) -> int:
    from fe.validation import validation_table

    rows = validation_table()
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for r in rows:
        print(f"{r['check']:<58} {r['fe']:>12.5g} {r['reference']:>12.5g} {r['difference']:>+9.2%}  "
              f"(tolerance {r['tolerance']:.1%}) {r['unit']}")
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"ltca": _ltca, "validate": _validate, "sensitivity": _sensitivity,
                "pairlaw": _pairlaw}[args.command](args)
    except ThreeRingError as exc:
        print(f"python -m fe: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
