"""``threering ltca``: loaded tooth contact analysis of the internal pair (reducer.ltca), figures and JSON."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from cli.options import add_design_option, add_json_option, add_out_option, print_json
from reducer.errors import ThreeRingError


class LTCAOptionError(ThreeRingError):
    """A bad ``threering ltca`` option."""


def _torques(text: str) -> list[float]:
    if any(not v.strip() for v in text.split(",")):  # "1100,,550": an empty item is a typo, not nothing
        raise argparse.ArgumentTypeError(f"{text!r} has an empty item; a comma-separated list of numbers (N m), "
                                         "e.g. 550,1100")
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers (N m)") from None
    if not values or any(not math.isfinite(v) or v <= 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: every torque must be a finite number > 0 (N m)")
    return values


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
                   help="output torque(s) in N m (default: the design's vp360 load, else its first case's)")
    p.add_argument("--positions", type=int, default=64, help="mesh positions per cycle (default 64, >= 8)")
    add_out_option(p, holds="write ltca.json and figures (load share, loaded TE, stiffness against load) in DIR")
    add_json_option(p, what="the summary (one object per torque)")
    p.set_defaults(func=run)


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


def run(args: argparse.Namespace) -> int:
    from reducer.design import load_design
    from reducer.io import OutputDir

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
