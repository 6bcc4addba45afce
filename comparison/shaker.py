"""The shaker test of the paper's section 3 in both solvers: a prescribed random acceleration of the housing, the
response spectra, the tooth rattle statistics, the linear prediction and their cross-check (docs/shaker.md).

The drive (:class:`reducer.asd.Drive`) is the housing's acceleration a_b(t) along one axis; both solvers take it
as the inertial load -m a_b on every body in the housing's frame (the lumped model's ``base_accel`` samples,
:func:`lumped.model.base_acceleration`; MuJoCo's ``opt.gravity`` set before every record interval to
``g - a_b``). A run is: the case's ramp of speed and load from rest, the drive switched on at ``t_on`` (the end of
the ramp, on the record grid), ``settle_s`` of it unrecorded, then ``record_s`` recorded. The record is streamed
in chunks (:class:`Recorder`): Welch sums, rattle counts and peaks, never the whole history. A long record is cut
into segments, each a run of its own over its stretch of the same drive (:attr:`reducer.asd.BaseMotion.first_sample`),
and the segments' Welch sums are added (the PSD averaged across segments).

Channels (one accelerometer per body, along the drive axis; absolute = relative + a_b,
:func:`reducer.asd.absolute_acceleration`, the same estimator in both solvers): ``W`` (the output gear's centre),
``n1 .. nN`` (each plate's centre: its deviation from the nominal circular translation plus a_b; the nominal
motion's crank-frequency line is not part of the vibration), and ``mesh_n1 ..`` the mesh force of each plate as
the tangential equivalent ``-mesh_torque / r_b1`` (positive on the drive flank, negative on the back flank).

Rattle statistics per plate: ``separation_fraction`` (share of records with no tooth pair in contact),
``back_flank_fraction`` (share with pairs in contact and the mesh force on the back flank), ``impact_force_peak_N``
(the largest |mesh force| of the record) and ``separations`` (the number of contact losses).

With ``background=True`` each run is paired with the same run without the drive; the channels' difference (the
part of the response that the drive causes, what a linear prediction predicts) gets its own Welch sums
(``random``), so that the mesh-frequency lines of a turning reducer do not count as response to the drive.

The linear prediction (:func:`linear_prediction`): the lumped model linearised with the mesh closed
(:func:`lumped.model.stiffness_matrix`, :func:`lumped.model.damping_matrix`: bearings and the mean mesh stiffness,
the model's damping), ``H(w) = (K - w^2 M + i w C)^-1`` under the load ``-M r a_b``; the response PSD
``|T(w)|^2 S(w)`` averaged over the crank angle (the lines of action turn with the crank).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from reducer import asd
from reducer.errors import DesignError, SolverError

SOLVERS = ("lumped", "mbsim")
DEFAULT_SETTLE_S = 0.05
"""Drive time before the record starts: the start of the drive decays (the slowest translational mode with
contact, ~2 kHz at 1-10% damping, decays by e in under 0.02 s)."""
DEFAULT_CHUNK_RECORDS = 2500
"""Records per chunk of the stream (0.1 s at 25 kHz)."""
CRANK_ANGLES = 12
"""Crank angles over a revolution that the linear prediction averages over."""
KINDS = {
    "random_linear": "response grms of each solver against the linear prediction of the linearised lumped model "
                     "(low level, teeth loaded): an outside reference only in the sense of random-vibration theory "
                     "(H S H^H), the same stiffnesses",
    "rattle": "separation fraction, back-flank share and impact peaks of the two solvers against each other, and "
              "each against itself at half the timestep",
}


def channel_names(n_plates: int) -> list[str]:
    return ["W", *[f"n{i + 1}" for i in range(n_plates)], *[f"mesh_n{i + 1}" for i in range(n_plates)]]


def channel_unit(name: str) -> str:
    return "N" if name.startswith("mesh") else "m/s^2"


# ---------------------------------------------------------------------------------------------------------------
# The record, streamed
# ---------------------------------------------------------------------------------------------------------------


class Recorder:
    """Welch sums of the channels (``welch``; ``random`` for the driven-minus-background difference), the drive's
    own Welch sums and mean square (the controller's check), and the rattle counts of one solver."""

    def __init__(self, fs: float, nperseg: int, n_plates: int):
        self.n = n_plates
        names = channel_names(n_plates)
        self.welch = asd.WelchAccumulator(fs, nperseg, len(names))
        self.random = asd.WelchAccumulator(fs, nperseg, len(names))
        self.drive = asd.WelchAccumulator(fs, nperseg, 1)
        self.drive_sq = 0.0
        self.records = 0
        self.separated = np.zeros(n_plates)
        self.back = np.zeros(n_plates)
        self.losses = np.zeros(n_plates)
        self.peak = np.zeros(n_plates)
        self.sq = np.zeros(len(names))
        self.random_sq = np.zeros(len(names))
        self.bearing_sum = np.zeros(2)  # sum over records of the total bearing force on the bodies (x, y), N
        self._was_on = None
        self.info: dict = {}  # the solver's numerics (timestep, mesh or contact model)

    def feed(self, channels: np.ndarray, active: np.ndarray, drive: np.ndarray,
             difference: np.ndarray | None = None, bearing: np.ndarray | None = None) -> None:
        """``channels`` (n, 1 + 2N), ``active`` (n, N) pairs in contact, ``drive`` (n,) a_b along the axis,
        ``difference`` (n, 1 + 2N) driven minus background (or None)."""
        n = self.n
        force = channels[:, 1 + n:]
        self.welch.feed(channels)
        if difference is not None:
            self.random.feed(difference)
            self.random_sq += np.sum(difference**2, axis=0)
        self.drive.feed(drive)
        self.drive_sq += float(np.sum(drive**2))
        if bearing is not None:
            self.bearing_sum += np.sum(bearing, axis=0)
        self.sq += np.sum(channels**2, axis=0)
        self.records += len(channels)
        on = active > 0
        self.separated += np.sum(~on, axis=0)
        self.back += np.sum(on & (force < 0), axis=0)
        prev = np.vstack([on[:1] if self._was_on is None else self._was_on[None, :], on[:-1]])
        self.losses += np.sum(prev & ~on, axis=0)
        self._was_on = on[-1].copy()
        self.peak = np.maximum(self.peak, np.max(np.abs(force), axis=0))

    def merge(self, other: Recorder) -> None:
        for a, b in ((self.welch, other.welch), (self.random, other.random), (self.drive, other.drive)):
            if b.count:
                a.merge(b)
        self.drive_sq += other.drive_sq
        self.records += other.records
        self.separated += other.separated
        self.back += other.back
        self.losses += other.losses
        self.peak = np.maximum(self.peak, other.peak)
        self.sq += other.sq
        self.bearing_sum += other.bearing_sum
        self.random_sq += other.random_sq

    def rattle(self) -> dict[str, list[float]]:
        r = max(self.records, 1)
        return {"separation_fraction": (self.separated / r).tolist(), "back_flank_fraction": (self.back / r).tolist(),
                "separations": self.losses.astype(int).tolist(), "impact_force_peak_N": self.peak.tolist()}

    def mean_bearing_force(self) -> np.ndarray:
        """Mean over the record of the total force of the bearings on the bodies (x, y), N."""
        return self.bearing_sum / max(self.records, 1)


@dataclass(frozen=True)
class Segment:
    """One run of a record: ``record_s`` recorded after ``settle_s`` of drive, the drive's samples from
    ``first_sample`` on (the segment's stretch of the one drive)."""

    solver: str
    drive: asd.Drive | None
    first_sample: int
    record_s: float
    settle_s: float = DEFAULT_SETTLE_S
    background: bool = False
    timestep: float | None = None  # mbsim's (None: the contact's default); lumped: the sdirk step = timestep
    support_crank: str = "free"
    nperseg: int = 0
    chunk: int = DEFAULT_CHUNK_RECORDS
    options: dict = field(default_factory=dict)
    motion: tuple | None = None  # instead of the drive: ("constant", a) or ("harmonic", amplitude, Hz), m/s^2
    axis: str = "x"  # the axis of ``motion`` (a drive has its own)


def _interval(drive: asd.Drive | None) -> float:
    return 1.0 / (drive.sample_rate_hz if drive is not None else asd.DEFAULT_SAMPLE_RATE_HZ)


def _timing(case, seg: Segment, h: float) -> tuple[int, int, int]:
    """(record index of t_on, first recorded record, last record) on the grid of interval h."""
    r_on = int(math.ceil(case.ramp_time_s / h - 1e-9))
    r_rec = r_on + int(round(seg.settle_s / h))
    r_end = r_rec + int(round(seg.record_s / h))
    return r_on, r_rec, r_end


def _base(seg: Segment, t_on: float, h: float, *, background: bool = False) -> asd.BaseMotion:
    axis = seg.drive.axis if seg.drive is not None else seg.axis
    if background or (seg.drive is None and seg.motion is None):
        return asd.BaseMotion(interval_s=h, t_on_s=t_on, axis=axis)
    if seg.motion is not None:
        kind, *values = seg.motion
        if kind == "constant":
            return asd.BaseMotion(interval_s=h, t_on_s=t_on, constant=float(values[0]), axis=axis)
        if kind == "harmonic":
            return asd.BaseMotion(interval_s=h, t_on_s=t_on, harmonic=(float(values[0]), float(values[1])), axis=axis)
        raise DesignError(f"base motion {kind!r} is not allowed; one of constant, harmonic")
    return asd.BaseMotion(interval_s=h, t_on_s=t_on, drive=seg.drive, first_sample=seg.first_sample)


def _lumped_stream(design, case, seg: Segment, base: asd.BaseMotion, r_end: int, h: float, info: dict):
    """Chunks (r0, r1, velocity (r1 - r0 + 1, n_dof), F_t (.., N), active (.., N)) of records r0 .. r1 of the
    lumped model driven by ``base`` (a record every h; sdirk steps of ``seg.timestep``, default 20 us)."""
    from lumped import model
    from lumped.solve import DEFAULT_MAX_STEP_S, integrate, postprocess_compiled

    p0 = model.build_params(design, case, support_crank=seg.support_crank, **seg.options)
    step = seg.timestep or DEFAULT_MAX_STEP_S
    substeps = max(1, math.ceil(h / step - 1e-9))
    info.update(timestep_s=h / substeps, stiffness_model=seg.options.get("stiffness_model", "design"))
    n_dof = model.dof_count(p0)
    y = np.zeros(2 * n_dof)
    r0 = 0
    while r0 < r_end:
        r1 = min(r_end, r0 + seg.chunk)
        t = np.arange(r0, r1 + 1) * h
        j0 = base.index_at(t[0]) - 1
        j1 = base.index_at(t[-1]) + 2
        p = model.with_overrides(p0, base_t0=float(base.sample_time(j0)), base_rate=1.0 / h,
                                 base_accel=base.vectors(j0, j1)) if base.active else p0
        Y, _ = integrate(p, t, y0=y, substeps=substeps)
        _, _, bear, cont, _, mesh_w = postprocess_compiled(t, Y, p)
        y = Y[-1].copy()
        yield r0, r1, Y[:, n_dof:], -mesh_w[:, :, 2] / p.rb1, cont, bear.sum(axis=1)
        r0 = r1


def _mbsim_stream(design, case, seg: Segment, base: asd.BaseMotion, r_end: int, h: float, info: dict,
                  proto=None):
    """As :func:`_lumped_stream` for the MuJoCo prototype: before each record interval ``opt.gravity`` is set to
    the case's gravity minus that interval's a_b sample."""
    from mbsim import run as mrun
    from reducer.gears import GearGeometry

    if proto is None:
        proto = mrun.prototype_for_run(design, case, timestep=seg.timestep, **seg.options)
    timestep = proto.model.opt.timestep
    info.update(timestep_s=float(timestep), contact_model=proto.options.contact_model)
    every = int(round(h / timestep))
    if abs(every * timestep - h) > 1e-9 * h:
        raise DesignError(f"mbsim timestep {timestep:g} s does not divide the record interval {h:g} s")
    slip = mrun.SLIP_FRACTION * GearGeometry(design.output_gear).base_pitch
    plan = proto.record_plan(every, slip)
    g0 = np.array(proto.model.opt.gravity, dtype=float)
    rows = np.zeros((seg.chunk + 1, proto.layout.width))
    times = np.zeros(seg.chunk + 1)
    proto.begin()
    proto.forward()
    proto.measure_into(rows[0])
    defl = slice(plan.defl, plan.defl + plan.n)
    r0 = 0
    r_on = base.index_at(0.0)  # negative: sample index of record interval 0
    direction = base.direction()
    while r0 < r_end:
        r1 = min(r_end, r0 + seg.chunk)
        a = base.along(r0 + r_on, r1 + r_on)  # the samples of record intervals r0 .. r1 - 1
        for k in range(r1 - r0):
            proto.model.opt.gravity[:2] = g0[:2] - a[k] * direction
            proto.advance_records(rows, times, k + 1, k + 2, plan)
        proto.check_finite()
        if np.max(np.abs(rows[1:r1 - r0 + 1, defl])) > slip:
            bad = 1 + int(np.argmax(np.max(np.abs(rows[1:r1 - r0 + 1, defl]), axis=1)))
            raise mrun.mesh_lost_error(proto, rows[bad], times[bad], slip, proto.ratio, timestep)
        v = proto.layout.variables(rows[:r1 - r0 + 1])
        yield r0, r1, v["velocity"], v["mesh_force_tangential"], v["active_contacts"], v["bearing_force"].sum(axis=1)
        rows[0] = rows[r1 - r0]
        times[0] = times[r1 - r0]
        r0 = r1


def _channels(velocity: np.ndarray, force: np.ndarray, base_along: np.ndarray, axis: str, n_plates: int,
              h: float) -> np.ndarray:
    """(n - 1, 1 + 2N) channels on the record intervals from the records' velocities."""
    c = 0 if axis == "x" else 1
    cols = [c] + [3 + 3 * i + c for i in range(n_plates)]
    acc = asd.absolute_acceleration(velocity[:, cols], base_along[:, None], h)
    f_mid = 0.5 * (force[1:] + force[:-1])
    return np.hstack([acc, f_mid])


def run_segment(design, case, seg: Segment, *, progress=None) -> Recorder:
    """One segment of a record in one solver: its :class:`Recorder` (``progress(records)`` called per chunk)."""
    if seg.solver not in SOLVERS:
        raise DesignError(f"--solvers: {seg.solver!r} is not allowed; one of {SOLVERS}")
    h = _interval(seg.drive)
    r_on, r_rec, r_end = _timing(case, seg, h)
    t_on = r_on * h
    n = design.layout.n_plates
    axis = seg.drive.axis if seg.drive is not None else seg.axis
    nperseg = seg.nperseg or _default_nperseg(seg.record_s, h)
    rec = Recorder(1.0 / h, nperseg, n)
    driven = _base(seg, t_on, h)
    streams = [driven] + ([_base(seg, t_on, h, background=True)] if seg.background else [])
    make = _lumped_stream if seg.solver == "lumped" else _mbsim_stream
    gens = [make(design, case, seg, b, r_end, h, rec.info) for b in streams]
    for parts in zip(*gens, strict=True):
        r0, r1, v, f, act, bear = parts[0]
        a = driven.along(r0 - r_on, r1 - r_on)
        ch = _channels(v, f, a, axis, n, h)
        lo = max(r_rec - r0, 0)  # intervals r0 .. r1-1 recorded from r_rec on
        if lo >= r1 - r0:
            continue
        diff = None
        if seg.background:
            _, _, vb, fb, _, _ = parts[1]
            diff = ch - _channels(vb, fb, np.zeros_like(a), axis, n, h)
            diff = diff[lo:]
        if not np.all(np.isfinite(ch)):
            raise SolverError(f"{seg.solver}: non-finite response in records {r0}-{r1} (t = {r0 * h:.4g} s)")
        rec.feed(ch[lo:], act[1:][lo:], a[lo:], diff, bearing=bear[1:][lo:])
        if progress is not None:
            progress(r1 - r0 - lo)
    return rec


def _default_nperseg(record_s: float, h: float) -> int:
    return max(8, 2 * int(round(asd.check_resolution_s(record_s) / h / 2)))


# ---------------------------------------------------------------------------------------------------------------
# The linear prediction
# ---------------------------------------------------------------------------------------------------------------


def linear_prediction(design, case, table: asd.ASDTable, axis: str, frequency_hz: np.ndarray, *,
                      support_crank: str = "free", angles: int = CRANK_ANGLES, **options) -> np.ndarray:
    """PSD (m, 1 + 2N) of the channels predicted by the linearised lumped model for the drive ASD ``table``
    (g^2/Hz, level applied) along ``axis``: ``|T(w)|^2 S(w)``, averaged over ``angles`` crank angles."""
    from lumped import model

    p = model.build_params(design, case, support_crank=support_crank, **options)
    n = p.n_plates
    M = model.mass_matrix(p)
    m = M.shape[0]
    c = 0 if axis == "x" else 1
    r = np.zeros(m)
    r[c] = 1.0
    for i in range(n):
        r[3 + 3 * i + c] = 1.0
    cols = [c] + [3 + 3 * i + c for i in range(n)]
    w = 2 * np.pi * np.asarray(frequency_hz, dtype=float)
    s = table.at(frequency_hz) * asd.STANDARD_GRAVITY**2
    out = np.zeros((len(w), 1 + 2 * n))
    for th in 2 * np.pi * np.arange(angles) / angles:
        K = model.stiffness_matrix(p, theta_c=th)
        C = model.damping_matrix(p, theta_c=th)
        g = model.mesh_gradients(p, th)
        for k, wk in enumerate(w):
            X = np.linalg.solve(K - wk**2 * M + 1j * wk * C, -M @ r)  # per unit a_b
            acc = -wk**2 * X[cols] + 1.0
            force = (p.k_mesh + 1j * wk * p.c_mesh) * (g @ X)
            out[k] += np.abs(np.concatenate([acc, force])) ** 2
    return out / angles * s[:, None]


# ---------------------------------------------------------------------------------------------------------------
# The test: segments of each solver, the summary
# ---------------------------------------------------------------------------------------------------------------


def segments(solver: str, drive: asd.Drive, record_s: float, *, segment_s: float | None = None,
             **kw) -> list[Segment]:
    """The record of ``record_s`` cut into segments of at most ``segment_s`` (None: one segment): segment k
    starts its drive at sample ``k L`` (L the segment's recorded samples), so that after the settling the recorded
    stretches of the segments follow each other in the one drive."""
    h = _interval(drive)
    n_total = int(round(record_s / h))
    per = n_total if not segment_s else max(1, int(round(segment_s / h)))
    out = []
    for start in range(0, n_total, per):
        length = min(per, n_total - start)
        out.append(Segment(solver=solver, drive=drive, first_sample=start, record_s=length * h,
                           nperseg=_default_nperseg(record_s, h), **kw))
    return out


def _named(names, values) -> dict[str, float]:
    return dict(zip(names, np.asarray(values, dtype=float).tolist(), strict=True))


def summarise(design, case, drive: asd.Drive, recorders: dict[str, Recorder], *, support_crank: str = "free",
              linear: bool = True, lumped_options: dict | None = None) -> dict:
    """The JSON-ready summary: drive check, response PSDs and grms per solver (total and random part), the linear
    prediction, rattle statistics, verdicts."""
    from comparison.metrics import Tolerance, judge

    table = drive.scaled_table()
    names = channel_names(design.layout.n_plates)
    out: dict = {"table": table.as_dict(), "table_grms": table.grms(), "axis": drive.axis, "level_db": drive.level_db,
                 "seed": drive.seed, "channels": names, "units": [channel_unit(c) for c in names],
                 "band_hz": [table.f_min, table.f_max], "solvers": {}}
    first = next(iter(recorders.values()))
    f = first.welch.frequency()
    out["frequency_hz"] = f.tolist()
    lin = (linear_prediction(design, case, table, drive.axis, f, support_crank=support_crank, **(lumped_options or {}))
           if linear else None)
    if lin is not None:
        out["linear_psd"] = lin.tolist()
        out["linear_grms"] = _named(names, asd.band_rms(f, lin, table.f_min, table.f_max))
    for name, rec in recorders.items():
        _, psd = rec.welch.psd()
        fd, pd = rec.drive.psd()
        rms_g = math.sqrt(rec.drive_sq / max(rec.records, 1)) / asd.STANDARD_GRAVITY
        check = asd.controller_check(None, rec.drive.fs, table, welch=(fd, pd[:, 0]), rms_g=rms_g)
        entry = {"drive_psd_g2_per_hz": (pd[:, 0] / asd.STANDARD_GRAVITY**2).tolist(),
                 "records": rec.records, "record_s": rec.records / rec.welch.fs, "welch_segments": rec.welch.count,
                 "drive_check": check, "drive_grms": check["drive_grms"], "psd": psd.tolist(),
                 "response_grms": _named(names, asd.band_rms(f, psd, table.f_min, table.f_max)),
                 "response_rms_total": _named(names, np.sqrt(rec.sq / max(rec.records, 1))),
                 "numerics": rec.info, **rec.rattle()}
        if rec.random.count:
            _, pr = rec.random.psd()
            entry["random_psd"] = pr.tolist()
            entry["random_response_grms"] = _named(names, asd.band_rms(f, pr, table.f_min, table.f_max))
        out["solvers"][name] = entry
    # the drive itself over 16 s (every 1/6-octave band resolved), whatever the record: what the controller checks
    # before a test; the solvers' rows check the stretch each one received
    n16 = int(round(SYNTHESIS_CHECK_S * drive.sample_rate_hz))
    out["drive_synthesis_check"] = {**asd.controller_check(drive.samples(0, n16), drive.sample_rate_hz, table),
                                    "record_s": SYNTHESIS_CHECK_S}
    first_check = next(iter(out["solvers"].values()))["drive_check"]
    out["drive_grms"] = first_check["drive_grms"]
    out["response_grms"] = {s: e["response_grms"] for s, e in out["solvers"].items()}
    out["separation_fraction"] = {s: e["separation_fraction"] for s, e in out["solvers"].items()}
    out["back_flank_fraction"] = {s: e["back_flank_fraction"] for s, e in out["solvers"].items()}
    out["impact_force_peak_N"] = {s: e["impact_force_peak_N"] for s, e in out["solvers"].items()}
    checks = []
    if lin is not None:
        tol = Tolerance(rtol=LINEAR_RTOL)
        for s, e in out["solvers"].items():
            got = e.get("random_response_grms", e["response_grms"])
            separated = max(e["separation_fraction"]) > 0
            for c in names:
                verdict = judge(out["linear_grms"][c], got[c], tol, names=("linear", s), resolution=0.0,
                                need_resolution=False)
                if separated:  # the linear model has the mesh closed: outside its regime, shown, not judged
                    verdict = {**verdict, "verdict": "n/a", "reason": "the teeth separate in this run (rattle): "
                               "outside the linear model's regime"}
                checks.append({"kind": "random_linear", "metric": f"response_grms.{c}", "solver": s,
                               "linear": out["linear_grms"][c], "value": got[c], **verdict})
    if len(recorders) == 2:
        a_name, b_name = list(out["solvers"])
        ea, eb = out["solvers"][a_name], out["solvers"][b_name]
        for key, tol in (("separation_fraction", Tolerance(atol=RATTLE_SEPARATION_ATOL)),
                         ("back_flank_fraction", Tolerance(atol=RATTLE_SEPARATION_ATOL)),
                         ("impact_force_peak_N", Tolerance(rtol=RATTLE_PEAK_RTOL))):
            for i, (va, vb) in enumerate(zip(ea[key], eb[key], strict=True)):
                verdict = judge(va, vb, tol, names=(a_name, b_name), resolution=0.0, need_resolution=False)
                if key != "impact_force_peak_N" and max(va, vb) == 0:
                    verdict = {**verdict, "verdict": "n/a", "reason": "no record in this state in either solver"}
                checks.append({"kind": "rattle", "metric": f"{key}.n{i + 1}", "solver": b_name, "linear": va,
                               "value": vb, **verdict})
    out["checks"] = checks
    out["kinds"] = KINDS
    return out


SYNTHESIS_CHECK_S = 16.0
"""Drive time of the synthesis check: 1 s Welch segments, two lines or more in every band from 20 Hz."""
LINEAR_RTOL = 0.10
"""Response grms against the linear prediction at a low level with load (issue 21)."""
RATTLE_SEPARATION_ATOL = 0.02
RATTLE_PEAK_RTOL = 0.10
