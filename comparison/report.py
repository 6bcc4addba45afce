"""Figures and the written report of a comparison.

Every ``plot_*`` function is pure: it takes result datasets (``results``: ordered dict solver name ->
dataset of :mod:`reducer.results`), the statics reference and the steady window of
:func:`comparison.metrics.steady_window`, and returns a matplotlib Figure (Agg backend, no display).
:func:`write_report` is the only function that touches the disk: it writes ``report.html`` (images
embedded, opens with no server), ``report.md`` (images as relative files), ``metrics.json`` and
``figures/*.png`` into ``out_dir``, each file atomically, through the owned output folder of
:class:`reducer.io.OutputDir` (foreign files are left alone and never overwritten).
"""

from __future__ import annotations

import base64
import html
import io
import logging
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from comparison import metrics as M  # noqa: E402
from mbsim.contacts import registry as contacts  # noqa: E402
from reducer import spectral  # noqa: E402
from reducer.digest import design_hash  # noqa: E402
from reducer.kinematics import speed_ratio  # noqa: E402
from reducer.results import suite_version  # noqa: E402

log = logging.getLogger(__name__)

STYLES = {0: {"color": "C0", "lw": 1.0}, 1: {"color": "C3", "lw": 0.9, "alpha": 0.85}}
STATICS_STYLE = {"color": "k", "lw": 1.2, "ls": "--"}
SHOWN_COLOURS = ("0.55", "C2", "C4")  # shown-only results (e.g. the paper's 12-DOF lumped model)


def _style(j: int) -> dict:
    return STYLES.get(j, {"lw": 0.9})


def _plates(design) -> list[str]:
    return [f"n{i + 1}" for i in range(design.layout.n_plates)]


def _shade(ax, window) -> None:
    ax.axvspan(window.start_s, window.end_s, color="0.92", zorder=0, label="steady window")


def _crank_deg(ds, grid) -> np.ndarray:
    return np.degrees(np.mod(M.resample(ds, "crank_angle", grid), 2 * math.pi))


def _statics_at(statics, theta: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Interpolate a statics quantity (n_angles, ...) at crank angles ``theta`` (periodic)."""
    grid = np.append(statics.crank_angle, statics.crank_angle[0] + 2 * math.pi)
    vals = np.concatenate([values, values[:1]], axis=0)
    ang = np.mod(theta - statics.crank_angle[0], 2 * math.pi) + statics.crank_angle[0]
    flat = vals.reshape(vals.shape[0], -1)
    out = np.column_stack([np.interp(ang, grid, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape((theta.size, *values.shape[1:]))


def _one_revolution(ds, window) -> np.ndarray:
    """A uniform grid over the last crank revolution of the window (or the whole window if shorter)."""
    t = window.time
    theta = M.resample(ds, "crank_angle", t)
    if theta[-1] - theta[0] >= 2 * math.pi * (1 - 1e-9):
        start = float(np.interp(theta[-1] - 2 * math.pi, theta, t))
        return t[t >= start]
    return t


# Section 4.4 of the paper (ADAMS, 360 r/min): output-shaft ranges printed without units (cli/vp.py).
# Drawn reading: the speed range in r/min (the only reading that holds the nominal 360/63 = 5.71 r/min; in
# deg/s or rad/s it would not), the acceleration range in deg/s^2 (the ADAMS default angle unit). Neither
# reading holds zero, which a steady output acceleration must cross: the acceleration band is for scale only.
PAPER_SPEED_RANGE_RPM = (1.4527, 15.9817)
PAPER_ACCELERATION_RANGE_DEG_S2 = (26909.8303, 59615.0215)
SPEED_UNITS = {"rpm": ("r/min", 60.0 / (2 * math.pi), "rad/s²", 1.0),
               "deg/s": ("deg/s", 180.0 / math.pi, "deg/s²", 180.0 / math.pi)}
ZOOM_MESH_CYCLES = 4


def _by_variation(results: dict, name: str, grid) -> list[tuple[int, str, object]]:
    """(style index, name, dataset) ordered by decreasing peak-to-peak of ``name`` on ``grid``: the wider
    signal is drawn first, so that the narrower one stays visible on top of it."""
    items = [(j, n, ds) for j, (n, ds) in enumerate(results.items())]
    return sorted(items, key=lambda it: -float(np.ptp(M.resample(it[2], name, grid))))


def plot_output_speed(results: dict, window, design, *, speed_unit: str = "rpm") -> plt.Figure:
    """The paper's Fig. 16: output speed and acceleration. Left: the whole run, the paper's section 4.4
    ranges drawn as bands (reading in :data:`PAPER_SPEED_RANGE_RPM`); right: the last
    :data:`ZOOM_MESH_CYCLES` mesh cycles of the window, where the mesh-frequency ripple of each solver shows.
    ``speed_unit``: "rpm" (r/min, rad/s²) or "deg/s" (deg/s, deg/s²). The signal with the larger variation is
    drawn first, the other on top of it."""
    if speed_unit not in SPEED_UNITS:
        raise ValueError(f"speed_unit {speed_unit!r} is not allowed; one of {tuple(SPEED_UNITS)}")
    w_label, w_scale, a_label, a_scale = SPEED_UNITS[speed_unit]
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex="col", gridspec_kw={"width_ratios": [1.3, 1]})
    zoom = window.time[window.time >= window.end_s - ZOOM_MESH_CYCLES / window.mesh_frequency_hz]
    for row, (var, scale) in enumerate((("output_speed", w_scale), ("output_acceleration", a_scale))):
        for k, (j, name, ds) in enumerate(_by_variation(results, var, window.time)):
            axes[row, 0].plot(ds["time"].values, scale * ds[var].values, label=name,
                              **{**_style(j), "alpha": 1.0 if k == 0 else 0.75})
        for j, name, ds in _by_variation(results, var, zoom):
            axes[row, 1].plot(zoom, scale * M.resample(ds, var, zoom), label=name, marker="o" if j else "",
                              ms=2.0, markevery=max(1, zoom.size // 80), **_style(j))
    ds0 = next(iter(results.values()))
    if "input_speed" in ds0:
        axes[0, 0].plot(ds0["time"].values, w_scale * speed_ratio(design) * ds0["input_speed"].values,
                        label="kinematics", **STATICS_STYLE)
    sign = np.sign(speed_ratio(design)) or 1.0
    lo, hi = (sign * v * (2 * math.pi / 60.0) * w_scale for v in PAPER_SPEED_RANGE_RPM)
    axes[0, 0].axhspan(min(lo, hi), max(lo, hi), color="C1", alpha=0.12,
                       label="paper §4.4 range, read as r/min")
    a_lo, a_hi = (v * (math.pi / 180.0) * a_scale for v in PAPER_ACCELERATION_RANGE_DEG_S2)
    axes[1, 0].axhspan(a_lo, a_hi, color="C1", alpha=0.12, label="paper §4.4 range, read as deg/s² (scale only)")
    axes[1, 0].axhspan(-a_hi, -a_lo, color="C1", alpha=0.06)
    for ax in axes[:, 0]:
        _shade(ax, window)
    axes[0, 0].set_ylabel(f"output speed [{w_label}]")
    axes[1, 0].set_ylabel(f"output acceleration [{a_label}]")
    axes[1, 0].set_xlabel("time [s]")
    axes[1, 1].set_xlabel(f"time [s] (last {ZOOM_MESH_CYCLES} mesh cycles)")
    axes[0, 0].legend(loc="best", fontsize=7)
    axes[1, 0].legend(loc="lower right", fontsize=7)
    axes[0, 1].legend(loc="best", fontsize=7)
    axes[0, 0].set_title("Output shaft (paper Fig. 16): whole run")
    axes[0, 1].set_title("zoom: mesh-frequency ripple")
    fig.tight_layout()
    return fig


def plot_mesh_force_time(results: dict, window, design, statics=None) -> plt.Figure:
    """The paper's Fig. 17: mesh force per plate. Left: the whole run, solvers overlaid, the statics (at each
    crank angle) dashed in the window; right: the last :data:`ZOOM_MESH_CYCLES` mesh cycles, where the mesh
    ripple of each solver shows (the larger variation drawn first)."""
    plates = _plates(design)
    fig, axes = plt.subplots(len(plates), 2, figsize=(11, 2.0 + 1.7 * len(plates)), sharex="col", squeeze=False,
                             gridspec_kw={"width_ratios": [1.3, 1]})
    zoom = window.time[window.time >= window.end_s - ZOOM_MESH_CYCLES / window.mesh_frequency_hz]
    for j, (name, ds) in enumerate(results.items()):
        for i, ax in enumerate(axes[:, 0]):
            ax.plot(ds["time"].values, ds["mesh_force"].values[:, i], label=name, **_style(j))
    for i in range(len(plates)):
        order = sorted(results.items(), key=lambda it: -float(np.std(M.resample(it[1], "mesh_force", zoom)[:, i])))
        for name, ds in order:
            j = list(results).index(name)
            axes[i, 1].plot(zoom, M.resample(ds, "mesh_force", zoom)[:, i], label=name, marker="o" if j else "",
                            ms=2.0, markevery=max(1, zoom.size // 80), **_style(j))
    if statics is not None:
        ds0 = next(iter(results.values()))
        theta = M.resample(ds0, "crank_angle", window.time)
        fs = _statics_at(statics, theta, statics.mesh_force)
        zs = _statics_at(statics, M.resample(ds0, "crank_angle", zoom), statics.mesh_force)
        for i in range(len(plates)):
            axes[i, 0].plot(window.time, fs[:, i], label="statics", **STATICS_STYLE)
            axes[i, 1].plot(zoom, zs[:, i], label="statics", **STATICS_STYLE)
    for i, ax in enumerate(axes[:, 0]):
        _shade(ax, window)
        ax.set_ylabel(f"{plates[i]} [N]")
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[0, 1].legend(loc="best", fontsize=7)
    axes[0, 0].set_title("Mesh force per plate (paper Fig. 17): whole run")
    axes[0, 1].set_title(f"zoom: last {ZOOM_MESH_CYCLES} mesh cycles")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def plot_mesh_force_crank(results: dict, window, design, statics=None, shown: dict | None = None) -> plt.Figure:
    """Mesh force per plate against crank angle over the steady window, solvers and statics overlaid;
    ``shown`` (name -> dataset) adds results that judge nothing, in grey."""
    plates = _plates(design)
    fig, axes = plt.subplots(len(plates), 1, figsize=(9, 2.0 + 1.6 * len(plates)), sharex=True, squeeze=False)
    for j, (name, ds) in enumerate((shown or {}).items()):
        deg = _crank_deg(ds, window.time)
        f = M.resample(ds, "mesh_force", window.time)
        for i, ax in enumerate(axes[:, 0]):
            ax.plot(deg, f[:, i], ".", ms=1.0, color=SHOWN_COLOURS[j % len(SHOWN_COLOURS)],
                    label=f"{name} (shown)")
    for j, (name, ds) in enumerate(results.items()):
        deg = _crank_deg(ds, window.time)
        f = M.resample(ds, "mesh_force", window.time)
        for i, ax in enumerate(axes[:, 0]):
            ax.plot(deg, f[:, i], ".", ms=1.0, color=_style(j).get("color"), label=name)
    if statics is not None:
        order = np.argsort(np.mod(statics.crank_angle, 2 * math.pi))
        deg = np.degrees(np.mod(statics.crank_angle, 2 * math.pi))[order]
        for i, ax in enumerate(axes[:, 0]):
            ax.plot(deg, statics.mesh_force[order, i], label="statics", **STATICS_STYLE)
    for i, ax in enumerate(axes[:, 0]):
        ax.set_ylabel(f"{plates[i]} [N]")
        ax.set_xlim(0, 360)
    axes[0, 0].legend(loc="best", fontsize=8, markerscale=8)
    axes[0, 0].set_title("Mesh force per plate over crank angle (steady window)")
    axes[-1, 0].set_xlabel("crank angle θc [deg]")
    fig.tight_layout()
    return fig


def _angle_signals(ds, design, window) -> dict[str, np.ndarray]:
    """Mesh force of plate n1, output speed and loaded TE resampled uniformly in crank angle over the window."""
    from reducer.gears import InternalPair

    n_rev = window.count
    out = {}
    f = M._raw_on_window(ds, "mesh_force", window, n_rev)
    out["mesh force n1 [N]"] = f[0][:, 0]
    out["output speed [rad/s]"] = M._raw_on_window(ds, "output_speed", window, n_rev)[0].reshape(-1)
    th = M._raw_on_window(ds, "crank_angle", window, n_rev)[0].reshape(-1)
    ow = M._raw_on_window(ds, "output_angle", window, n_rev)[0].reshape(-1)
    out["loaded TE [µm]"] = 1e6 * InternalPair.from_design(design).base_radius1 * (ow - speed_ratio(design) * th)
    return out


def plot_spectra(results: dict, window, design) -> plt.Figure:
    """Order spectra (resampled uniformly in crank angle over the window's whole revolutions) of the mesh force
    of plate n1, the output speed and the loaded transmission error: amplitude against crank order, the mesh
    orders k z2 marked and the mesh band (k z2 +- 3) shaded."""
    q_m = float(design.plate_gear.teeth)
    labels = ("mesh force n1 [N]", "output speed [rad/s]", "loaded TE [µm]")
    fig, axes = plt.subplots(len(labels), 1, figsize=(11, 8), sharex=True, squeeze=False)
    if window.kind != "crank_revolutions":
        axes[0, 0].set_title("order spectra need a window of whole crank revolutions (run longer)")
        return fig
    o_max = (M.DEFAULT_HARMONICS + 0.5) * q_m
    for j, (name, ds) in enumerate(results.items()):
        sig = _angle_signals(ds, design, window)
        for i, label in enumerate(labels):
            orders, amp = spectral.order_spectrum(sig[label], window.count)
            keep = (orders > 0) & (orders <= o_max)
            axes[i, 0].semilogy(orders[keep], np.maximum(amp[keep], 1e-12), label=name, **_style(j))
    for i, label in enumerate(labels):
        ax = axes[i, 0]
        for k in range(1, M.DEFAULT_HARMONICS + 1):
            ax.axvspan(k * q_m - spectral.DEFAULT_SIDEBANDS - 0.5, k * q_m + spectral.DEFAULT_SIDEBANDS + 0.5,
                       color="C1", alpha=0.10, zorder=0)
            ax.axvline(k * q_m, color="0.4", lw=0.7, ls=":")
            if i == 0:
                ax.text(k * q_m, 1.0, f" {k}·z2", transform=ax.get_xaxis_transform(), va="top", fontsize=8)
        ax.set_ylabel(label, fontsize=8)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(f"Order spectra over {window.count} crank revolutions (resolution 1/{window.count} order;"
                         f" shaded: the mesh band k·z2 ± {spectral.DEFAULT_SIDEBANDS}, z2 = {int(q_m)})")
    axes[-1, 0].set_xlabel("crank order [cycles per crank revolution]  (mesh frequency = z2 orders)")
    fig.tight_layout()
    return fig


def plot_transmission_error(results: dict, window, design, statics=None) -> plt.Figure:
    """Loaded transmission error r_b1 (theta_w - i theta_c) over crank angle on the window: the mean is the
    wind-up under the load (statics dashed), the ripple the mesh's; solvers in separate rows (their ripples
    differ by orders of magnitude)."""
    names = list(results)
    fig, axes = plt.subplots(len(names), 1, figsize=(11, 1.2 + 2.0 * len(names)), sharex=True, squeeze=False)
    for j, (name, ds) in enumerate(results.items()):
        ax = axes[j, 0]
        if window.kind == "crank_revolutions":
            sig = _angle_signals(ds, design, window)["loaded TE [µm]"]
            deg = np.linspace(0.0, 360.0 * window.count, sig.size, endpoint=False)
            ax.plot(deg, sig, label=name, **_style(j))
        if statics is not None:
            ax.axhline(1e6 * statics.base_radius_output * float(np.mean(statics.displacement[:, 2])),
                       label="statics (mean wind-up)", **STATICS_STYLE)
        ax.set_ylabel(f"{name}\nTE [µm]", fontsize=8)
        ax.legend(loc="upper right", fontsize=7)
    axes[0, 0].set_title("Loaded transmission error r_b1 (θw − i θc) on the output's base circle, steady window")
    axes[-1, 0].set_xlabel("crank angle from the window start [deg]")
    fig.tight_layout()
    return fig


def plot_load_sharing(results: dict, window, design, statics=None) -> plt.Figure:
    """Load-sharing ratio N F_i / sum F over one crank revolution, per plate, solvers and statics overlaid."""
    plates = _plates(design)
    n = len(plates)
    fig, axes = plt.subplots(1, len(results) + (statics is not None), figsize=(10, 3.6), sharey=True,
                             squeeze=False)
    col = 0
    for name, ds in results.items():
        grid = _one_revolution(ds, window)
        deg = _crank_deg(ds, grid)
        f = M.resample(ds, "mesh_force", grid)
        share = n * f / f.sum(axis=1, keepdims=True)
        ax = axes[0, col]
        for i in range(n):
            ax.plot(deg, share[:, i], ".", ms=1.0, color=f"C{i}", label=plates[i])
        ax.set_title(name)
        col += 1
    if statics is not None:
        ax = axes[0, col]
        order = np.argsort(np.mod(statics.crank_angle, 2 * math.pi))
        deg = np.degrees(np.mod(statics.crank_angle, 2 * math.pi))[order]
        for i in range(n):
            ax.plot(deg, statics.load_sharing[order, i], color=f"C{i}", label=plates[i])
        ax.set_title("statics")
    for ax in axes[0]:
        ax.axhline(1.0, color="0.5", lw=0.6)
        ax.set_xlim(0, 360)
        ax.set_xlabel("crank angle θc [deg]")
    axes[0, 0].set_ylabel("load-sharing ratio N F_i / ΣF")
    axes[0, 0].legend(loc="best", fontsize=8, markerscale=8)
    fig.suptitle("Load sharing among the plates over one crank revolution")
    fig.tight_layout()
    return fig


def plot_bearing_loads(results: dict, window, design, statics=None, shown: dict | None = None) -> plt.Figure:
    """Magnitude of each bearing's force over crank angle (steady window), solvers and statics overlaid;
    ``shown`` results (judging nothing) in grey."""
    ds0 = next(iter(results.values()))
    labels = [str(b) for b in ds0["bearing"].values] if "bearing" in ds0 else (
        list(statics.bearing_force) if statics is not None else [])
    fig, axes = plt.subplots(len(labels), 1, figsize=(9, 1.6 + 1.3 * len(labels)), sharex=True, squeeze=False)
    layers = [(f"{n} (shown)", ds, SHOWN_COLOURS[j % len(SHOWN_COLOURS)]) for j, (n, ds) in enumerate(
        (shown or {}).items())] + [(n, ds, _style(j).get("color")) for j, (n, ds) in enumerate(results.items())]
    for name, ds, colour in layers:
        if "bearing_force" not in ds:
            continue
        own = [str(b) for b in ds["bearing"].values]
        deg = _crank_deg(ds, window.time)
        bf = M.resample(ds, "bearing_force", window.time)
        for k, label in enumerate(labels):
            if label in own:
                mag = np.linalg.norm(bf[:, own.index(label), :], axis=-1)
                axes[k, 0].plot(deg, mag, ".", ms=1.0, color=colour, label=name)
    if statics is not None:
        order = np.argsort(np.mod(statics.crank_angle, 2 * math.pi))
        deg = np.degrees(np.mod(statics.crank_angle, 2 * math.pi))[order]
        for k, label in enumerate(labels):
            if label in statics.bearing_force:
                mag = np.linalg.norm(statics.bearing_force[label][order], axis=-1)
                axes[k, 0].plot(deg, mag, label="statics", **STATICS_STYLE)
    for k, label in enumerate(labels):
        axes[k, 0].set_ylabel(f"{label} [N]", fontsize=8)
        axes[k, 0].set_xlim(0, 360)
    axes[0, 0].legend(loc="best", fontsize=7, markerscale=8)
    axes[0, 0].set_title("Bearing load magnitude (force of the bearing on its body) over crank angle")
    axes[-1, 0].set_xlabel("crank angle θc [deg]")
    fig.tight_layout()
    return fig


def plot_residuals(results: dict, window, design, statics=None) -> plt.Figure:
    """Residuals on the steady window: each solver's mesh force minus the statics, the solvers' difference,
    and the output torque balance (sum of mesh torques + load = the output's inertial torque)."""
    plates = _plates(design)
    names = list(results)
    t = window.time
    panels = 2 + (len(names) == 2)
    fig, axes = plt.subplots(panels, 1, figsize=(9, 2.2 * panels + 0.6), sharex=True, squeeze=False)
    ax = axes[0, 0]
    if statics is not None:
        for j, (name, ds) in enumerate(results.items()):
            theta = M.resample(ds, "crank_angle", t)
            fs = _statics_at(statics, theta, statics.mesh_force)
            f = M.resample(ds, "mesh_force", t)
            for i in range(len(plates)):
                ax.plot(t, f[:, i] - fs[:, i], lw=0.7, color=f"C{i}", ls="-" if j == 0 else "--",
                        label=f"{name} {plates[i]}")
        ax.set_ylabel("F - F_statics [N]")
        ax.legend(fontsize=7, ncol=2, loc="best")
    ax.set_title("Residuals on the steady window")
    row = 1
    if len(names) == 2:
        fa = M.resample(results[names[0]], "mesh_force", t)
        fb = M.resample(results[names[1]], "mesh_force", t)
        ax = axes[row, 0]
        for i in range(len(plates)):
            ax.plot(t, fb[:, i] - fa[:, i], lw=0.7, color=f"C{i}", label=plates[i])
        ax.set_ylabel(f"{names[1]} - {names[0]} [N]", fontsize=8)
        ax.legend(fontsize=7, loc="best")
        row += 1
    ax = axes[row, 0]
    for j, (name, ds) in enumerate(results.items()):
        tau = M.resample(ds, "mesh_torque", t)
        load = M.resample(ds, "load_torque", t)
        if tau is None or load is None:
            continue
        ax.plot(t, tau.sum(axis=1) + load, label=name, **_style(j))
    ax.set_ylabel("Σ τ_mesh + T_load [N m]", fontsize=8)
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


SHOWS_OTHERS = ("mesh_force_crank", "bearing_loads")  # figures that also draw the shown-only results
FIGURES = {
    "output_speed": ("Output speed and acceleration (paper Fig. 16)", plot_output_speed, False),
    "mesh_force_time": ("Mesh force per plate over time (paper Fig. 17)", plot_mesh_force_time, True),
    "mesh_force_crank": ("Mesh force per plate over crank angle", plot_mesh_force_crank, True),
    "spectra": ("Order spectra: mesh force, output speed, loaded TE", plot_spectra, False),
    "transmission_error": ("Loaded transmission error", plot_transmission_error, True),
    "load_sharing": ("Load sharing over one crank revolution", plot_load_sharing, True),
    "bearing_loads": ("Bearing loads", plot_bearing_loads, True),
    "residuals": ("Residuals", plot_residuals, True),
}


FIGURE_NOTES = {
    "output_speed": "Bands: the paper's section 4.4 ranges (printed without units). Speed read as r/min, the only "
    "reading that holds the nominal 360/63 = 5.71 r/min; acceleration read as deg/s² (the ADAMS default angle "
    "unit), drawn for scale only: neither reading holds zero, which a steady output acceleration must cross.",
    "spectra": "Amplitude against crank order (resampled uniformly in crank angle over the window's whole "
    "revolutions); the mesh band is the shaded k·z2 ± 3 orders, k ≤ 3; the floor between the crank orders is "
    "the run's resolution.",
}


def all_figures(results: dict, window, design, statics=None, shown: dict | None = None, *,
                speed_unit: str = "rpm") -> dict[str, plt.Figure]:
    """Every figure of the report, name -> Figure; ``shown`` results only in the figures of SHOWS_OTHERS;
    ``speed_unit`` of the output-speed figure ("rpm" or "deg/s")."""
    out = {}
    for key, (_, fn, takes_statics) in FIGURES.items():
        if key == "output_speed":
            out[key] = fn(results, window, design, speed_unit=speed_unit)
        elif key in SHOWS_OTHERS and shown:
            out[key] = fn(results, window, design, statics, shown=shown)
        else:
            out[key] = fn(results, window, design, statics) if takes_statics else fn(results, window, design)
    return out


# ---------------------------------------------------------------------------------------------------------------
# Text
# ---------------------------------------------------------------------------------------------------------------


def versions() -> dict[str, str]:
    """Versions of the suite and of MuJoCo (imported lazily; "not installed" when absent)."""
    try:
        import mujoco

        mj = str(mujoco.__version__)
    except ImportError:  # pragma: no cover - mujoco is a dependency
        mj = "not installed"
    import numpy
    import scipy

    return {"threering": suite_version(), "mujoco": mj, "numpy": numpy.__version__, "scipy": scipy.__version__}


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "—"
        return f"{v:.5g}"
    return str(v)


def _judged(result: dict) -> list[str]:
    return [x for x in result["sources"] if x != "statics"]


def _shown_columns(result: dict) -> list[str]:
    judged = set(result["sources"]) | {"closed_form"}
    return sorted({x for m in result["metrics"].values() for x in m["values"] if x not in judged})


def _check_summary(m: dict) -> tuple[str, str, str]:
    """(difference between the judged solvers or against the reference, bound, floor) of a metric's checks, as
    text: the worst check (largest scaled error) speaks for the metric."""
    checks = [c for c in m["checks"] if "difference" in c]
    if not checks:
        reasons = {c.get("reason", "") for c in m["checks"]}
        return ("; ".join(sorted(r for r in reasons if r)) or "—"), "—", "—"
    c = max(checks, key=lambda c: c.get("scaled_error", 0.0))
    rel = c.get("relative_difference")
    d = (f"{100 * rel:+.3g}%" if rel is not None and math.isfinite(rel) else f"{c['difference']:+.3g}")
    return f"{c['between'][1]} vs {c['between'][0]}: {d}", f"{c['bound']:.3g}", _fmt(c.get("resolution"))


def metrics_table_rows(result: dict, kind: str | None = None) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the verdict table of one ``kind`` of metric (all when None): metric, unit, the judged
    columns, the reference, the worst check, its bound, the run's floor, verdict."""
    names = _judged(result)
    header = ["metric", "unit", *names, "reference", "worst check", "bound", "floor", "verdict"]
    rows = []
    for key, m in result["metrics"].items():
        if kind is not None and m["kind"] != kind:
            continue
        ref = m["values"].get("closed_form", m["values"].get("statics"))
        diff, bound, floor = _check_summary(m)
        rows.append([key, m["unit"], *[_fmt(m["values"].get(c)) for c in names], _fmt(ref), diff, bound, floor,
                     m["verdict"]])
    return header, rows


def shown_table_rows(result: dict) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of the values of the shown columns (judging nothing) beside the judged ones."""
    names = _judged(result)
    shown = _shown_columns(result)
    header = ["metric", *names, *shown]
    rows = [[key, *[_fmt(m["values"].get(c)) for c in names + shown]] for key, m in result["metrics"].items()
            if any(c in m["values"] for c in shown)]
    return header, rows


def badge_counts(result: dict) -> list[tuple[str, str, int]]:
    """(kind, verdict, count) for the badge, nonzero counts only."""
    return [(kind, v, n) for kind, counts in result["summary"].items() for v, n in counts.items()
            if n and v != "info"]


def resolution_text(result: dict) -> str:
    w = result["window"]
    if w["kind"] != "crank_revolutions" or w["count"] < 2:
        return ("Resolution: not measured (the window holds fewer than two crank revolutions); the dynamic "
                "metrics are n/a. Run the default short run (three revolutions) or --full.")
    return (f"Resolution: measured per run and signal from the order spectrum over the window's {w['count']} "
            f"crank revolutions, in the bins between the crank orders next to each line (what is not periodic: "
            f"solver noise, contact chatter, the end of the start-up); a value within "
            f"{result.get('resolution_factor', M.RESOLUTION_FACTOR):g} x that floor is 'below resolution', and a "
            "check whose bound would admit zero is not counted as a pass.")


def _variant_lines(result: dict, meta: dict) -> list[str]:
    """Which lumped variant is judged and which columns are shown only."""
    what = {"free": "13 DOF, the support crank turned by the plates: the mechanism of the paper's Table 3, as in "
                    "MuJoCo and the statics",
            "prescribed": "both cranks prescribed: the paper's 12-DOF model"}
    variant = meta.get("lumped_support_crank")
    lines = []
    contact = {e.name: f"the {e.name} contact: {e.description}" for e in contacts.CONTACTS}
    mesh = {"ltca": "the LTCA's tooth pairs evaluated at the state (the involute contact's law)",
            "ltca_linear": "the LTCA linearised about the load along the line of action",
            "harmonic": "Table 2 mesh k_m with the assumed Eq. 9 ripple", "constant": "Table 2 mesh k_m",
            "ishikawa": "Ishikawa mesh shape scaled to k_m"}
    if variant:
        judged_mesh = mesh.get(meta.get("lumped_stiffness_model"), "")
        lines.append(f"Judged lumped column: support crank {variant['judged']} ({what[variant['judged']]})"
                     + (f"; {judged_mesh}." if judged_mesh else "."))
    if meta.get("mbsim_contact") in contact:
        step = meta.get("mbsim_timestep_s")
        lines.append(f"Judged MuJoCo column: {contact[meta['mbsim_contact']]}"
                     + (f", timestep {step:g} s." if step is not None and math.isfinite(step) else "."))
    shown = []
    for name, info in result.get("shown_results", {}).items():
        crank, model = info.get("lumped_support_crank"), info.get("contact_model")
        stiff = mesh.get(info.get("lumped_stiffness_model"), "")
        shown.append(f"{name} ({what[crank]}{'; ' + stiff if stiff else ''})" if crank in what
                     else f"{name} ({contact[model]})" if model in contact else name)
    for name in result.get("shown_statics", {}):
        shown.append(f"{name} (the statics with the support crank held)" if name == "statics_held" else name)
    if shown:
        lines.append(f"Shown only, judging nothing: {'; '.join(shown)}.")
    return lines


def _intro_lines(result: dict, meta: dict) -> list[str]:
    w = result["window"]
    return [
        f"Judged sources: {', '.join(result['sources'])}. Suite {meta['versions']['threering']}, "
        f"MuJoCo {meta['versions']['mujoco']}.",
        f"Case: {meta['case_description']} (input {meta['case']['input_speed_rpm']:.6g} r/min, load "
        f"{meta['case']['load_torque_N_m']:.6g} N m, duration {meta['case']['duration_s']:.6g} s, ramp "
        f"{meta['case']['ramp_time_s']:.6g} s).",
        f"Steady window: {w['start_s']:.4f}-{w['end_s']:.4f} s = {w['count']} {w['kind'].replace('_', ' ')} "
        f"(ramp {w['ramp_s']:g} s + settle {w['settle_s']:g} s), mesh frequency {w['mesh_frequency_hz']:.2f} Hz, "
        f"{w['samples']} samples.",
        f"Closed-form mean mesh force T / (N r_b1) = {result['closed_form_mean_mesh_force_N']:.2f} N.",
        *_variant_lines(result, meta),
        resolution_text(result),
        "How to read this report and why the tolerances are what they are: docs/comparison.md.",
    ]


def _kind_notes(result: dict, kind: str) -> list[tuple[str, str]]:
    fams = []
    for m in result["metrics"].values():
        if m["kind"] == kind and m["family"] not in fams:
            fams.append(m["family"])
    return [(f, result.get("notes", {})[f]) for f in fams if f in result.get("notes", {})]


def render_markdown(result: dict, *, meta: dict, figures: list[tuple[str, str]]) -> str:
    counts = "; ".join(f"{kind.replace('_', '-')}: " + ", ".join(f"{n} {v}" for k, v, n in badge_counts(result)
                                                                 if k == kind)
                       for kind in result["summary"])
    lines = [
        f"# Comparison report: {meta['design']['name']}, case {meta['case_name']}",
        "",
        f"**Verdict: {result['verdict'].upper()}** ({counts})",
        "",
        *_intro_lines(result, meta),
        "",
    ]
    for kind, text in result.get("kinds", {}).items():
        header, rows = metrics_table_rows(result, kind)
        if not rows:
            continue
        lines += [f"## {kind.replace('_', '-').capitalize()} metrics", "", f"*{text}.*", "",
                  "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(c.replace("|", "/") for c in r) + " |" for r in rows]
        notes = _kind_notes(result, kind)
        if notes:
            lines += ["", *[f"- `{fam}`: {text}" for fam, text in notes]]
        lines.append("")
    header, rows = shown_table_rows(result)
    if rows:
        lines += ["## Shown beside, judging nothing", "", "| " + " | ".join(header) + " |",
                  "|" + "---|" * len(header), *["| " + " | ".join(r) + " |" for r in rows], ""]
    lines += ["## Figures", ""]
    notes = {FIGURES[k][0]: v for k, v in FIGURE_NOTES.items()}
    for title, rel in figures:
        lines += [f"### {title}", "", *([notes[title], ""] if title in notes else []), f"![{title}]({rel})", ""]
    return "\n".join(lines) + "\n"


VERDICT_COLOURS = {"pass": "#cdebcd", "fail": "#f4c4c4", "below resolution": "#f3e6b8", "n/a": "#e4e4e4",
                   "info": "#e3ebf7"}


def _html_table(header: list[str], rows: list[list[str]], *, verdict_col: bool) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = []
    for r in rows:
        cells = r[:-1] if verdict_col else r
        tds = "".join(f"<td>{html.escape(c)}</td>" for c in cells)
        if verdict_col:
            tds += f"<td style='background:{VERDICT_COLOURS.get(r[-1], '#fff')}'><b>{html.escape(r[-1])}</b></td>"
        body.append(f"<tr>{tds}</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def render_html(result: dict, *, meta: dict, figures: list[tuple[str, bytes]]) -> str:
    title = f"Comparison report: {meta['design']['name']}, case {meta['case_name']}"
    verdict = result["verdict"]
    pills = []
    for kind, counts in result["summary"].items():
        parts = "".join(f"<span class='pill' style='background:{VERDICT_COLOURS[v]}'>{n} {html.escape(v)}</span>"
                        for v, n in counts.items() if n and v != "info")
        pills.append(f"<div class='kind'><b>{html.escape(kind.replace('_', '-'))}</b> {parts or 'none judged'}"
                     "</div>")
    badge = (f"<div class='badge' style='border-color:{'#b03030' if verdict == 'fail' else '#2f7d2f'}'>"
             f"<div class='big' style='background:{'#b03030' if verdict == 'fail' else '#2f7d2f'}'>"
             f"{html.escape(verdict.upper())}</div><div>{''.join(pills)}</div></div>")
    intro = "".join(f"<p>{html.escape(line)}</p>" for line in _intro_lines(result, meta))
    sections = []
    for kind, text in result.get("kinds", {}).items():
        header, rows = metrics_table_rows(result, kind)
        if not rows:
            continue
        notes = "".join(f"<li><code>{html.escape(f)}</code>: {html.escape(t)}</li>" for f, t in _kind_notes(result,
                                                                                                            kind))
        sections.append(f"<h2>{html.escape(kind.replace('_', '-').capitalize())} metrics</h2>"
                        f"<p class='kinddesc'>{html.escape(text)}.</p>{_html_table(header, rows, verdict_col=True)}"
                        + (f"<ul class='notes'>{notes}</ul>" if notes else ""))
    header, rows = shown_table_rows(result)
    if rows:
        sections.append("<h2>Shown beside, judging nothing</h2>" + _html_table(header, rows, verdict_col=False))
    notes = {FIGURES[k][0]: v for k, v in FIGURE_NOTES.items()}
    figs = "".join(
        f"<h3>{html.escape(t)}</h3>" + (f"<p class='kinddesc'>{html.escape(notes[t])}</p>" if t in notes else "")
        + f"<img alt='{html.escape(t)}' style='max-width:100%' "
        f"src='data:image/png;base64,{base64.b64encode(png).decode()}'/>"
        for t, png in figures
    )
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>" + html.escape(title) + "</title>"
        "<style>body{font-family:sans-serif;max-width:1300px;margin:1em auto;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #bbb;padding:2px 6px}"
        "th{background:#f0f0f0}td:nth-child(n+3){text-align:right;font-variant-numeric:tabular-nums}"
        ".badge{display:flex;gap:1em;align-items:center;border:3px solid;border-radius:8px;padding:.6em;"
        "margin:.5em 0 1em}.big{color:#fff;font-size:28px;font-weight:bold;padding:.3em .7em;border-radius:6px}"
        ".pill{display:inline-block;border-radius:10px;padding:1px 8px;margin:0 3px;font-size:13px}"
        ".kind{margin:3px 0}.kinddesc{font-style:italic;color:#555}.notes{font-size:13px;color:#333}"
        "p{margin:.3em 0}</style></head><body>"
        f"<h1>{html.escape(title)}</h1>{badge}{intro}{''.join(sections)}<h2>Figures</h2>{figs}"
        "</body></html>\n"
    )


def _png(fig: plt.Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()


def report_meta(design, case, case_name: str) -> dict:
    """Design, case and versions block of metrics.json."""
    from reducer.units import rad_per_s_to_rpm

    return {
        "design": {"name": design.name, "path": str(design.path or ""), "sha256": design_hash(design),
                   "source": design.source},
        "case_name": case_name,
        "case_description": case.description,
        "case": {
            "input_speed_rad_per_s": case.input_speed_rad_per_s,
            "input_speed_rpm": rad_per_s_to_rpm(case.input_speed_rad_per_s),
            "load_torque_N_m": case.load_torque_N_m,
            "duration_s": case.duration_s,
            "ramp_time_s": case.ramp_time_s,
            "gravity_m_per_s2": case.gravity_m_per_s2,
            "friction_coefficient": case.friction_coefficient,
        },
        "versions": versions(),
    }


def write_report(out_dir, *, results: dict, design, case, case_name: str, statics=None, comparison=None,
                 extra_meta: dict | None = None, shown: dict | None = None, csv: bool = False,
                 speed_unit: str = "rpm") -> Path:
    """Write the report files into ``out_dir`` and return the path of ``report.html``.

    ``out_dir``: an :class:`reducer.io.OutputDir` (the command's, holding its lock) or a path (an OutputDir is
    made for it). Only the report's own files are written (``report.html``, ``report.md``, ``metrics.json``,
    ``figures/*.png``), each atomically; any other file in the folder is left alone, and a file of the same
    name that threering did not write there is refused, not overwritten. ``results`` maps solver name ->
    result dataset (one or two); ``comparison`` is the dict of :func:`comparison.metrics.compare` (computed
    here when None). ``shown`` (name -> dataset): results that judge nothing (the comparison's
    ``shown_results``), drawn in grey where useful. ``csv``: also every run's time histories as
    ``csv/<column>.csv`` (:func:`reducer.results.export_csv`); ``speed_unit`` of the output-speed figure ("rpm":
    r/min and rad/s², or "deg/s").
    """
    from reducer.io import OutputDir

    if not isinstance(out_dir, OutputDir):
        with OutputDir(out_dir, command="compare") as out:
            return write_report(out, results=results, design=design, case=case, case_name=case_name,
                                statics=statics, comparison=comparison, extra_meta=extra_meta, shown=shown,
                                csv=csv, speed_unit=speed_unit)
    out = out_dir
    ds_list = list(results.values())
    if comparison is None:
        comparison = M.compare(ds_list[0], ds_list[1] if len(ds_list) > 1 else None, statics, design=design)
    window = M.steady_window(ds_list, design, settle_s=comparison["window"]["settle_s"])
    meta = report_meta(design, case, case_name)
    meta.update(extra_meta or {})
    figs = all_figures(results, window, design, statics, shown=shown, speed_unit=speed_unit)
    pngs = [(FIGURES[k][0], k, _png(f)) for k, f in figs.items()]
    payload = {**comparison, **meta}  # the design and case blocks of meta replace the short ones
    names = ["report.html", "report.md", "metrics.json", *(f"figures/{k}.png" for _, k, _ in pngs)]
    columns = {**results, **(shown or {})}
    if csv:
        names += [f"csv/{column}.csv" for column in columns]  # column names come from comparison.columns
    for name in names:
        out.path(name)  # refuse a foreign file before anything is written
    with out.transaction():  # the files of this result move into place together
        for _, key, png in pngs:
            out.write_bytes(f"figures/{key}.png", png)
        out.write_text("metrics.json", M.to_json(payload))
        if csv:
            from reducer.results import export_csv

            for column, ds in columns.items():
                out.save(f"csv/{column}.csv", lambda path, ds=ds: export_csv(ds, path))
        md = render_markdown(comparison, meta=meta, figures=[(t, f"figures/{k}.png") for t, k, _ in pngs])
        out.write_text("report.md", md)
        out.write_text("report.html", render_html(comparison, meta=meta, figures=[(t, p) for t, _, p in pngs]))
        out.prune()  # figures an earlier report of this folder had and this one has not
    log.info("report written to %s", out.root)
    return out.root / "report.html"
