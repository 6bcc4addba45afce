"""The shaker test's report: the drive against its table (the paper's Fig. 9), the response PSDs of both solvers
and the linear prediction (Fig. 10), the rattle table; ``shaker.json``, ``report.md``, ``report.html`` and the
figures, written through the command's :class:`reducer.io.OutputDir` (docs/shaker.md)."""

from __future__ import annotations

import html
import io
import json
import math

import numpy as np

from reducer import asd

FIGURES = ("drive", "response")
OUTPUT_NAMES = ("shaker.json", "report.md", "report.html", *(f"figures/{k}.png" for k in FIGURES))
_STYLE = {"lumped": {"color": "tab:blue", "lw": 2.0}, "mbsim": {"color": "tab:red", "lw": 0.8}}


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def plot_drive(summary: dict) -> bytes:
    """Fig. 9: each solver's applied drive (Welch PSD, g^2/Hz) against the table and its +-1.5 dB band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = summary["table"]
    table = asd.ASDTable(tuple(t["frequency_hz"]), tuple(t["asd_g2_per_hz"]))
    f = np.geomspace(table.f_min, table.f_max, 400)
    fig, ax = plt.subplots(figsize=(8, 4.8))
    s = table.at(f)
    band = 10 ** (asd.TOLERANCE_DB / 10)
    ax.fill_between(f, s / band, s * band, color="0.85", label=f"table +-{asd.TOLERANCE_DB:g} dB")
    ax.plot(f, s, "k-", lw=1.5, label=f"table ({summary['table_grms']:.3g} grms)")
    for name, e in summary["solvers"].items():
        check = e["drive_check"]
        fr = np.array(summary["frequency_hz"])
        pd = np.array(e["drive_psd_g2_per_hz"])
        keep = (fr >= table.f_min / 1.2) & (fr <= table.f_max * 1.2)
        ax.plot(fr[keep], pd[keep], alpha=0.8, label=f"{name} drive ({check['drive_grms']:.3g} grms, "
                f"check {'pass' if check['pass'] else 'FAIL'})", **_STYLE.get(name, {}))
        if check["bands"]:
            c = [b["centre_hz"] for b in check["bands"]]
            m = [b["measured_g2_per_hz"] for b in check["bands"]]
            ax.plot(c, m, "o", ms=3, color=_STYLE.get(name, {}).get("color"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("ASD (g$^2$/Hz)")
    ax.set_ylim(min(table.asd_g2_per_hz) / 10, max(table.asd_g2_per_hz) * 4)
    ax.set_title(f"Drive along {summary['axis']}: {t['name']}, {summary['level_db']:+g} dB\n(dots: 1/6-octave band "
                 "means of the check)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower center")
    fig.tight_layout()
    return _png(fig)


def plot_response(summary: dict) -> bytes:
    """Fig. 10: response PSDs of W, plate 1 and the mesh force of plate 1 in each solver with the linear
    prediction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = summary["channels"]
    shown = ["W", "n1", "mesh_n1"]
    f = np.array(summary["frequency_hz"])
    lo, hi = summary["band_hz"]
    keep = (f >= lo / 2) & (f <= hi * 1.5)
    fig, axes = plt.subplots(len(shown), 1, figsize=(8, 9), sharex=True)
    for ax, c in zip(axes, shown, strict=True):
        j = names.index(c)
        scale = 1.0 if c.startswith("mesh") else asd.STANDARD_GRAVITY**2
        unit = "N$^2$/Hz" if c.startswith("mesh") else "g$^2$/Hz"
        for name, e in summary["solvers"].items():
            psd = np.array(e.get("random_psd", e["psd"]))[:, j] / scale
            grms = e.get("random_response_grms", e["response_grms"])[c]
            ax.plot(f[keep], psd[keep], label=f"{name} ({grms:.3g})", **_STYLE.get(name, {"lw": 0.8}))
        if "linear_psd" in summary:
            lin = np.array(summary["linear_psd"])[:, j] / scale
            lin = np.where(lin > 0, lin, np.nan)  # zero outside the table: not drawn on the log axis
            ax.plot(f[keep], lin[keep], "k--", lw=1.0, label=f"linear H S H$^H$ ({summary['linear_grms'][c]:.3g})")
        ax.set_yscale("log")
        ax.set_xscale("log")
        ax.set_ylabel(f"{c} ({unit})")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, title="grms / rms in the band", title_fontsize=8)
    axes[-1].set_xlabel("frequency (Hz)")
    paired = any("random_psd" in e for e in summary["solvers"].values())
    what = "driven minus background run" if paired else "driven run"
    axes[0].set_title(f"Response PSDs ({what}); load {summary['load_torque_N_m']:g} N m, "
                      f"{summary['input_speed_rpm']:g} r/min")
    fig.tight_layout()
    return _png(fig)


def _fmt(v) -> str:
    if isinstance(v, float):
        return "-" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def markdown(summary: dict) -> str:
    names = summary["channels"]
    solvers = list(summary["solvers"])
    lines = [f"# threering shaker: {summary['design']} ({summary['case']})", "",
             f"Drive: {summary['table']['name']} along {summary['axis']}, level {summary['level_db']:+g} dB, seed "
             f"{summary['seed']}; table {summary['table_grms']:.4g} grms; load {summary['load_torque_N_m']:g} N m at "
             f"{summary['input_speed_rpm']:g} r/min; record {summary['record_s']:g} s in {summary['segments']} "
             "segment(s).", "", "## Drive check (+-1.5 dB per 1/6-octave band, grms within 3%)", "",
             "| drive | drive grms | grms error | worst band (dB) | bands checked | not resolved | verdict |",
             "|---|---|---|---|---|---|---|"]
    rows = [(f"{s} (its {summary['solvers'][s]['record_s']:g} s)", summary["solvers"][s]["drive_check"])
            for s in solvers]
    if "drive_synthesis_check" in summary:
        rows.append((f"the drive's first {summary['drive_synthesis_check']['record_s']:g} s",
                     summary["drive_synthesis_check"]))
    for s, c in rows:
        lines.append(f"| {s} | {c['drive_grms']:.4g} | {100 * c['grms_relative_error']:+.2f}% | "
                     f"{_fmt(c['worst_band_deviation_db'])} | {len(c['bands'])} | {len(c['bands_not_resolved_hz'])} | "
                     f"{'pass' if c['pass'] else 'fail'} |")
    lines += ["", f"## Response grms over {summary['band_hz'][0]:g}-{summary['band_hz'][1]:g} Hz "
              "(accelerations m/s^2, mesh force N)", "",
              "| channel | " + " | ".join(solvers) + (" | linear |" if "linear_grms" in summary else " |"),
              "|---" * (len(solvers) + 1 + ("linear_grms" in summary)) + "|"]
    for c in names:
        vals = [summary["solvers"][s].get("random_response_grms", summary["solvers"][s]["response_grms"])[c]
                for s in solvers]
        row = f"| {c} | " + " | ".join(f"{v:.4g}" for v in vals)
        if "linear_grms" in summary:
            row += f" | {summary['linear_grms'][c]:.4g}"
        lines.append(row + " |")
    lines += ["", "## Tooth rattle (per plate)", "", "| solver | separation fraction | back-flank fraction | "
              "contact losses | impact peak (N) |", "|---|---|---|---|---|"]
    for s in solvers:
        e = summary["solvers"][s]
        lines.append(f"| {s} | {', '.join(f'{v:.3f}' for v in e['separation_fraction'])} | "
                     f"{', '.join(f'{v:.3f}' for v in e['back_flank_fraction'])} | "
                     f"{', '.join(str(v) for v in e['separations'])} | "
                     f"{', '.join(f'{v:.4g}' for v in e['impact_force_peak_N'])} |")
    if summary.get("checks"):
        lines += ["", "## Verdicts", "", "random_linear: each solver against the linear prediction (10%); rattle: "
                  f"{' and '.join(summary['solvers'])} against each other "
                  "(separation and back-flank fractions within 0.02, impact peaks within 10%)", "",
                  "| kind | metric | solver | reference | value | verdict |",
                  "|---|---|---|---|---|---|"]
        for c in summary["checks"]:
            lines.append(f"| {c['kind']} | {c['metric']} | {c['solver']} | {c['linear']:.4g} | {c['value']:.4g} | "
                         f"{c['verdict']} |")
    lines += ["", "Figures: figures/drive.png (the paper's Fig. 9), figures/response.png (Fig. 10). Physics, "
              "assumptions and what the solvers agree on: docs/shaker.md.", ""]
    return "\n".join(lines)


def render_html(md: str) -> str:
    body = []
    in_table = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [html.escape(c.strip()) for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not in_table:
                body.append("<table border=1 cellspacing=0 cellpadding=3>")
                in_table = True
            body.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        if line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("## "):
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.strip():
            body.append(f"<p>{html.escape(line)}</p>")
    if in_table:
        body.append("</table>")
    figs = "".join(f'<p><img src="figures/{k}.png" style="max-width:100%"></p>' for k in FIGURES)
    return ("<!doctype html><html><head><meta charset='utf-8'><title>threering shaker</title></head>"
            "<body style='font-family:sans-serif;max-width:1000px'>" + "\n".join(body) + figs + "</body></html>")


def write(out_dir, summary: dict) -> None:
    """The figures, shaker.json, report.md and report.html into ``out_dir`` (an OutputDir), figures first."""
    out_dir.write_bytes("figures/drive.png", plot_drive(summary))
    out_dir.write_bytes("figures/response.png", plot_response(summary))
    out_dir.write_text("shaker.json", json.dumps(summary, indent=1, default=float, allow_nan=True))
    md = markdown(summary)
    out_dir.write_text("report.md", md)
    out_dir.write_text("report.html", render_html(md))
