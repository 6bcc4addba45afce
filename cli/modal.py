"""``threering modal``: natural frequencies and modes of the linearised lumped model beside Table 1."""

from __future__ import annotations

import argparse
import json

from cli.options import add_design_option, add_json_option, add_out_option, print_json


def register(subparsers) -> None:
    from lumped.variants import VARIANTS  # plain data: the parser imports no solver

    p = subparsers.add_parser(
        "modal", help="modal analysis of the 12-DOF model (Eq. 15-16) beside Table 1 (13 DOF: --support-crank free)",
        description="Linearised modal analysis of the lumped model; prints the undamped frequencies beside the "
        "paper's Table 1 (characteristic equation, FE, test) with differences in percent, and each mode's damping "
        "ratio from the damped (state-space) roots with the design's damping: an overdamped mode (zeta > 1) does "
        "not ring, its undamped frequency is no resonance. --variant light_bearing_damping shows the resonant "
        "system (docs/lumped-model.md, 'Damping').",
    )
    add_design_option(p)
    add_json_option(p, what="frequencies_hz, modes, damping_ratios, overdamped and damped_frequencies_hz")
    add_out_option(p, holds="write modal.json and mode_shapes.png into this folder")
    p.add_argument("--variant", default="design", choices=tuple(VARIANTS),
                   help="reading of Table 2 (default: the design as written); see docs/lumped-model.md")
    p.add_argument("--support-crank", choices=("prescribed", "free"), default="prescribed",
                   help="prescribed: both cranks driven, the paper's 12 DOF (default); free: the support crank "
                   "turned by the plates (Table 3), 13 DOF")
    p.set_defaults(func=run)


_LABELS = {"characteristic_equation": "T1 char.eq.", "finite_element": "T1 FE", "experiment": "T1 test"}


def table(result, paper: dict[str, tuple[float, ...]]) -> str:
    """Text table: distinct frequencies (class, multiplicity, damping ratio, OVER for an overdamped mode)
    beside Table 1's orders, differences in %."""
    distinct = result.distinct()
    cols = list(paper)
    head = f"{'order':>5} {'ours [Hz]':>10} {'class':<15}{'mult':>4} {'zeta':>7} {'':<4}" + "".join(
        f" {_LABELS.get(c, c):>12} {'diff':>7}" for c in cols)
    rows = [head]
    n = max(len(distinct), max(len(v) for v in paper.values()))
    for k in range(n):
        ours = distinct[k] if k < len(distinct) else None
        flag = "OVER" if ours and ours["overdamped"] else ""
        line = f"{k + 1:>5} " + (f"{ours['frequency_hz']:>10.1f} {ours['class']:<15}{ours['multiplicity']:>4}"
                                 f" {ours['damping_ratio']:>7.3g} {flag:<4}"
                                 if ours else f"{'':>10} {'':<15}{'':>4} {'':>7} {'':<4}")
        for c in cols:
            vals = paper[c]
            if k < len(vals):
                diff = f"{(ours['frequency_hz'] - vals[k]) / vals[k] * 100:+.1f}%" if ours else ""
                line += f" {vals[k]:>12.2f} {diff:>7}"
        rows.append(line)
    return "\n".join(rows)


def run(args: argparse.Namespace) -> int:
    from lumped import modal
    from reducer.design import load_design
    from reducer.io import OutputDir

    out = OutputDir(args.out, command="modal") if args.out is not None else None  # checked before the analysis
    design = load_design(args.design)
    result = modal.modal_analysis(design, variant=args.variant, support_crank=args.support_crank)
    data = result.as_dict()
    summary = {k: data[k] for k in ("variant", "frequencies_hz", "modes", "distinct", "damping_ratios", "overdamped",
                                    "damped_frequencies_hz", "dof_names")}
    summary["design"] = design.name
    summary["support_crank"] = args.support_crank
    if out is not None:
        from lumped import plots
        from reducer.gears import InternalPair

        with out:
            with out.transaction():
                out.write_text("modal.json", json.dumps({**data, "design": design.name,
                                                         "support_crank": args.support_crank}, indent=2) + "\n")
                pair = InternalPair.from_design(design)
                scale = [1.0, 1.0, pair.base_radius1] + [1.0, 1.0, pair.base_radius2] * design.layout.n_plates
                scale += [pair.centre_distance] * (args.support_crank == "free")  # phi_s times the eccentricity
                fig = plots.plot_mode_shapes(
                    {"frequencies_hz": list(result.frequencies_hz), "shapes": result.shapes, "length_scale": scale,
                     "dof_names": list(result.dof_names), "classes": list(result.classes)})
                out.save("mode_shapes.png", lambda p: plots.save_figure(fig, p))
    if args.json:
        print_json(summary)
        return 0
    dofs = "13 DOF, free support crank" if args.support_crank == "free" else "12 DOF, both cranks prescribed"
    print(f"modal analysis of {design.name} ({dofs}; variant {args.variant}: {modal.VARIANTS[args.variant][0]})")
    print(f"all {len(result.frequencies_hz)} [Hz]: " + ", ".join(f"{f:.1f}" for f in result.frequencies_hz))
    print("\ndistinct frequencies beside Table 1 of the paper (its first five orders, for the paper's design):")
    print(table(result, modal.PAPER_TABLE1_HZ))
    n_over = sum(result.overdamped)
    ringing = sorted({round(float(f)) for f, o in zip(result.damped_frequencies_hz, result.overdamped, strict=True)
                      if not o})
    print(f"\ndamping (state-space roots with the design's bearing and mesh damping): {n_over} of "
          f"{len(result.overdamped)} modes overdamped\n  (OVER: zeta > 1, no resonance at that frequency)"
          + (f"; the others ring at {', '.join(map(str, ringing))} Hz (damped)" if ringing else ""))
    if n_over and args.variant == "design":
        print("  --variant light_bearing_damping (bearing damping / 100) shows the resonant system; "
              "docs/lumped-model.md, 'Damping'.")
    if args.variant == "design":
        print("\nNote: Table 2 as printed gives a first mode far above Table 1's 530 Hz; see docs/lumped-model.md "
              "and --variant for the readings explored.")
    return 0
