"""Random base vibration: acceleration spectral density (ASD) tables, the drive a shaker controller synthesises
from one, the controller's check of that drive, and Welch's PSD of a stream fed in pieces.

Pure functions and frozen data over numpy arrays (``scipy.signal`` for Welch), in ``reducer/`` because both
solvers take the drive (a prescribed housing acceleration) and the comparison judges its spectra.

Tables
    An :class:`ASDTable` is what test specifications and shaker controllers write: breakpoints of frequency (Hz)
    and ASD (g^2/Hz, ``g`` = :data:`STANDARD_GRAVITY`), straight lines between them on log-log axes (a slope
    in dB/octave), nothing outside. :meth:`ASDTable.grms` integrates it exactly for those power-law segments.
    :func:`read_asd_csv` reads one from a CSV file; :func:`workmanship` is the minimum workmanship random
    vibration test of NASA-STD-7001A (0.01 g^2/Hz at 20 Hz, +3 dB/octave to 0.04 g^2/Hz at 80 Hz, flat to 500 Hz,
    -3 dB/octave to 0.01 g^2/Hz at 2000 Hz; 6.8 grms).

Drive synthesis (:class:`Drive`)
    The controller's method of time-domain randomisation: frames of ``L = frame_s f_s`` samples, each a sum of
    cosines on the lines ``f_m = m / frame_s`` inside the table, of amplitude ``sqrt(2 S(f_m) df)`` (the table's
    power in the line) and a random phase; consecutive frames overlap by half and are joined with the window
    ``w(n) = sin(pi (n + 1/2) / L)``, whose squares of two overlapping frames add to 1, so the variance is the
    table's at every sample and the record has no seam and no period. Each frame's phases come from its own
    generator, seeded by ``(seed, frame index)``: any stretch of the drive is the same numbers whoever computes it
    and in whatever pieces (a record split into segments on several workers is the same drive as one long run).
    Many lines of random phase make each sample Gaussian (central limit); the fixed amplitudes make the spectrum
    of a short record close to the table (no chi-square scatter of the amplitudes), as a controller's drive is.

The controller's check (:func:`controller_check`)
    Welch's PSD of the drive (Hann segments, half overlap), averaged in each 1/6-octave band (centres
    ``1000 * 2^(k/6)`` Hz) that lies inside the table and holds at least :data:`MIN_LINES_PER_BAND` lines of the
    estimate, against the table's mean over the band: within +-``tolerance_db`` (1.5 dB) in every band, and the
    record's RMS within ``grms_tolerance`` (3 %) of the table's grms.

Streaming (:class:`WelchAccumulator`)
    The sums of Welch's periodograms of a stream fed in chunks (and of several streams merged): the same PSD as
    ``scipy.signal.welch`` over the whole record without holding it, and the PSD averaged across the segments of a
    long record computed apart.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reducer.errors import DesignError

STANDARD_GRAVITY = 9.80665
"""g in m/s^2 (ISO 80000-3): the unit of the ASD tables, g^2/Hz."""
AXES = ("x", "y")
"""Drive axes in the housing frame of :mod:`reducer.frames` (the planar models have no axial coordinate)."""
MIN_LINES_PER_BAND = 2
"""A 1/6-octave band is checked when the Welch estimate has at least this many lines in it."""
WORKMANSHIP_SOURCE = ("NASA-STD-7001A (Payload Vibroacoustic Test Criteria), minimum workmanship random vibration "
                      "test level: 0.01 g^2/Hz at 20 Hz, +3 dB/octave to 0.04 g^2/Hz at 80 Hz, flat to 500 Hz, "
                      "-3 dB/octave to 0.01 g^2/Hz at 2000 Hz, 6.8 grms")


@dataclass(frozen=True)
class ASDTable:
    """An acceleration spectral density given by breakpoints: ``frequency_hz`` (strictly increasing, > 0) and
    ``asd_g2_per_hz`` (> 0, g^2/Hz), log-log linear in between, zero outside ``[f_min, f_max]``."""

    frequency_hz: tuple[float, ...]
    asd_g2_per_hz: tuple[float, ...]
    name: str = ""

    def __post_init__(self) -> None:
        f = tuple(float(v) for v in self.frequency_hz)
        s = tuple(float(v) for v in self.asd_g2_per_hz)
        where = f"ASD table {self.name!r}" if self.name else "ASD table"
        if len(f) != len(s) or len(f) < 2:
            raise DesignError(f"{where}: {len(f)} frequencies and {len(s)} ASD values; need two or more pairs")
        for j, (fj, sj) in enumerate(zip(f, s, strict=True)):
            if not (math.isfinite(fj) and fj > 0):
                raise DesignError(f"{where}: frequency {fj!r} Hz (row {j + 1}) is not allowed; a finite number > 0")
            if not (math.isfinite(sj) and sj > 0):
                raise DesignError(f"{where}: ASD {sj!r} g^2/Hz at {fj:g} Hz (row {j + 1}) is not allowed; a finite "
                                  "number > 0 (a log-log table has no zero)")
            if j and fj <= f[j - 1]:
                raise DesignError(f"{where}: frequency {fj:g} Hz (row {j + 1}) does not exceed the previous "
                                  f"{f[j - 1]:g} Hz; the frequencies must increase")
        object.__setattr__(self, "frequency_hz", f)
        object.__setattr__(self, "asd_g2_per_hz", s)

    @property
    def f_min(self) -> float:
        return self.frequency_hz[0]

    @property
    def f_max(self) -> float:
        return self.frequency_hz[-1]

    def slopes_db_per_octave(self) -> list[float]:
        """The slope of each segment, dB/octave."""
        f, s = np.array(self.frequency_hz), np.array(self.asd_g2_per_hz)
        return (10 * np.log10(s[1:] / s[:-1]) / np.log2(f[1:] / f[:-1])).tolist()

    def at(self, frequency_hz) -> np.ndarray:
        """The ASD (g^2/Hz) at ``frequency_hz`` (any shape): log-log interpolated, 0 outside the table."""
        f = np.asarray(frequency_hz, dtype=float)
        out = np.zeros(f.shape)
        inside = (f >= self.f_min) & (f <= self.f_max)
        lf = np.log(np.array(self.frequency_hz))
        ls = np.log(np.array(self.asd_g2_per_hz))
        out[inside] = np.exp(np.interp(np.log(f[inside]), lf, ls))
        return out

    def power(self, f_lo: float | None = None, f_hi: float | None = None) -> float:
        """The integral of the ASD over ``[f_lo, f_hi]`` (default: the table), g^2: exact for the power-law
        segments, ``int S1 (f / f1)^b df``."""
        lo = self.f_min if f_lo is None else max(float(f_lo), self.f_min)
        hi = self.f_max if f_hi is None else min(float(f_hi), self.f_max)
        total = 0.0
        for f1, f2 in zip(self.frequency_hz[:-1], self.frequency_hz[1:], strict=True):
            a, b = max(f1, lo), min(f2, hi)
            if b <= a:
                continue
            sa = float(self.at(a))
            k = math.log(float(self.at(f2)) / float(self.at(f1))) / math.log(f2 / f1)  # the power-law exponent
            if abs(k + 1.0) < 1e-12:
                total += sa * a * math.log(b / a)
            else:
                total += sa * a / (k + 1.0) * ((b / a) ** (k + 1.0) - 1.0)
        return total

    def grms(self) -> float:
        """Root of the table's integral (log-log integration), g."""
        return math.sqrt(self.power())

    def scaled(self, level_db: float) -> ASDTable:
        """The table raised by ``level_db`` (10 log10 of the ASD ratio; -6 dB halves the grms)."""
        if not math.isfinite(level_db):
            raise DesignError(f"level: {level_db!r} dB is not allowed; a finite number")
        factor = 10.0 ** (level_db / 10.0)
        return ASDTable(self.frequency_hz, tuple(v * factor for v in self.asd_g2_per_hz),
                        name=f"{self.name} {level_db:+g} dB" if level_db else self.name)

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "frequency_hz": list(self.frequency_hz), "asd_g2_per_hz": list(self.asd_g2_per_hz),
                "grms": self.grms(), "slopes_db_per_octave": self.slopes_db_per_octave()}


def workmanship() -> ASDTable:
    """NASA-STD-7001A's minimum workmanship random vibration level (:data:`WORKMANSHIP_SOURCE`); 6.78 grms."""
    return ASDTable((20.0, 80.0, 500.0, 2000.0), (0.01, 0.04, 0.04, 0.01), name="workmanship (NASA-STD-7001A)")


def read_asd_csv(path: str | Path) -> ASDTable:
    """An ASD table from a CSV file: two columns, frequency in Hz and ASD in g^2/Hz, one breakpoint a row; lines
    starting with ``#`` and a first row that is not numeric (a header) are skipped."""
    path = Path(path)
    try:
        if path.stat().st_size > 1 << 20:  # before reading it
            raise DesignError(f"--psd {str(path)!r}: larger than 1 MiB; an ASD table has a few dozen rows")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DesignError(f"--psd {str(path)!r}: cannot be read as a UTF-8 CSV file ({type(exc).__name__})") from None
    rows = []
    for j, row in enumerate(csv.reader(line for line in text.splitlines() if line.strip()
                                       and not line.lstrip().startswith("#"))):
        cells = [c.strip() for c in row if c.strip()]
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if j == 0 and not rows:
                continue  # a header
            raise DesignError(f"--psd {str(path)!r}: row {cells!r} is not two numbers (frequency in Hz, ASD in "
                              "g^2/Hz)") from None
        if len(values) != 2:
            raise DesignError(f"--psd {str(path)!r}: row {cells!r} has {len(values)} values; need two (frequency in "
                              "Hz, ASD in g^2/Hz)")
        rows.append(values)
    if not rows:
        raise DesignError(f"--psd {str(path)!r}: no rows of frequency (Hz) and ASD (g^2/Hz)")
    return ASDTable(tuple(r[0] for r in rows), tuple(r[1] for r in rows), name=path.stem)


def octave_bands(f_lo: float, f_hi: float, *, fraction: int = 6) -> np.ndarray:
    """(n, 3) rows (lower edge, centre, upper edge) of the 1/``fraction``-octave bands (base-2 centres
    ``1000 * 2^(k / fraction)`` Hz) that lie wholly inside ``[f_lo, f_hi]``."""
    k0 = math.ceil(fraction * math.log2(f_lo / 1000.0) + 0.5 - 1e-9)
    k1 = math.floor(fraction * math.log2(f_hi / 1000.0) - 0.5 + 1e-9)
    centres = 1000.0 * 2.0 ** (np.arange(k0, k1 + 1) / fraction)
    half = 2.0 ** (0.5 / fraction)
    return np.column_stack([centres / half, centres, centres * half])


# ---------------------------------------------------------------------------------------------------------------
# The drive
# ---------------------------------------------------------------------------------------------------------------

DEFAULT_SAMPLE_RATE_HZ = 25_000.0
"""The drive's sample rate: one sample per record of the solvers (MuJoCo's 4e-5 s record interval)."""
DEFAULT_FRAME_S = 2.0
"""Synthesis frame: lines every 0.5 Hz, four or more in the narrowest 1/6-octave band of a 10 Hz table."""


@dataclass(frozen=True)
class Drive:
    """A stationary Gaussian random acceleration of the housing along ``axis``, synthesised from ``table`` raised
    by ``level_db`` (module docstring, "Drive synthesis"). Sample ``j`` (>= 0) is the drive at drive time
    ``(j + 1/2) / sample_rate_hz``; :meth:`samples` gives any stretch of them."""

    table: ASDTable
    level_db: float = 0.0
    axis: str = "x"
    seed: int = 0
    sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ
    frame_s: float = DEFAULT_FRAME_S
    _lines: tuple = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise DesignError(f"--axis {self.axis!r} is not allowed; one of {AXES} (the housing frame of "
                              "reducer/frames.py; the models have no axial coordinate)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise DesignError(f"--seed {self.seed!r} is not allowed; an integer >= 0")
        if not math.isfinite(self.level_db) or abs(self.level_db) > 40:
            raise DesignError(f"--level {self.level_db!r} dB is not allowed; a finite number within +-40 dB")
        if not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 2 * self.table.f_max):
            raise DesignError(f"drive sample rate {self.sample_rate_hz!r} Hz is not allowed; above twice the "
                              f"table's {self.table.f_max:g} Hz")
        n = int(round(self.frame_s * self.sample_rate_hz / 2)) * 2
        if n < 64 or self.frame_s * self.table.f_min < 4:
            raise DesignError(f"drive frame {self.frame_s!r} s is not allowed; it must hold four periods of the "
                              f"table's lowest frequency {self.table.f_min:g} Hz")
        f = np.arange(n // 2 + 1) * self.sample_rate_hz / n
        asd = self.scaled_table().at(f) * STANDARD_GRAVITY**2  # (m/s^2)^2/Hz
        amplitude = np.sqrt(2.0 * asd * self.sample_rate_hz / n)  # the line's amplitude: its power S df
        object.__setattr__(self, "_lines", (n, amplitude * (n / 2.0), np.flatnonzero(amplitude > 0)))

    def scaled_table(self) -> ASDTable:
        return self.table.scaled(self.level_db)

    @property
    def frame_samples(self) -> int:
        return self._lines[0]

    @property
    def rms_m_per_s2(self) -> float:
        """The drive's RMS, m/s^2: the table's grms at the level, in SI (the lines' discrete sum differs by the
        quadrature of the table over the lines, below 1e-3 for a table of a few breakpoints)."""
        return self.scaled_table().grms() * STANDARD_GRAVITY

    def direction(self) -> np.ndarray:
        """Unit vector of the axis in the housing frame, (2,)."""
        return np.array([1.0, 0.0]) if self.axis == "x" else np.array([0.0, 1.0])

    def _frame(self, k: int) -> np.ndarray:
        n, scale, lines = self._lines
        rng = np.random.default_rng([self.seed, k + 1])  # k >= -1: the frame before the first
        spec = np.zeros(n // 2 + 1, dtype=complex)
        spec[lines] = scale[lines] * np.exp(2j * np.pi * rng.random(lines.size))
        return np.fft.irfft(spec, n)

    def samples(self, start: int, stop: int) -> np.ndarray:
        """Drive samples ``start .. stop - 1`` along the axis, m/s^2, shape (stop - start,); samples before 0 are
        zero (the drive starts at drive time 0)."""
        n = self.frame_samples
        hop = n // 2
        out = np.zeros(max(stop - start, 0))
        lo = max(start, 0)
        if stop <= lo:
            return out
        window = np.sin(np.pi * (np.arange(n) + 0.5) / n)
        for k in range(lo // hop - 1, (stop - 1) // hop + 1):
            a, b = k * hop, k * hop + n  # frame k covers samples [a, b)
            s0, s1 = max(a, lo), min(b, stop)
            if s1 <= s0:
                continue
            x = self._frame(k)
            out[s0 - start:s1 - start] += window[s0 - a:s1 - a] * x[s0 - a:s1 - a]
        return out

    def as_dict(self) -> dict[str, object]:
        return {"table": self.table.as_dict(), "level_db": self.level_db, "axis": self.axis, "seed": self.seed,
                "sample_rate_hz": self.sample_rate_hz, "frame_s": self.frame_s,
                "table_grms": self.scaled_table().grms(), "synthesis": "random-phase lines of the table's power, "
                "frames of frame_s overlapped by half with a sine window (time-domain randomisation)"}


# ---------------------------------------------------------------------------------------------------------------
# Welch's PSD, streamed
# ---------------------------------------------------------------------------------------------------------------


class WelchAccumulator:
    """Welch's one-sided PSD of ``channels`` signals sampled at ``fs``, fed in chunks of any length.

    Hann segments of ``nperseg`` samples every ``nperseg // 2`` samples, each segment's mean removed, the
    periodograms summed: :meth:`psd` equals ``scipy.signal.welch(x, fs, nperseg=nperseg, noverlap=nperseg // 2)``
    of the whole stream (tested). :meth:`merge` adds another accumulator's sums (segments of a long record
    computed apart: the PSD averaged across them). Holds one segment of samples, not the record.
    """

    def __init__(self, fs: float, nperseg: int, channels: int):
        if nperseg < 8 or nperseg % 2:
            raise DesignError(f"Welch segment of {nperseg} samples is not allowed; an even number >= 8")
        self.fs = float(fs)
        self.nperseg = int(nperseg)
        self.channels = int(channels)
        self.window = np.hanning(self.nperseg + 1)[:-1]  # scipy's periodic Hann
        self.scale = 1.0 / (self.fs * float(np.sum(self.window**2)))
        self.sum = np.zeros((self.nperseg // 2 + 1, self.channels))
        self.count = 0
        self.samples = 0
        self._tail = np.zeros((0, self.channels))

    def feed(self, x: np.ndarray) -> None:
        """Append samples ``x`` (n, channels) (or (n,) for one channel)."""
        x = np.asarray(x, dtype=float)
        x = x.reshape(len(x), -1)
        if x.shape[1] != self.channels:
            raise ValueError(f"{x.shape[1]} channels fed to a Welch accumulator of {self.channels}")
        self.samples += len(x)
        buf = np.concatenate([self._tail, x]) if len(self._tail) else x
        hop = self.nperseg // 2
        n_seg = (len(buf) - self.nperseg) // hop + 1 if len(buf) >= self.nperseg else 0
        for s in range(n_seg):
            seg = buf[s * hop:s * hop + self.nperseg]
            seg = (seg - seg.mean(axis=0)) * self.window[:, None]
            p = np.abs(np.fft.rfft(seg, axis=0)) ** 2
            self.sum += p
            self.count += 1
        self._tail = buf[n_seg * hop:].copy()

    def merge(self, other: WelchAccumulator) -> None:
        if (other.fs, other.nperseg, other.channels) != (self.fs, self.nperseg, self.channels):
            raise ValueError("merging Welch accumulators of other sampling, segment length or channels")
        self.sum += other.sum
        self.count += other.count
        self.samples += other.samples

    def frequency(self) -> np.ndarray:
        return np.fft.rfftfreq(self.nperseg, 1.0 / self.fs)

    def psd(self) -> tuple[np.ndarray, np.ndarray]:
        """(frequency (m,) Hz, PSD (m, channels) in the signals' unit^2/Hz); NaN before the first segment."""
        if self.count == 0:
            return self.frequency(), np.full(self.sum.shape, np.nan)
        p = self.sum * self.scale / self.count
        p[1:-1] *= 2.0  # one-sided (nperseg even: the last bin is Nyquist's)
        return self.frequency(), p

    def state(self) -> dict[str, object]:
        """The sums as plain data (to ship from a worker; :meth:`from_state` rebuilds)."""
        return {"fs": self.fs, "nperseg": self.nperseg, "channels": self.channels, "sum": self.sum,
                "count": self.count, "samples": self.samples}

    @classmethod
    def from_state(cls, state: dict) -> WelchAccumulator:
        acc = cls(state["fs"], state["nperseg"], state["channels"])
        acc.sum = np.array(state["sum"], dtype=float)
        acc.count = int(state["count"])
        acc.samples = int(state["samples"])
        return acc


def band_rms(frequency: np.ndarray, psd: np.ndarray, f_lo: float, f_hi: float) -> np.ndarray:
    """RMS over ``[f_lo, f_hi]`` of a one-sided PSD on uniform lines (the sum of the lines' powers), per channel."""
    df = float(frequency[1] - frequency[0])
    keep = (frequency >= f_lo) & (frequency <= f_hi)
    return np.sqrt(np.sum(np.asarray(psd)[keep], axis=0) * df)


def welch_psd(x: np.ndarray, fs: float, *, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.welch`` (Hann, half overlap, mean removed per segment, one-sided density) of ``x`` (n,)."""
    from scipy.signal import welch

    return welch(np.asarray(x, dtype=float), fs=fs, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
                 detrend="constant", scaling="density")


# ---------------------------------------------------------------------------------------------------------------
# The controller's check
# ---------------------------------------------------------------------------------------------------------------

TOLERANCE_DB = 1.5
GRMS_TOLERANCE = 0.03


def check_resolution_s(record_s: float) -> float:
    """The Welch segment of the check (s) for a record of ``record_s``: 1 s (lines every 1 Hz, two or more in
    the 1/6-octave bands from 20 Hz up) for records of 16 s or more, else the record over 16 (16 segments)."""
    return min(1.0, record_s / 16.0)


def controller_check(x: np.ndarray, fs: float, table: ASDTable, *, nperseg: int | None = None,
                     tolerance_db: float = TOLERANCE_DB, grms_tolerance: float = GRMS_TOLERANCE,
                     welch: tuple[np.ndarray, np.ndarray] | None = None, rms_g: float | None = None) -> dict:
    """The check of a drive record ``x`` (n,) in m/s^2 at ``fs`` against ``table`` (the level applied).

    Welch's PSD (``nperseg`` samples, default :func:`check_resolution_s`; or ``welch`` = (f, PSD in (m/s^2)^2/Hz)
    given, with ``rms_g`` the record's RMS in g, for a record that was streamed), its mean over each 1/6-octave band
    inside the table with at least :data:`MIN_LINES_PER_BAND` lines, against the table's mean over the band:
    ``deviation_db`` per band, within ``tolerance_db``; the record's RMS against the table's grms within
    ``grms_tolerance``. Returns a JSON-ready dict with ``pass``."""
    if welch is None:
        x = np.asarray(x, dtype=float)
        nperseg = nperseg or max(8, 2 * int(round(check_resolution_s(len(x) / fs) * fs / 2)))
        f, p = welch_psd(x, fs, nperseg=nperseg)
        rms_g = float(np.sqrt(np.mean(x**2))) / STANDARD_GRAVITY
    else:
        f, p = welch
        p = np.asarray(p).reshape(len(f))
    g2 = p / STANDARD_GRAVITY**2
    bands = []
    skipped = []
    for lo, centre, hi in octave_bands(table.f_min, table.f_max):
        keep = (f >= lo) & (f < hi)
        if int(keep.sum()) < MIN_LINES_PER_BAND:
            skipped.append(float(centre))
            continue
        measured = float(np.mean(g2[keep]))
        target = table.power(lo, hi) / (hi - lo)
        dev = 10.0 * math.log10(measured / target) if measured > 0 else -math.inf
        bands.append({"centre_hz": float(centre), "lower_hz": float(lo), "upper_hz": float(hi),
                      "lines": int(keep.sum()), "measured_g2_per_hz": measured, "table_g2_per_hz": target,
                      "deviation_db": dev, "pass": bool(abs(dev) <= tolerance_db)})
    table_grms = table.grms()
    grms_error = (rms_g - table_grms) / table_grms
    worst = max((abs(b["deviation_db"]) for b in bands), default=math.nan)
    return {
        "drive_grms": rms_g,
        "table_grms": table_grms,
        "grms_relative_error": grms_error,
        "grms_tolerance": grms_tolerance,
        "tolerance_db": tolerance_db,
        "resolution_hz": float(f[1] - f[0]),
        "bands": bands,
        "bands_not_resolved_hz": skipped,
        "worst_band_deviation_db": worst,
        "pass": bool(bands) and all(b["pass"] for b in bands) and abs(grms_error) <= grms_tolerance,
    }


# ---------------------------------------------------------------------------------------------------------------
# The housing's prescribed acceleration, on the solvers' time grid
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BaseMotion:
    """A prescribed acceleration a_b(t) of the housing (its frame is the solvers' world frame), m/s^2, given by
    samples every ``interval_s``: sample ``k`` (>= 0) at simulated time ``t_on_s + (k + 1/2) interval_s``, zero
    before ``t_on_s``. Both solvers take the same samples: MuJoCo holds sample ``k`` over the record interval
    centred on it (its gravity field), the lumped model interpolates them linearly; an accelerometer of the
    response (:func:`absolute_acceleration`) reads at those same times.

    One of: ``drive`` (a :class:`Drive` along its axis; its sample ``first_sample + k``: a segment of a long
    record starts later in the same drive), ``harmonic`` (amplitude m/s^2, frequency Hz) along ``axis``, or
    ``constant`` (m/s^2) along ``axis``; none of them is the background (no drive)."""

    interval_s: float
    t_on_s: float = 0.0
    drive: Drive | None = None
    first_sample: int = 0
    harmonic: tuple[float, float] | None = None
    constant: float | None = None
    axis: str = "x"

    def __post_init__(self) -> None:
        given = sum(v is not None for v in (self.drive, self.harmonic, self.constant))
        if given > 1:
            raise DesignError("base motion: give one of drive, harmonic, constant")
        if not (math.isfinite(self.interval_s) and self.interval_s > 0):
            raise DesignError(f"base motion interval {self.interval_s!r} s is not allowed; a finite number > 0")
        if self.drive is not None:
            if abs(self.drive.sample_rate_hz * self.interval_s - 1.0) > 1e-9:
                raise DesignError(f"base motion: the drive's {self.drive.sample_rate_hz:g} Hz is not one sample per "
                                  f"interval of {self.interval_s:g} s")
            object.__setattr__(self, "axis", self.drive.axis)
        if self.axis not in AXES:
            raise DesignError(f"base motion axis {self.axis!r} is not allowed; one of {AXES}")

    @property
    def active(self) -> bool:
        return any(v is not None for v in (self.drive, self.harmonic, self.constant))

    def direction(self) -> np.ndarray:
        return np.array([1.0, 0.0]) if self.axis == "x" else np.array([0.0, 1.0])

    def sample_time(self, k) -> np.ndarray:
        """Simulated time of sample(s) ``k``, s."""
        return self.t_on_s + (np.asarray(k, dtype=float) + 0.5) * self.interval_s

    def along(self, k0: int, k1: int) -> np.ndarray:
        """Samples ``k0 .. k1 - 1`` along the axis, m/s^2, (k1 - k0,); zero for k < 0 and for the background."""
        k = np.arange(k0, k1)
        out = np.zeros(k.size)
        on = k >= 0
        if self.drive is not None:
            if on.any():
                first = int(k[on][0])
                out[on] = self.drive.samples(self.first_sample + first, self.first_sample + k1)
        elif self.harmonic is not None:
            amplitude, frequency = self.harmonic
            out[on] = amplitude * np.sin(2 * np.pi * frequency * (k[on] + 0.5) * self.interval_s)
        elif self.constant is not None:
            out[on] = self.constant
        return out

    def vectors(self, k0: int, k1: int) -> np.ndarray:
        """Samples ``k0 .. k1 - 1`` as vectors in the housing frame, (k1 - k0, 2)."""
        return self.along(k0, k1)[:, None] * self.direction()[None, :]

    def index_at(self, t: float) -> int:
        """The sample whose interval holds time ``t``."""
        return int(math.floor((t - self.t_on_s) / self.interval_s + 1e-9))


def absolute_acceleration(velocity: np.ndarray, base: np.ndarray, interval_s: float) -> np.ndarray:
    """The accelerometer of the response: ``(v_r - v_(r-1)) / h + a_b`` on the mid-times of the records, from
    the velocities relative to the housing ``velocity`` (n, ...) at the records and the base samples ``base``
    (n - 1, ...) of the intervals between them; (n - 1, ...)."""
    return np.diff(velocity, axis=0) / interval_s + base
