"""``threering ltca``: loaded tooth contact analysis of the internal pair (reducer.ltca), figures and JSON; with
``--compliance fe`` the FE-LTCA (fe.ltca, the reference) beside it."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from cli.options import add_design_option, add_json_option, add_out_option, print_json
from reducer.errors import ThreeRingError
from reducer.units import parse_positive_list


class LTCAOptionError(ThreeRingError):
    """A bad ``threering ltca`` option."""


def _torques(text: str) -> list[float]:
    try:
        return parse_positive_list(text, "N m")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "ltca", allow_abbrev=False,
        help="loaded tooth contact analysis: pairs in contact, loaded TE, mesh stiffness over a mesh cycle",
        description="Quasi-static loaded tooth contact analysis of W with one ring plate (exact involute gaps, "
        "potential-energy tooth compliance with Sainsot's fillet foundation): per output torque, the pairs in "
        "contact, load share, loaded transmission error and secant/tangent mesh stiffness over one mesh cycle. "
        "The torque is shared equally by the plates. See docs/ltca.md.",
    )
    add_design_option(p)
    p.add_argument("--torque", type=_torques, default=None, metavar="T[,T...]",
                   help="output torque(s) in N m (default: the design's vp360 load, else its first case's; with "
                   "--compliance fe 275,550,1100,1650)")
    p.add_argument("--positions", type=int, default=None,
                   help="mesh positions per cycle (default 64, 8..4096; with --compliance fe 16, 4..1024)")
    p.add_argument("--compliance", choices=COMPLIANCE_CHOICES, default="potential_energy",
                   help="potential_energy (default): the analytic LTCA with the potential-energy tooth-pair model; "
                   "fe: the finite-element contact analysis of the pair (fe/, the reference: docs/fe-validation.md) "
                   "beside the analytic LTCA and the analytic LTCA with the FE-informed pair law "
                   "(compliance_model 'fe'); default torques then 275,550,1100,1650; needs the optional extra [fe] "
                   "(scikit-fem, gmsh); its tables take 5-60 s per design the first time, then come from the cache")
    fe = p.add_argument_group("with --compliance fe")
    fe.add_argument("--plane", choices=("stress", "strain"), default="stress",
                    help="the FE's 2-D model (default stress: the faces are free; docs/fe-validation.md)")
    fe.add_argument("--flank-size", type=float, default=None, metavar="M",
                    help="FE element size at tooth 0's flanks and tips in m (default 0.00016, converged within 0.1%%; "
                    "2e-6..1e-3)")
    fe.add_argument("--no-pair-law", action="store_true",
                    help="leave out the analytic LTCA with the FE-informed pair law (its tables: 5-40 s the first "
                    "time)")
    add_out_option(p, holds="write ltca.json and figures (load share, loaded TE, stiffness against load) in DIR; with "
                   "--compliance fe: fe_ltca.json and fe_load_share.png, fe_loaded_te.png, fe_stiffness_vs_load.png")
    add_json_option(p, what="the summary (one object per torque; with --compliance fe the comparison report)")
    p.set_defaults(func=run)


COMPLIANCE_CHOICES = ("potential_energy", "fe")
FE_FILES = ("fe_ltca.json", "fe_load_share.png", "fe_loaded_te.png", "fe_stiffness_vs_load.png")


def summarise(design, torques, *, n_positions: int = 64) -> dict:
    """The JSON summary (see ``--help``) of the LTCA of ``design`` at output torques ``torques`` (N m)."""
    import numpy as np

    from lumped.stiffness import pair_stiffness
    from reducer import ltca
    from reducer.compliance import iso6336_single_stiffness
    from reducer.gears import InternalPair

    n = design.layout.n_plates
    model = ltca.design_model(design)
    t0 = time.perf_counter()
    cyc = ltca.mesh_cycle(model, [t / n for t in torques], n_positions=n_positions)
    wall = time.perf_counter() - t0
    pair = InternalPair.from_design(design)
    single = ltca.single_pair_stiffness(model)
    mid = 0.5 * (pair.contact_at_tip1 + pair.contact_at_tip2)  # the same point, from N1 along the line
    iso = iso6336_single_stiffness(design)
    rows = []
    for b, torque in enumerate(torques):
        kt, ks = cyc.k_tangent[:, b], cyc.k_secant[:, b]
        rows.append({
            "torque_Nm": torque,
            "torque_per_plate_Nm": torque / n,
            "pairs_in_contact_min": int(cyc.pairs[:, b].min()),
            "pairs_in_contact_max": int(cyc.pairs[:, b].max()),
            "loaded_te_pp_um": float(np.ptp(cyc.te[:, b]) * 1e6),
            "loaded_te_mean_um": float(cyc.te[:, b].mean() * 1e6),
            "mesh_stiffness_secant_N_per_m": float(ks.mean()),
            "mesh_stiffness_tangent_N_per_m": float(kt.mean()),
            "stiffness_variation_pp_fraction": float(np.ptp(kt) / kt.mean()),
            "single_pair_stiffness_N_per_m": single,
            "load_share_max": float(np.nanmax(cyc.share_max[:, b])),
        })
    return {
        "design": design.name,
        "positions": n_positions,
        "plates": n,
        "wall_time_s": wall,
        "no_load_te_pp_um": float(np.ptp(cyc.te0) * 1e6),
        "single_pair": {
            "ltca_mid_path_N_per_m": single,
            "iso6336_method_b_N_per_m": iso["single_stiffness_N_per_m"],
            "iso6336_c_prime_N_per_mm_um": iso["c_prime_N_per_mm_um"],
            "ishikawa_lumped_N_per_m": float(pair_stiffness(design, np.array([mid]))[0]),
        },
        "table2_mean_stiffness_N_per_m": design.mesh.mean_stiffness_N_per_m,
        "torques": rows,
    }


def _default_torque(design) -> float:
    case = design.cases.get("vp360") or next(iter(design.cases.values()))
    return case.load_torque_N_m


FIGURES = ("load_share.png", "loaded_te.png", "stiffness_vs_load.png")


def _figures(design, torques, out, n_positions: int) -> None:
    """The three figures into ``out`` (a :class:`reducer.io.OutputDir`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from reducer import ltca
    from reducer.tooth_contact import KIND_NAMES

    n = design.layout.n_plates
    model = ltca.design_model(design)

    def save(fig, name):
        out.save(name, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
        plt.close(fig)

    # load share of each pair against its position through the mesh zone, at the largest torque asked
    t_show = max(torques)
    pts = ltca.load_share_points(model, t_show / n, n_positions=n_positions)
    fig, ax = plt.subplots(figsize=(8.5, 4.2))
    markers = ("o", "s", "^", "D")
    for pair in np.unique(pts["pair"]):
        for kind in np.unique(pts["kind"]):
            sel = (pts["pair"] == pair) & (pts["kind"] == kind)
            if sel.any():
                order = np.argsort(pts["position_pitch"][sel])
                ax.plot(pts["position_pitch"][sel][order], pts["share"][sel][order], marker=markers[kind % 4],
                        ms=3, lw=1, label=f"pair {pair:+d}, {KIND_NAMES[kind]}")
    ax.set_xlabel("W tooth's angle from the centre line's pitch-point side [angular pitches of W]")
    ax.set_ylabel("share of the plate's torque")
    ax.set_title(f"{design.name}: load share per tooth pair, {t_show:g} N m ({t_show / n:.1f} N m per plate)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save(fig, "load_share.png")
    # loaded TE against mesh phase at several loads
    loads = sorted(set(torques) | {t_show / 2, t_show * 1.5})
    cyc = ltca.mesh_cycle(model, [t / n for t in loads], n_positions=n_positions)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8.5, 6), sharex=True)
    ph = np.degrees(cyc.phase)
    for b, t in enumerate(loads):
        a1.plot(ph, cyc.te[:, b] * 1e6, label=f"{t:g} N m")
        a2.plot(ph, cyc.k_tangent[:, b], label=f"tangent, {t:g} N m")
    a1.plot(ph, cyc.te0 * 1e6, "k--", lw=1, label="no load (first contact)")
    a1.set_ylabel("loaded TE [um along the line of action]")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.set_ylabel("mesh stiffness [N/m]")
    a2.set_xlabel("mesh phase [deg]")
    a2.grid(alpha=0.3)
    a2.legend(fontsize=8)
    fig.suptitle(f"{design.name}: loaded transmission error and mesh stiffness over one mesh cycle")
    fig.tight_layout()
    save(fig, "loaded_te.png")
    # mesh stiffness and pairs against load
    sweep = np.linspace(0.1, 2.0, 12) * t_show
    cyc = ltca.mesh_cycle(model, sweep / n, n_positions=max(16, n_positions // 2))
    fig, a1 = plt.subplots(figsize=(8.5, 4.2))
    a1.plot(sweep, cyc.k_secant.mean(0), "o-", label="secant (mean over the cycle)")
    a1.plot(sweep, cyc.k_tangent.mean(0), "s-", label="tangent (mean over the cycle)")
    a1.axhline(design.mesh.mean_stiffness_N_per_m, color="k", ls="--", lw=1, label="Table 2 k_m")
    a1.set_xlabel("output torque [N m]")
    a1.set_ylabel("mesh stiffness per plate [N/m]")
    a2 = a1.twinx()
    a2.plot(sweep, cyc.pairs.mean(0), "^:", color="tab:green", label="pairs in contact (mean)")
    a2.set_ylabel("pairs in contact")
    h1, l1 = a1.get_legend_handles_labels()
    h2, l2 = a2.get_legend_handles_labels()
    a1.legend(h1 + h2, l1 + l2, fontsize=8, loc="lower right")
    a1.grid(alpha=0.3)
    a1.set_title(f"{design.name}: mesh stiffness against load (LTCA)")
    fig.tight_layout()
    save(fig, "stiffness_vs_load.png")


def _check_fe_extra() -> None:
    """The optional extra [fe] installed, else a one-line error saying how to get it."""
    import importlib.util

    missing = [m for m in ("skfem", "gmsh") if importlib.util.find_spec(m) is None]
    if missing:
        raise LTCAOptionError(f"--compliance fe: needs the optional extra [fe] ({', '.join(missing)} not installed); "
                              "install it with pip install 'threering[fe]'")


def run_fe(args: argparse.Namespace) -> int:
    """``--compliance fe``: :func:`fe.ltca.compare_report` (the FE-LTCA beside the analytic LTCA with both compliance
    models), its table or JSON, and with ``--out`` the report and its figures; tqdm bars on a terminal."""
    import sys

    from reducer.design import load_design
    from reducer.io import OutputDir

    positions = 16 if args.positions is None else args.positions
    if isinstance(positions, bool) or not 4 <= positions <= 1024:
        raise LTCAOptionError(f"--positions: {positions} is not allowed with --compliance fe; must be an integer in "
                              "4..1024")
    if args.flank_size is not None and not (math.isfinite(args.flank_size) and 2e-6 <= args.flank_size <= 1e-3):
        raise LTCAOptionError(f"--flank-size: {args.flank_size!r} m is not allowed; must lie in [2e-6, 1e-3] m")
    _check_fe_extra()
    out = OutputDir(args.out, command="ltca") if args.out is not None else None
    if out is not None:
        for name in FE_FILES:
            out.path(name)  # a foreign file of an output's name is refused now, not after the analysis
    from tqdm import tqdm

    from fe import plots
    from fe.body import BodyOptions
    from fe.ltca import COMPARISON_TORQUES_NM, compare_report, compare_table, fe_model
    from fe.mesh import MeshOptions

    mesh = MeshOptions() if args.flank_size is None else MeshOptions(flank_size_m=args.flank_size)
    opts = BodyOptions(mesh=mesh, plane=args.plane)
    design = load_design(args.design)
    torques = args.torque or list(COMPARISON_TORQUES_NM)
    # disable=None: the bars draw on a terminal only; redirected stderr (a log, CI) gets nothing from them
    with tqdm(desc=f"FE tables {design.name}", unit="solve", file=sys.stderr, disable=None, leave=False) as tables, \
            tqdm(total=positions, desc=f"FE-LTCA {design.name}", unit="position", file=sys.stderr,
                 disable=None) as bar:
        law, source = None, None
        t0 = time.perf_counter()
        if not args.no_pair_law:
            from fe import pairlaw
            from reducer import fe_law_tables

            options = pairlaw.law_options(opts)
            if fe_law_tables.has_packaged(design, options):  # what the solvers read: the committed tables
                law = fe_law_tables.packaged_fe_pair_law(design, options)
                source = f"committed (models/fe_tables, key {fe_law_tables.key_of(design, options)})"
            else:
                law = pairlaw.pair_law(fe_model(pairlaw.law_design(design), options=opts, progress=tables.update),
                                       progress=tables.update)
                source = "computed from the FE bodies (fe.pairlaw; cached)"
        t_law = time.perf_counter() - t0
        report = compare_report(design, torques, n_positions=positions, options=opts, progress=bar.update,
                                table_progress=tables.update, fe_law=law)
    # when the law is computed, the bodies' tables were built (or read) for it first: their time is in this one
    report["wall_time_s"]["fe_pair_law"] = t_law
    report["fe_pair_law_source"] = source
    if out is not None:
        plots.write_report(out, report)
    if args.json:
        print_json({k: v for k, v in report.items() if k != "cycle"})
        return 0
    print(compare_table(report))
    if args.out is not None:
        print(f"written: {Path(args.out) / 'fe_ltca.json'} and figures")
    return 0


def run(args: argparse.Namespace) -> int:
    from reducer.design import load_design
    from reducer.io import OutputDir

    if args.compliance == "fe":
        return run_fe(args)
    for flag, given in (("--plane", args.plane != "stress"), ("--flank-size", args.flank_size is not None),
                        ("--no-pair-law", args.no_pair_law)):
        if given:
            raise LTCAOptionError(f"{flag}: only with --compliance fe (the FE-LTCA's option); the analytic LTCA has "
                                  "no FE mesh")
    if args.positions is None:
        args.positions = 64
    if args.positions < 8 or args.positions > 4096:
        raise LTCAOptionError(f"--positions: {args.positions} is not allowed; must be an integer in 8..4096")
    out = OutputDir(args.out, command="ltca") if args.out is not None else None  # checked before the analysis
    if out is not None:
        for name in ("ltca.json", *FIGURES):
            out.path(name)  # a foreign file of an output's name is refused now
    design = load_design(args.design)
    torques = args.torque or [_default_torque(design)]
    summary = summarise(design, torques, n_positions=args.positions)
    if out is not None:
        with out:
            with out.transaction():
                out.write_text("ltca.json", json.dumps(summary, indent=2) + "\n")
                _figures(design, torques, out, args.positions)
    if args.json:
        print_json(summary["torques"] if len(torques) > 1 else summary["torques"][0] | {
            k: summary[k] for k in ("design", "positions", "wall_time_s", "single_pair")})
        return 0
    sp = summary["single_pair"]
    print(f"LTCA of {design.name}: {summary['positions']} positions per mesh cycle, torque shared by "
          f"{summary['plates']} plates ({summary['wall_time_s']:.3f} s)")
    print(f"single pair (mid path): {sp['ltca_mid_path_N_per_m']:.3e} N/m; ISO 6336-1 method B c' b = "
          f"{sp['iso6336_method_b_N_per_m']:.3e}; Ishikawa (lumped/) {sp['ishikawa_lumped_N_per_m']:.3e}")
    print(f"{'torque':>8} {'pairs':>6} {'TE mean':>8} {'TE pp':>7} {'k secant':>10} {'k tangent':>10} "
          f"{'k pp/mean':>9} {'share max':>9}")
    for r in summary["torques"]:
        print(f"{r['torque_Nm']:>8.1f} {r['pairs_in_contact_min']:>3}-{r['pairs_in_contact_max']:<2} "
              f"{r['loaded_te_mean_um']:>8.3f} {r['loaded_te_pp_um']:>7.3f} "
              f"{r['mesh_stiffness_secant_N_per_m']:>10.3e} {r['mesh_stiffness_tangent_N_per_m']:>10.3e} "
              f"{r['stiffness_variation_pp_fraction']:>9.3f} {r['load_share_max']:>9.3f}")
    print(f"(N m, -, um, um, N/m, N/m, -, -); Table 2's k_m = {summary['table2_mean_stiffness_N_per_m']:.3e} N/m")
    if args.out is not None:
        print(f"written: {Path(args.out) / 'ltca.json'} and figures")
    return 0
