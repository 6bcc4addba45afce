"""Figures of the FE-LTCA against the analytic LTCA, pure functions of :func:`fe.ltca.compare_report`'s dict
(each returns a matplotlib Figure; writing it is the caller's)."""

from __future__ import annotations

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def load_share(report: dict, torque_index: int | None = None):
    """Load share of each tooth pair over the mesh cycle at one torque (default: the one nearest 1100 N m): FE
    solid, analytic LTCA dashed, one colour per pair."""
    plt = _plt()
    rows = report["torques"]
    if torque_index is None:
        torque_index = int(np.argmin([abs(r["torque_Nm"] - 1100.0) for r in rows]))
    t = rows[torque_index]["torque_Nm"]
    ph = np.degrees(report["cycle"]["phase_rad"])
    fig, ax = plt.subplots(figsize=(8.5, 6.2))
    models = [("fe_share", "-o", "FE"), ("analytic_share", "--s", "analytic")]
    if "analytic_fe_share" in report["cycle"]:
        models.append(("analytic_fe_share", ":x", "FE pair law"))
    labels = sorted({int(k) for which, _s, _n in models for s in report["cycle"][which][torque_index] for k in s})
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for n, lab in enumerate(labels):
        col = colours[n % len(colours)]
        for which, style, name in models:
            y = np.array([s.get(str(lab), np.nan) for s in report["cycle"][which][torque_index]])
            ax.plot(ph, y, style, color=col, ms=3, lw=1.2 if name == "FE" else 1.0,
                    label=f"pair {lab:+d}, {name}")
    ax.set_xlabel("mesh phase [deg]")
    ax.set_ylabel("share of the plate's torque")
    ax.set_title(f"{report['design']}: load share per tooth pair, {t:g} N m "
                 f"({rows[torque_index]['torque_per_plate_Nm']:.1f} N m per plate)\n"
                 "FE-LTCA solid, analytic LTCA dashed"
                 + (", analytic LTCA with the FE pair law dotted" if len(models) > 2 else ""), fontsize=10)
    ax.grid(alpha=0.3)
    # below the axes: the curves span the whole height
    ax.legend(fontsize=7, ncol=len(models), loc="upper center", bbox_to_anchor=(0.5, -0.13))
    fig.tight_layout()
    return fig


def loaded_te(report: dict):
    """Loaded TE over the mesh cycle at each torque, FE (solid) and analytic LTCA (dashed)."""
    plt = _plt()
    ph = np.degrees(report["cycle"]["phase_rad"])
    fe = np.array(report["cycle"]["fe_te_m"]) * 1e6
    an = np.array(report["cycle"]["analytic_te_m"]) * 1e6
    fig, ax = plt.subplots(figsize=(8.5, 5.8))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for b, r in enumerate(report["torques"]):
        col = colours[b % len(colours)]
        ax.plot(ph, fe[:, b], "-o", color=col, ms=3, label=f"FE, {r['torque_Nm']:g} N m")
        ax.plot(ph, an[:, b], "--", color=col, label=f"analytic, {r['torque_Nm']:g} N m")
        if "analytic_fe_te_m" in report["cycle"]:
            law = np.array(report["cycle"]["analytic_fe_te_m"]) * 1e6
            ax.plot(ph, law[:, b], ":x", color=col, ms=4, label=f"analytic, FE pair law, {r['torque_Nm']:g} N m")
    ax.set_xlabel("mesh phase [deg]")
    ax.set_ylabel("loaded TE [um along the line of action]")
    ax.set_title(f"{report['design']}: loaded transmission error over one mesh cycle\nFE-LTCA solid, analytic LTCA "
                 "dashed" + (", analytic LTCA with the FE pair law dotted" if "analytic_fe_te_m" in report["cycle"]
                             else ""), fontsize=10)
    ax.grid(alpha=0.3)
    # below the axes: the curves span the whole height
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.13))
    fig.tight_layout()
    return fig


def stiffness_vs_load(report: dict):
    """Secant and tangent mesh stiffness (means over the cycle) and pairs in contact against the output torque."""
    plt = _plt()
    t = np.array([r["torque_Nm"] for r in report["torques"]])
    fig, a1 = plt.subplots(figsize=(8.5, 4.5))
    models = [("fe", "-", "o"), ("analytic", "--", "o")]
    if "analytic_fe" in report["torques"][0]:
        models.append(("analytic_fe", ":", "x"))
    for which, style, mark in models:
        a1.plot(t, [r[which]["mesh_stiffness_secant_N_per_m"] for r in report["torques"]], style + mark,
                color="tab:blue", label=f"secant, {which}")
        a1.plot(t, [r[which]["mesh_stiffness_tangent_N_per_m"] for r in report["torques"]], style + mark,
                color="tab:orange", label=f"tangent, {which}")
    a1.set_xlabel("output torque [N m] (shared by the plates)")
    a1.set_ylabel("mesh stiffness per plate [N/m]")
    a1.set_ylim(bottom=0)
    a2 = a1.twinx()
    for which, style in (("fe", "-"), ("analytic", "--")):
        a2.plot(t, [r[which]["pairs_in_contact_max"] for r in report["torques"]], style + "^", color="tab:green",
                label=f"pairs in contact (max), {which}")
    a2.set_ylabel("pairs in contact")
    a2.set_ylim(0, 1 + max(r[w]["pairs_in_contact_max"] for r in report["torques"] for w in ("fe", "analytic")))
    h1, l1 = a1.get_legend_handles_labels()
    h2, l2 = a2.get_legend_handles_labels()
    a1.legend(h1 + h2, l1 + l2, fontsize=7, loc="lower center", ncol=3)  # under the curves (axis from 0)
    a1.grid(alpha=0.3)
    a1.set_title(f"{report['design']}: mesh stiffness against load\nFE-LTCA solid, analytic LTCA dashed"
                 + (", analytic with the FE pair law (analytic_fe) dotted" if len(models) > 2 else ""), fontsize=10)
    fig.tight_layout()
    return fig


FIGURES = {"fe_load_share.png": load_share, "fe_loaded_te.png": loaded_te,
           "fe_stiffness_vs_load.png": stiffness_vs_load}
"""File names the command line uses for the figures, and the functions that draw them."""


def write_report(out, report: dict) -> None:
    """``fe_ltca.json`` and the figures of :data:`FIGURES` into ``out`` (a :class:`reducer.io.OutputDir`, entered
    here: every file written atomically and listed in its manifest), each figure closed once saved."""
    import json

    plt = _plt()
    with out:
        out.write_text("fe_ltca.json", json.dumps(report, indent=1) + "\n")
        for name, fn in FIGURES.items():
            fig = fn(report)
            out.save(name, lambda tmp, fig=fig: fig.savefig(tmp, dpi=110, format="png"))
            plt.close(fig)
