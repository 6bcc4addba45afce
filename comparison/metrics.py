"""Metrics and verdicts of the cross-check: pure functions of result datasets (:mod:`reducer.results`).

:func:`compare` takes the results of two solvers (the judged lumped column and the judged MuJoCo column of
:mod:`comparison.columns`), the quasi-static reference of :mod:`comparison.statics` and the closed forms, cuts
the same steady window out of both, and returns a JSON-ready dict (``metrics.json``). Every judged metric
(:data:`METRICS`) has a *kind* (:data:`KINDS`):

``invariant``
    forced by statics or kinematics (mean mesh force T / (N r_b1), mean load share 1, total mesh torque T, mean
    output speed = the tooth ratio): each solver against the closed form, a check of its bookkeeping;
``quasi_static``
    crank-order load sharing, bearing loads, support-crank lag, loaded static transmission error: set by the
    stiffnesses under the slowly turning load, the solvers against each other and against the statics;
``dynamic``
    the mesh band (lines k f_m +- j f_c, k <= 3, |j| <= 3; :mod:`reducer.spectral`) of the mesh force per
    plate, of the output speed and acceleration and of the loaded transmission error: solver against solver.

Every statistic is taken on a crank-angle-uniform resampling over the window's whole revolutions, with its
measured floor (the between-crank-order bins next to it). :func:`judge` never passes a value that zero would
pass: where both values are within :data:`RESOLUTION_FACTOR` x the floor, or the bound would reach the larger
value, the verdict is ``below resolution``. Tolerances and the reasons for them: ``docs/comparison.md``.

Steady window: from ``ramp_time + settle_s`` to the end of the shorter run, trimmed at its start to a
whole number of crank revolutions (so that cycle means are exact and crank orders are DFT bins); when less
than one revolution is left, to a whole number of mesh cycles (then nothing dynamic is judged).

:func:`solver_statistics` and :func:`statics_statistics` are the older per-run statistics on the same window
(RMS, peak-to-peak, exact mesh-order lines) that the sweep uses; they are not judged.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass

import numpy as np

from reducer import spectral
from reducer.errors import SolverError
from reducer.gears import InternalPair
from reducer.kinematics import mesh_frequency_hz, speed_ratio
from reducer.steady import whole_periods

SCHEMA_VERSION = "threering.compare/2"
DEFAULT_SETTLE_S = 0.02
DEFAULT_HARMONICS = 3
DEFAULT_WINDOW_REVOLUTIONS = 3  # the short run of `threering compare`: whole crank revolutions in the window


def within(value, reference, bound, *, angle: bool = False) -> bool:
    """True when ``|value - reference| <= bound`` (angles: the difference wrapped to (-pi, pi]), and False whenever
    any of the three is not a finite number or the bound is negative: the one comparison of every verdict of the
    suite (``compare``'s checks, ``regress``'s goldens, the Monte Carlo samples' statistics), so that no verdict can
    pass on NaN or infinity (a comparison with NaN is false both ways: ``not (d > bound)`` would pass it)."""
    try:
        v, r, b = float(value), float(reference), float(bound)
    except (TypeError, ValueError):
        return False
    if not (math.isfinite(v) and math.isfinite(r) and math.isfinite(b)) or b < 0:
        return False
    diff = v - r
    if angle:
        diff = (diff + math.pi) % (2 * math.pi) - math.pi
    return abs(diff) <= b


def non_finite(values: dict) -> list[str]:
    """The keys of ``values`` whose value is not a finite number (NaN, infinity, None, text)."""
    out = []
    for key, v in values.items():
        try:
            ok = not isinstance(v, bool) and math.isfinite(float(v))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            out.append(key)
    return out


@dataclass(frozen=True)
class Tolerance:
    """Pass when ``|b - a| <= atol + rtol * |a|`` (``a`` is the reference of the check).

    ``atol_of_mean_force`` adds that fraction of the closed-form mean mesh force T / (N r_b1) to ``atol``:
    a noise floor for quantities that can be nearly zero (ripple of a constant-stiffness mesh).
    """

    rtol: float = 0.0
    atol: float = 0.0
    atol_of_mean_force: float = 0.0
    angle: bool = False  # differences wrapped to (-pi, pi]

    def absolute(self, mean_force: float) -> float:
        return self.atol + self.atol_of_mean_force * mean_force




# ---------------------------------------------------------------------------------------------------------------
# Window and resampling
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Window:
    """The steady window shared by the compared results."""

    start_s: float
    end_s: float
    kind: str  # "crank_revolutions" or "mesh_cycles"
    count: int
    time: np.ndarray  # uniform grid (n,), end excluded, so a whole number of periods is covered
    crank_frequency_hz: float
    mesh_frequency_hz: float
    settle_s: float
    ramp_s: float

    def as_dict(self) -> dict[str, object]:
        return {
            "start_s": self.start_s,
            "end_s": self.end_s,
            "kind": self.kind,
            "count": self.count,
            "samples": int(self.time.size),
            "dt_s": float(self.time[1] - self.time[0]),
            "crank_frequency_hz": self.crank_frequency_hz,
            "mesh_frequency_hz": self.mesh_frequency_hz,
            "settle_s": self.settle_s,
            "ramp_s": self.ramp_s,
        }


def design_of(ds):
    """The design a result was computed for, rebuilt from its ``design_toml`` attribute."""
    from reducer.design import design_from_dict

    text = ds.attrs.get("design_toml", "")
    if not text:
        raise SolverError(f"result of solver {ds.attrs.get('solver')!r} carries no design_toml; pass design=")
    return design_from_dict(tomllib.loads(text))


def steady_window(results, design, *, settle_s: float = DEFAULT_SETTLE_S) -> Window:
    """Cut the common steady window of ``results`` (a list of datasets) as described in the module docstring."""
    ramp = max(float(ds.attrs.get("case_ramp_time_s", 0.0)) for ds in results)
    t_start = ramp + settle_s
    t_end = min(float(ds["time"].values[-1]) for ds in results)
    t_first = max(float(ds["time"].values[0]) for ds in results)
    t_start = max(t_start, t_first)
    ref = results[0]
    t, theta = ref["time"].values, ref["crank_angle"].values
    if t_end <= t_start:
        raise SolverError(
            f"run too short for a steady window: it ends at {t_end:g} s, before ramp + settle = {t_start:g} s; "
            "increase the duration"
        )
    th0, th1 = np.interp([t_start, t_end], t, theta)
    kind, count, period_angle = whole_periods(th1 - th0, design.plate_gear.teeth)  # the one rule
    if count < 1:
        raise SolverError(
            f"run too short: the steady window {t_start:g}-{t_end:g} s holds less than one mesh cycle; "
            "increase the duration"
        )
    th_start = th1 - count * period_angle
    start = float(np.interp(th_start, theta, t))
    dts = [float(np.median(np.diff(ds["time"].values))) for ds in results]
    dt = min(dts)
    n = max(int(round((t_end - start) / dt)), 8)
    grid = start + (t_end - start) * np.arange(n) / n
    omega = (th1 - th_start) / (t_end - start)
    return Window(
        start_s=start, end_s=t_end, kind=kind, count=count, time=grid,
        crank_frequency_hz=float(omega / (2 * math.pi)), mesh_frequency_hz=float(mesh_frequency_hz(design, omega)),
        settle_s=settle_s, ramp_s=ramp,
    )


def resample(ds, name: str, grid: np.ndarray) -> np.ndarray | None:
    """Variable ``name`` of ``ds`` linearly interpolated onto ``grid``; time first, (n, ...); None if absent."""
    if name not in ds:
        return None
    var = ds[name]
    other = [d for d in var.dims if d != "time"]
    values = var.transpose("time", *other).values
    t = ds["time"].values
    flat = values.reshape(values.shape[0], -1)
    out = np.column_stack([np.interp(grid, t, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape((grid.size, *values.shape[1:]))


# ---------------------------------------------------------------------------------------------------------------
# Statistics of one signal
# ---------------------------------------------------------------------------------------------------------------


def harmonic(x: np.ndarray, t: np.ndarray, frequency_hz: float) -> complex:
    """Complex amplitude c of ``x ~ Re(c exp(i 2 pi f t))`` by projection over the uniform grid ``t``.

    Exact for a component at ``f`` when the grid spans a whole number of its periods; ``|c|`` is the
    amplitude (half the peak-to-peak of a pure sine) and ``arg c`` its phase at t = 0.
    """
    return complex(2.0 * np.mean(x * np.exp(-2j * math.pi * frequency_hz * t)))


def signal_stats(x: np.ndarray, t: np.ndarray, *, mesh_hz: float, crank_hz: float | None,
                 harmonics: int) -> dict[str, object]:
    """Mean, RMS of the varying part, peak-to-peak and harmonic amplitudes of one signal on the window."""
    mean = float(np.mean(x))
    varying = x - mean
    out: dict[str, object] = {
        "mean": mean,
        "rms_varying": float(np.sqrt(np.mean(varying**2))),
        "pp": float(np.ptp(x)),
        "rms_mesh_band": mesh_band_rms(varying, t, mesh_hz=mesh_hz),
    }
    for k in range(1, harmonics + 1):
        c = harmonic(varying, t, k * mesh_hz)
        out[f"mesh_order_{k}"] = abs(c)
        out[f"mesh_order_{k}_complex"] = c
    if crank_hz is not None:
        out["crank_order_1"] = abs(harmonic(varying, t, crank_hz))
    return out


def mesh_band_rms(x: np.ndarray, t: np.ndarray, *, mesh_hz: float) -> float:
    """RMS of the part of ``x`` at frequencies >= f_m / 2: the mesh band, with the crank orders removed.

    The uniform window ``t`` spans whole periods, so the DFT separates the bands without leakage (Parseval).
    """
    n = x.size
    c = np.fft.rfft(x - np.mean(x))
    f = np.fft.rfftfreq(n, float(t[1] - t[0]))
    weight = np.full(f.size, 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    band = f >= 0.5 * mesh_hz
    return float(np.sqrt(np.sum(weight[band] * np.abs(c[band]) ** 2)) / n)


def spectrum(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of the varying part: (frequencies (m,) [Hz], amplitudes (m,))."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    n = x.size
    amp = np.abs(np.fft.rfft(x)) * 2.0 / n
    return np.fft.rfftfreq(n, dt), amp


# ---------------------------------------------------------------------------------------------------------------
# Per-solver statistics (also used by comparison.regress)
# ---------------------------------------------------------------------------------------------------------------


def solver_statistics(ds, design, window: Window, *, harmonics: int = DEFAULT_HARMONICS) -> dict[str, float]:
    """Every statistic of one result on ``window``, flat dict keyed by the stable metric names."""
    t = window.time
    crank_hz = window.crank_frequency_hz if window.kind == "crank_revolutions" else None
    n = design.layout.n_plates
    out: dict[str, float] = {}
    w = resample(ds, "output_speed", t)
    out["output_speed.mean"] = float(np.mean(w))
    out["output_speed.ripple_rms"] = float(np.sqrt(np.mean((w - w.mean()) ** 2)))
    out["output_speed.ripple_pp"] = float(np.ptp(w))
    acc = resample(ds, "output_acceleration", t)
    if acc is not None:
        out["output_acceleration.rms"] = float(np.sqrt(np.mean(acc**2)))
    f = resample(ds, "mesh_force", t)
    c0 = None
    for i in range(n):
        s = signal_stats(f[:, i], t, mesh_hz=window.mesh_frequency_hz, crank_hz=crank_hz, harmonics=harmonics)
        p = f"n{i + 1}"
        orders = [f"mesh_order_{k}" for k in range(1, harmonics + 1)]
        for key in ("mean", "rms_varying", "rms_mesh_band", "pp", *orders):
            out[f"mesh_force.{key}.{p}"] = float(s[key])
        if crank_hz is not None:
            out[f"mesh_force.crank_order_1.{p}"] = float(s["crank_order_1"])
        c = s["mesh_order_1_complex"]
        if i == 0:
            c0 = c
        else:
            out[f"mesh_force.phase.{p}"] = float(np.angle(c / c0)) if abs(c0) > 0 and abs(c) > 0 else float("nan")
            out[f"_amplitude_for_phase.{p}"] = float(min(abs(c), abs(c0)))
    total = f.sum(axis=1)
    share = n * f / np.where(total[:, None] == 0, np.nan, total[:, None])
    for i in range(n):
        out[f"load_sharing.mean.n{i + 1}"] = float(np.nanmean(share[:, i]))
    out["load_sharing.max"] = float(np.nanmax(share))
    torque = resample(ds, "mesh_torque", t)
    if torque is not None:
        out["mesh_torque.total_mean"] = float(-np.mean(torque.sum(axis=1)))
    if "support_crank_angle" in ds:
        out["support_crank.mean_deviation"] = float(np.mean(resample(ds, "support_crank_angle", t)
                                                            - resample(ds, "crank_angle", t)))
    if "bearing_force" in ds:
        labels = [str(b) for b in ds["bearing"].values]
        bf = resample(ds, "bearing_force", t)  # (n, bearing, 2)
        for j, label in enumerate(labels):
            out[f"bearing.mean_load.{label}"] = float(np.mean(np.linalg.norm(bf[:, j, :], axis=-1)))
    return out


def statics_statistics(statics, design) -> dict[str, float]:
    """The statics column: the same stable keys, where the quasi-static model defines the quantity."""
    n = design.layout.n_plates
    out: dict[str, float] = {}
    theta = statics.crank_angle
    for i in range(n):
        p = f"n{i + 1}"
        out[f"mesh_force.mean.{p}"] = float(statics.mean_mesh_force[i])
        var = statics.mesh_force_variation[:, i]
        out[f"mesh_force.crank_order_1.{p}"] = float(abs(2.0 * np.mean(var * np.exp(-1j * theta))))
        out[f"load_sharing.mean.{p}"] = float(statics.load_sharing[:, i].mean())
        if i > 0:
            z1 = design.output_gear.teeth
            expected = (z1 * 2 * math.pi * i / n + math.pi) % (2 * math.pi) - math.pi
            out[f"mesh_force.phase.{p}"] = float(expected)
    out["load_sharing.max"] = float(statics.load_sharing.max())
    out["mesh_torque.total_mean"] = float(statics.load_torque)
    out["support_crank.mean_deviation"] = float(np.mean(statics.displacement[:, -1]))  # theta_s (0 when held)
    for label, value in statics.mean_bearing_load().items():
        out[f"bearing.mean_load.{label}"] = value
    return out


# ---------------------------------------------------------------------------------------------------------------
# Order statistics on whole crank revolutions: the judged metrics, each with its measured floor
# ---------------------------------------------------------------------------------------------------------------

KINDS: dict[str, str] = {
    "invariant": "forced by statics or kinematics (torque balance, cyclic symmetry, the tooth ratio): each solver "
    "checked against the closed form, a consistency check of its bookkeeping, not agreement of two models",
    "quasi_static": "set by the stiffnesses under the slowly turning load (crank-order load sharing, bearing "
    "loads, support-crank lag, loaded static transmission error): each solver against the other and the statics",
    "dynamic": "the mesh-frequency response (mesh band of the mesh force, of the output speed and acceleration "
    "and of the loaded transmission error): the two solvers against each other",
}
VERDICTS = ("pass", "fail", "below resolution", "n/a")
RESOLUTION_FACTOR = 3.0  # a value is resolved when it exceeds this multiple of the run's measured floor


@dataclass(frozen=True)
class GuardLimits:
    """The guard of a metric in the regression statistics (:mod:`comparison.regress`), in code and not in the golden
    file: ``floor`` the smallest relative tolerance (round-off and library versions of a deterministic solver;
    angles: rad), ``cap`` the largest relative tolerance (angles: rad) that any golden file may claim. A golden's
    bound is min(atol + rtol |g|, cap |g|) (angles: min(atol, cap)), so that a file edited or regenerated with a huge
    tolerance cannot switch the guard off; every cap is below the relative change that a 5% stiffer mesh makes in
    that family (docs/comparison.md, "Regression statistics")."""

    floor: float
    cap: float


@dataclass(frozen=True)
class MetricSpec:
    """One judged metric family, all of it: its kind, description and unit, tolerance, the closed form or statics
    reference, and its guard decision in the goldens (``guard``: :class:`GuardLimits`, or a sentence saying why the
    goldens do not guard it; tests/comparison/test_regress.py fails while it is None)."""

    kind: str
    description: str
    unit: str
    tolerance: Tolerance
    reference: str | None = None  # "closed_form", "statics" or None (solver against solver only)
    guard: GuardLimits | str | None = None


# The judged metrics, their tolerances (docs/comparison.md, "Tolerances and why"; never widen one to make a check
# pass) and their guards. Keys are families: per plate ".n1", per bearing ".output", ".n1_input", ...
_MEAN_GUARD = GuardLimits(1e-6, 1e-4)
_BAND_GUARD = GuardLimits(1e-4, 0.02)
METRICS: dict[str, MetricSpec] = {
    "output_speed.mean": MetricSpec("invariant", "mean output speed (closed form: the tooth ratio x the mean "
                                    "crank speed)", "rad/s", Tolerance(rtol=1e-3), "closed_form", _MEAN_GUARD),
    "mesh_force.mean": MetricSpec("invariant", "mean mesh force (closed form: T / (N r_b1), torque balance and "
                                  "cyclic symmetry)", "N", Tolerance(rtol=1e-3), "closed_form", _MEAN_GUARD),
    "load_sharing.mean": MetricSpec("invariant", "mean load-sharing ratio N F_i / sum F (closed form: 1, cyclic "
                                    "symmetry)", "1", Tolerance(atol=1e-3), "closed_form",
                                    "not guarded: N F_i / sum F of the guarded mesh_force.mean of every plate"),
    "mesh_torque.total_mean": MetricSpec("invariant", "mean driving torque of all meshes on the output (closed "
                                         "form: the load torque)", "N m", Tolerance(rtol=1e-3), "closed_form",
                                         "not guarded: r_b1 times the sum of the guarded mesh_force.mean"),
    "mesh_force.crank_order_1": MetricSpec("quasi_static", "crank-order load sharing: amplitude of the mesh force "
                                           "at the crank frequency", "N", Tolerance(rtol=0.15), "statics",
                                           GuardLimits(1e-5, 3e-3)),
    "bearing.mean_load": MetricSpec("quasi_static", "mean magnitude of the bearing force", "N",
                                    Tolerance(rtol=0.05), "statics", GuardLimits(1e-6, 1e-3)),
    "support_crank.mean_deviation": MetricSpec("quasi_static", "mean angle of the support crank behind the input "
                                               "crank", "rad", Tolerance(rtol=0.02), "statics",
                                               GuardLimits(1e-6, 1e-3)),
    "transmission_error.mean": MetricSpec("quasi_static", "loaded static transmission error r_b1 (theta_w - i "
                                          "theta_c), mean", "m", Tolerance(rtol=0.02), "statics",
                                          GuardLimits(1e-6, 2e-3)),
    "mesh_force.mesh_band": MetricSpec("dynamic", "mesh-band amplitude of the mesh force (lines k f_m +- j f_c, "
                                       "k <= 3, |j| <= 3, root-sum-square)", "N", Tolerance(rtol=0.15), None,
                                       _BAND_GUARD),
    "output_speed.ripple_mesh_band": MetricSpec("dynamic", "output-speed ripple in the mesh band (amplitude, as "
                                                "mesh_band)", "rad/s", Tolerance(rtol=0.15), None, _BAND_GUARD),
    "output_acceleration.mesh_band": MetricSpec("dynamic", "output angular acceleration in the mesh band "
                                                "(amplitude, as mesh_band)", "rad/s^2", Tolerance(rtol=0.15), None,
                                                _BAND_GUARD),
    "transmission_error.mesh_band": MetricSpec("dynamic", "loaded transmission error in the mesh band (amplitude, "
                                               "as mesh_band)", "m", Tolerance(rtol=0.15), None, _BAND_GUARD),
}
# the tolerances of the judged metrics by family (also the keys ``tolerances=`` of :func:`compare` overrides)
TOLERANCES: dict[str, Tolerance] = {k: v.tolerance for k, v in METRICS.items()}


def column_description(family: str, of: str = "") -> str:
    """The description of a table column that holds metric ``family`` (of a plate or bearing ``of``), from its
    :data:`METRICS` entry: what the sweep's and the Monte Carlo study's tables say of a judged metric."""
    spec = METRICS[family]
    return f"{spec.description}{' of ' + of if of else ''}, {spec.unit} (metric {family})"


def family(key: str) -> str:
    """The metric family of a statistic key: ``mesh_force.mean.n2`` -> ``mesh_force.mean``."""
    parts = key.split(".")
    if parts[0] in ("mesh_force", "load_sharing", "bearing") and len(parts) >= 3:
        return ".".join(parts[:2])
    return key


def _family(key: str) -> str:  # the family of the older statistics of :func:`solver_statistics` (regress)
    parts = key.split(".")
    if parts[0] == "mesh_force" and parts[1].startswith("mesh_order_"):
        return "mesh_force.mesh_order_1" if parts[1] == "mesh_order_1" else "mesh_force.mesh_order_n"
    return family(key)


def _raw_on_window(ds, name: str, window: Window, n_rev: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Variable ``name`` (time first) resampled uniformly in crank angle over the window's ``n_rev`` whole
    revolutions ending at its end (from the result's own samples, not the shared time grid)."""
    if name not in ds:
        return None
    t = ds["time"].values
    theta = ds["crank_angle"].values
    var = ds[name]
    values = var.transpose("time", *[d for d in var.dims if d != "time"]).values
    end = float(np.interp(window.end_s, t, theta))
    keep = (t >= window.start_s - 2 * (t[1] - t[0])) & (t <= window.end_s + 2 * (t[1] - t[0]))
    _, x, _ = spectral.resample_in_angle(values[keep], theta[keep], n_rev=n_rev, end=end)
    return x, theta[keep]


def order_statistics(ds, design, window: Window, *, statics_only: bool = False) -> tuple[dict, dict, dict]:
    """The judged statistics of one result on ``window``: (values, floors, details), keyed by the metric keys.

    Every statistic is computed on a crank-angle-uniform resampling over the window's whole revolutions
    (:mod:`reducer.spectral`). ``floors`` is the measured resolution of each: for a band or a line the
    between-line floor next to it; for a mean the amplitude of the slowest between-line bin (order 1 / n_rev:
    the drift over the window). NaN when the window holds fewer than two revolutions. ``details`` holds the
    mesh band per mesh order k (shown in the report, not judged).
    """
    values: dict[str, float] = {}
    floors: dict[str, float] = {}
    details: dict[str, object] = {}
    if window.kind != "crank_revolutions":
        return values, floors, details
    n_rev = window.count
    q_m = float(design.plate_gear.teeth)  # the mesh frequency in crank orders (reducer.kinematics)
    nan = float("nan")

    def mean_of(key: str, x: np.ndarray) -> None:
        values[key] = float(np.mean(x))
        floors[key] = float(spectral.line_amplitudes(x, n_rev, [1.0 / n_rev])[0]) if n_rev >= 2 else nan

    def band_of(key: str, x: np.ndarray) -> None:
        mb = spectral.mesh_band(x, n_rev, q_m)
        values[key] = mb.amplitude
        floors[key] = mb.floor
        details[key] = {"per_mesh_order": list(mb.per_order)}

    n = design.layout.n_plates
    rb1 = InternalPair.from_design(design).base_radius1
    w = _raw_on_window(ds, "output_speed", window, n_rev)[0].reshape(-1)
    mean_of("output_speed.mean", w)
    band_of("output_speed.ripple_mesh_band", w)
    acc = _raw_on_window(ds, "output_acceleration", window, n_rev)
    if acc is not None:
        band_of("output_acceleration.mesh_band", acc[0].reshape(-1))
    f = _raw_on_window(ds, "mesh_force", window, n_rev)[0]
    total = f.sum(axis=1)
    share = n * f / np.where(total[:, None] == 0, np.nan, total[:, None])
    for i in range(n):
        p = f"n{i + 1}"
        mean_of(f"mesh_force.mean.{p}", f[:, i])
        amp, fl = spectral.line_with_floor(f[:, i], n_rev, 1.0)
        values[f"mesh_force.crank_order_1.{p}"], floors[f"mesh_force.crank_order_1.{p}"] = amp, fl
        band_of(f"mesh_force.mesh_band.{p}", f[:, i])
        mean_of(f"load_sharing.mean.{p}", share[:, i])
    torque = _raw_on_window(ds, "mesh_torque", window, n_rev)
    if torque is not None:
        mean_of("mesh_torque.total_mean", -torque[0].sum(axis=1))
    if "support_crank_angle" in ds:
        sc = _raw_on_window(ds, "support_crank_angle", window, n_rev)[0].reshape(-1)
        th = _raw_on_window(ds, "crank_angle", window, n_rev)[0].reshape(-1)
        mean_of("support_crank.mean_deviation", sc - th)
    if "output_angle" in ds:
        out = _raw_on_window(ds, "output_angle", window, n_rev)[0].reshape(-1)
        th = _raw_on_window(ds, "crank_angle", window, n_rev)[0].reshape(-1)
        te = rb1 * (out - speed_ratio(design) * th)
        mean_of("transmission_error.mean", te)
        band_of("transmission_error.mesh_band", te)
    if "bearing_force" in ds:
        labels = [str(b) for b in ds["bearing"].values]
        bf = _raw_on_window(ds, "bearing_force", window, n_rev)[0]
        for j, label in enumerate(labels):
            mean_of(f"bearing.mean_load.{label}", np.linalg.norm(bf[:, j, :], axis=-1))
    return values, floors, details


def statics_values(statics, design) -> dict[str, float]:
    """The statics column on the judged metric keys where the quasi-static model defines them."""
    old = statics_statistics(statics, design)
    out = {k: v for k, v in old.items() if family(k) in METRICS}
    out["transmission_error.mean"] = float(statics.base_radius_output * np.mean(statics.displacement[:, 2]))
    return out


def closed_form_values(design, load_torque: float, crank_hz: float) -> dict[str, float]:
    """The closed forms of the invariants: T / (N r_b1), share 1, the load torque, the kinematic speed."""
    n = design.layout.n_plates
    rb1 = InternalPair.from_design(design).base_radius1
    out = {"output_speed.mean": speed_ratio(design) * 2 * math.pi * crank_hz, "mesh_torque.total_mean": load_torque}
    for i in range(n):
        out[f"mesh_force.mean.n{i + 1}"] = load_torque / (n * rb1)
        out[f"load_sharing.mean.n{i + 1}"] = 1.0
    return out


def judge(a: float | None, b: float | None, tol: Tolerance, *, names: tuple[str, str], resolution: float,
          need_resolution: bool) -> dict[str, object]:
    """One check of value ``b`` against reference ``a``.

    ``resolution`` is the larger measured floor of the two sources (NaN: not measured). Verdicts: "n/a"
    (a value missing, or ``need_resolution`` and the floor not measured), "below resolution" (the larger
    value does not exceed :data:`RESOLUTION_FACTOR` x the floor, or the bound would reach the larger value:
    a check zero would pass is no check), "pass" / "fail" on ``|b - a| <= atol + resolution + rtol |a|``.
    """
    base = {"between": list(names), "rtol": tol.rtol, "atol": tol.atol}
    if a is None or b is None:
        return {**base, "verdict": "n/a", "reason": "value missing"}
    if not (math.isfinite(a) and math.isfinite(b)):  # computed but not a number: a failure, never "n/a" or a pass
        return {**base, "verdict": "fail", "reason": f"not a finite number ({names[0]} {a!r}, {names[1]} {b!r})"}
    res = float(resolution) if math.isfinite(resolution) else None
    if res is None and need_resolution:
        return {**base, "verdict": "n/a", "reason": "resolution not measured (fewer than two crank revolutions)"}
    res = res or 0.0
    big = max(abs(a), abs(b))
    diff = b - a
    if tol.angle:
        diff = (diff + math.pi) % (2 * math.pi) - math.pi
    bound = tol.atol + res + tol.rtol * abs(a)
    out = {**base, "resolution": res, "bound": bound, "difference": diff,
           "relative_difference": diff / abs(a) if a != 0 else None}
    if big <= RESOLUTION_FACTOR * res:
        return {**out, "verdict": "below resolution",
                "reason": f"both values within {RESOLUTION_FACTOR:g} x the measured floor {res:.3g}"}
    if bound >= big:
        return {**out, "verdict": "below resolution", "reason": f"the bound {bound:.3g} would admit zero"}
    out["scaled_error"] = abs(diff) / bound
    out["verdict"] = "pass" if within(b, a, bound, angle=tol.angle) else "fail"
    return out


def _metric_verdict(checks: list[dict]) -> str:
    verdicts = [c["verdict"] for c in checks]
    for v in ("fail", "pass", "below resolution"):
        if v in verdicts:
            return v
    return "n/a"


def _notes(design) -> dict[str, str]:
    """One note per metric family, where the models differ by construction or the number needs reading."""
    pair = InternalPair.from_design(design)
    eps = pair.contact_ratio
    stiff = design.mesh.stiffness_model
    return {
        "mesh_force.mean": "an invariant: any model that carries the torque gives T / (N r_b1) over whole crank "
        "revolutions; it proves the bookkeeping (signs, lever arm, window), not agreement of the dynamics.",
        "mesh_force.crank_order_1": (
            "crank-order variation of the share comes from the free support crank and the plate bearings "
            "(statics column, the judged lumped model with support_crank='free', MuJoCo); with the support "
            "crank held (statics_held, lumped_prescribed: the paper's 12 DOF) the share is equal at every crank "
            "angle and this amplitude is zero. The judged models and the statics share the tooth pairs (docs/ltca.md): "
            "the plates' move on their bearings shifts load between the tip-edge contacts in all three."
        ),
        "mesh_force.mesh_band": (
            "both judged models evaluate the one tooth-pair model (docs/ltca.md) at their state: the exact gaps "
            "and compliance of every pair near the mesh, at the pairs' actual loads (several pairs engaged; "
            f"geometric contact ratio {eps:.2f}). The share swings with crank angle, so "
            "the content sits in the sidebands k f_m +- j f_c, all summed here (per mesh order k in the report). "
            f"The shown Table-2 lumped models ({stiff} stiffness model of the design file) carry the assumed "
            "Eq. 9 ripple, the convex-piece contacts their facets' n_slices x f_m."
        ),
        "output_speed.ripple_mesh_band": "follows the mesh-stiffness variation (torsional deflection of the "
        "meshes); converged at the default step for the involute contact (docs/mbsim-convergence.md).",
        "bearing.mean_load": (
            "the split between a plate's two bearings and the output bearing's load follow the support crank: "
            "free in the statics column, in MuJoCo and in the judged lumped model; held in statics_held and "
            "lumped_prescribed (equal split, no output bearing load)."
        ),
        "support_crank.mean_deviation": (
            "the free support crank lags the input crank by the plates' bearing and mesh compliances under the "
            "load; zero where the support crank is held (statics_held, lumped_prescribed)."
        ),
        "transmission_error.mean": "the wind-up of meshes and bearings under the load, as an arc on the output's "
        "base circle (statics: r_b1 theta_w of the static solve).",
    }


def _source_name(ds, fallback: str, taken: set[str]) -> str:
    name = str(ds.attrs.get("solver", fallback)) or fallback
    while name in taken:
        name += "_b"
    return name


def _source_names(results: list, names) -> list[str]:
    """One distinct name per result: ``names`` as given (checked), or each dataset's ``solver`` attribute."""
    if names is not None:
        names = list(names)[: len(results)]
        if len(set(names)) != len(results):
            raise ValueError(f"names {names!r}: need one distinct name per result ({len(results)})")
        return names
    taken: set[str] = set()
    out = []
    for j, ds in enumerate(results):
        out.append(_source_name(ds, "ab"[j], taken))
        taken.add(out[-1])
    return out


def _shown_values(design, window: Window, names: list[str], shown_statics: dict,
                  shown_results: dict) -> dict[str, dict[str, float]]:
    """The values of the shown columns (judging nothing) on the judged results' window: name -> {key: value}."""
    shown: dict[str, dict[str, float]] = {k: statics_values(v, design) for k, v in shown_statics.items()}
    for k, ds in shown_results.items():
        if k in names or k in shown or k in ("statics", "closed_form"):
            raise ValueError(f"shown result name {k!r} is taken by another column")
        t = ds["time"].values
        if t[0] > window.start_s + 1e-12 or t[-1] < window.end_s - 1e-12:
            raise SolverError(f"shown result {k!r} ({t[0]:g}-{t[-1]:g} s) does not cover the steady window "
                              f"{window.start_s:g}-{window.end_s:g} s")
        shown[k] = order_statistics(ds, design, window)[0]
    return shown


def _metric_entry(key: str, names: list[str], stats: dict, closed: dict, ref_statics: dict, shown: dict,
                  tol: Tolerance) -> dict:
    """The ``metrics.json`` entry of statistic ``key``: every column's value, the floors, the checks of its kind
    (solver against solver unless an invariant; against the closed form or the statics when the metric has that
    reference) and the metric's verdict ("info" when nothing is checked)."""
    fam = family(key)
    spec = METRICS[fam]
    vals = {name: stats[name][0].get(key) for name in names}
    floors = {name: stats[name][1].get(key, float("nan")) for name in names}
    reference = ref_name = None
    if spec.reference == "closed_form" and key in closed:
        reference, ref_name = closed[key], "closed_form"
    elif spec.reference == "statics" and key in ref_statics:
        reference, ref_name = ref_statics[key], "statics"
    if reference is not None:
        vals[ref_name] = reference
    for extra_name, extra_values in shown.items():
        if key in extra_values:
            vals[extra_name] = extra_values[key]
    need = spec.kind == "dynamic"
    checks = []
    if spec.kind != "invariant" and len(names) == 2:
        res = max((floors[n] for n in names), key=lambda v: v if math.isfinite(v) else -1.0)
        checks.append(judge(vals[names[0]], vals[names[1]], tol, names=tuple(names), resolution=res,
                            need_resolution=need))
    if reference is not None:
        for name in names:
            checks.append(judge(reference, vals[name], tol, names=(ref_name, name), resolution=floors[name],
                                need_resolution=need))
    entry = {"kind": spec.kind, "family": fam, "description": spec.description, "unit": spec.unit,
             "values": vals, "resolution": floors, "checks": checks,
             "verdict": _metric_verdict(checks) if checks else "info"}
    det = {name: stats[name][2][key] for name in names if key in stats[name][2]}
    if det:
        entry["detail"] = det
    return entry


def compare(a, b=None, statics=None, *, design=None, settle_s: float = DEFAULT_SETTLE_S,
            harmonics: int = DEFAULT_HARMONICS, tolerances: dict[str, Tolerance] | None = None,
            names: tuple[str, ...] | None = None, shown_statics: dict | None = None,
            shown_results: dict | None = None) -> dict:
    """Compare result ``a`` with result ``b`` (either may be the only one), the closed forms and the statics.

    ``a``/``b`` are datasets of :mod:`reducer.results`; ``statics`` a :class:`comparison.statics.StaticsResult`
    of the same design and case. Every judged metric (:data:`METRICS`) has a kind (:data:`KINDS`):
    invariants are checked per solver against the closed form; quasi-static metrics between the solvers
    (``a`` the reference) and per solver against the statics; dynamic metrics between the solvers only. Each
    check uses the measured floor of the run (:func:`order_statistics`) and never passes a value that zero
    would pass (:func:`judge`). ``names`` labels the sources (default: each dataset's ``solver`` attribute).
    ``shown_statics`` (name -> StaticsResult) and ``shown_results`` (name -> dataset) add columns that are
    shown beside the values but judge nothing, their statistics taken on the judged results' window (a shown
    result must cover it). ``harmonics`` is kept for callers; the mesh band has k <= 3. Returns the
    JSON-ready dict described in docs/comparison.md ("metrics.json").
    """
    design = design if design is not None else design_of(a)
    tol = dict(TOLERANCES)
    tol.update(tolerances or {})
    results = [ds for ds in (a, b) if ds is not None]
    window = steady_window(results, design, settle_s=settle_s)
    names = _source_names(results, names)
    stats = {name: order_statistics(ds, design, window) for name, ds in zip(names, results, strict=True)}
    ref_statics = statics_values(statics, design) if statics is not None else {}
    shown = _shown_values(design, window, names, shown_statics or {}, shown_results or {})
    load = float(results[0].attrs.get("case_load_torque_N_m", statics.load_torque if statics else 0.0))
    closed = closed_form_values(design, load, window.crank_frequency_hz)
    mean_force = closed["mesh_force.mean.n1"]
    keys: list[str] = []
    for name in names:
        keys += [k for k in stats[name][0] if k not in keys]
    keys.sort(key=lambda k: (list(KINDS).index(METRICS[family(k)].kind), list(METRICS).index(family(k))))
    metrics = {key: _metric_entry(key, names, stats, closed, ref_statics, shown, tol[family(key)]) for key in keys}
    summary = {kind: {v: sum(1 for m in metrics.values() if m["kind"] == kind and m["verdict"] == v)
                      for v in (*VERDICTS, "info")} for kind in KINDS}
    n_fail = sum(s["fail"] for s in summary.values())
    notes = {fam: text for fam, text in _notes(design).items() if any(m["family"] == fam for m in metrics.values())}
    return {
        "schema": SCHEMA_VERSION,
        "sources": names + (["statics"] if statics is not None else []),
        "design": design.name,
        "case": {k: v for k, v in results[0].attrs.items() if k.startswith("case_")},
        "window": window.as_dict(),
        "closed_form_mean_mesh_force_N": mean_force,
        "kinematic_output_speed_rad_per_s": closed["output_speed.mean"],
        "kinds": KINDS,
        "resolution_factor": RESOLUTION_FACTOR,
        "metrics": metrics,
        "notes": notes,
        "summary": summary,
        "verdict": "fail" if n_fail else "pass",
        "verdict_line": verdict_line(summary, "fail" if n_fail else "pass"),
        "statics": statics.summary() if statics is not None else None,
        "shown_statics": {k: v.summary() for k, v in (shown_statics or {}).items()},
        "shown_results": {k: {"solver": str(ds.attrs.get("solver", k)),
                              "lumped_support_crank": ds.attrs.get("lumped_support_crank"),
                              "lumped_stiffness_model": ds.attrs.get("lumped_stiffness_model"),
                              "contact_model": ds.attrs.get("contact_model")}
                          for k, ds in (shown_results or {}).items()},
    }


def verdict_line(summary: dict, verdict: str) -> str:
    """``FAIL - invariant 12 pass; quasi-static 9 pass, 1 fail; dynamic 2 fail, 3 below resolution``."""
    parts = []
    for kind, counts in summary.items():
        c = ", ".join(f"{counts[v]} {v}" for v in VERDICTS if counts[v])
        parts.append(f"{kind.replace('_', '-')} {c or 'none judged'}")
    return f"{verdict.upper()} - " + "; ".join(parts)


def failed(result: dict) -> list[str]:
    """Keys of the metrics whose verdict is "fail"."""
    return [k for k, m in result["metrics"].items() if m["verdict"] == "fail"]


def json_safe(o):
    """``o`` with non-finite floats as None and numpy scalars as Python numbers, for JSON (recursively)."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [json_safe(v) for v in o]
    if isinstance(o, (np.floating, np.integer)):
        return json_safe(o.item())
    return o


def to_json(result: dict) -> str:
    """Stable JSON text (NaN written as null)."""
    return json.dumps(json_safe(result), indent=2, sort_keys=False) + "\n"
