"""Monte Carlo tolerance studies: design fields drawn from distributions, one short run per sample, statistics.

**Fields.** A varied field is named as in the design file, dotted: ``planetary_bearing.radial_clearance``,
``layout.bearing_offset``, ``cases.vp360.load_torque``, an element of a list ``mesh.transmission_error_phases[1]``.
:func:`resolve_field` finds it *generically* from the design's dataclasses (the ``key`` and ``dim`` metadata of
:mod:`reducer.design`), so every real-valued field, including ones added later, can be varied with no change
here; an unknown field, an integer or text field, or a list without an index is refused with one line naming it.
A sample's design is the design file's TOML table with the sample's values written in (SI, with the SI unit) and
built again by :func:`reducer.design.design_from_dict`: the normal loader checks it (:func:`sample_design`).

**Distributions** (:func:`parse_distribution`) are written in the field's units: ``normal(MEAN, SD)``,
``uniform(LOW, HIGH)``, e.g. ``normal(0, 5 um)``, ``uniform(-2 deg, 2 deg)`` (a bare number takes the unit of the
other argument; a dimensionless field takes bare numbers). The drawn number is a *deviation added to the field's
nominal value*: ``normal(0, 5 um)`` on a clearance of 10 um gives 10 um +- 5 um. ``iso1328(grade=G)`` draws the
per-tooth position deviations of a whole pitch list (``tooth_errors.output_pitch_deviations`` or
``tooth_errors.plate_pitch_deviations``, :data:`PITCH_FIELDS`) as
:func:`reducer.tooth_errors.random_position_deviations` does for ISO 1328-1 flank class G (single pitch deviations
uniform in +-f_pT, closed, summed), from the study's generator, added to the listed ones (none: zero); the table
holds their total cumulative pitch deviation F_p (peak to peak), the netCDF file every tooth's value. Of the
study's solvers only the lumped one with the LTCA mesh (``stiffness_model = "ltca"``, ``--lumped-stiffness-model
ltca``: the tooth pairs at the state, every tooth with its own deviation) reads ``[tooth_errors]`` (``ltca_linear``
only through the teeth in mesh over the one mesh cycle its tables span); with another mesh model the pitch errors
do not move the statistics.

**Samples** are drawn in the client before anything is submitted, each sample from its own generator: sample ``k``
from :func:`numpy.random.default_rng` of ``numpy.random.SeedSequence(seed, spawn_key=(k,))`` (the ``k``-th child
that ``SeedSequence(seed).spawn`` gives), field after field in the order given (:func:`draw`). So a sample's values
depend on the seed, the fields, their order and its index, not on the sample count nor on the workers: a study of
1000 samples begins with the 100 of the same study at 100 samples (run into the same folder, its result cache
``OUT/cache`` serves their runs).

**Statistics** of a sample's run (:func:`sample_statistics`), on the steady window of
:func:`comparison.metrics.steady_window` (whole crank revolutions): the plate load-sharing factor
``max over the window of N F_i / sum_j F_j`` (per plate and its maximum over the plates), the mesh-band
amplitude of each plate's mesh force as the comparison computes it (``mesh_force.mesh_band`` of
:func:`comparison.metrics.order_statistics`, :func:`reducer.spectral.mesh_band`: the root-sum-square of the
amplitudes of the lines ``k f_m + j f_c``, ``1 <= k <= 3``, ``|j| <= 3``, in crank-angle order spectra),
the mean and maximum mesh force per plate and the mean and maximum load of every bearing.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import re
import typing
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from reducer.errors import DesignError, SolverError, ThreeRingError
from reducer.units import UNITS
from studies.orchestrate import StudyTask

SCHEMA_VERSION = "threering.montecarlo/1"
PERCENTILES = (1, 5, 50, 95, 99)
FIGURES = ("histograms.png", "scatter_load_sharing.png")
# a unit label for column names (units in the names, as in the sweep table); None: dimensionless
UNIT_LABELS = {"length": "m", "mass": "kg", "inertia": "kg_m2", "stiffness": "N_per_m", "damping": "N_s_per_m",
               "angle": "rad", "angular_speed": "rad_per_s", "torque": "N_m", "time": "s", "pressure": "Pa",
               "acceleration": "m_per_s2", "density": "kg_per_m3", None: ""}
PITCH_FIELDS = {"tooth_errors.output_pitch_deviations": "output_gear",
                "tooth_errors.plate_pitch_deviations": "plate_gear"}  # whole per-tooth lists: iso1328 only
_NAME = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)+)(?:\[(\d+)\])?$")
_DIST = re.compile(r"^\s*([A-Za-z0-9_]+)\s*\((.*)\)\s*$")
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


# ---------------------------------------------------------------------------------------------------------------
# Fields
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FieldRef:
    """A real-valued design field: its TOML path (``("planetary_bearing", "radial_clearance")``), list index,
    dimension (a key of :data:`reducer.units.UNITS`, None: dimensionless) and nominal value (SI)."""

    name: str
    path: tuple[str, ...]
    index: int | None
    dim: str | None
    nominal: float
    nominal_list: tuple[float, ...] | None = None  # the whole list, for an element of a list field
    gear: str | None = None  # a whole per-tooth pitch list (:data:`PITCH_FIELDS`): its gear section

    @property
    def whole_list(self) -> bool:
        return self.gear is not None

    @property
    def column(self) -> str:
        """The table's column of the drawn value, unit in the name (``planetary_bearing.radial_clearance_m``); of
        a whole pitch list its total cumulative pitch deviation F_p (``..._Fp_m``)."""
        label = UNIT_LABELS.get(self.dim, "")
        if self.whole_list:
            return f"{self.name}_Fp_{label}"
        return f"{self.name}_{label}" if label else self.name


def _sections(design) -> dict[str, tuple[type, object]]:
    """TOML section name -> (its dataclass, the design's object), from the design's own type hints."""
    hints = typing.get_type_hints(type(design))
    out = {}
    for f in dataclasses.fields(design):
        cls = hints.get(f.name)
        if isinstance(cls, type) and dataclasses.is_dataclass(cls):
            out[f.name] = (cls, getattr(design, f.name))
    return out


def resolve_field(name: str, design) -> FieldRef:
    """The real-valued field ``name`` of ``design`` (see the module docstring); :class:`DesignError` otherwise."""
    from reducer.design import OperatingCase

    m = _NAME.match(str(name).strip())
    if m is None:
        raise DesignError(f"--vary: field {name!r} is not a dotted design-file name; e.g. "
                          "planetary_bearing.radial_clearance or mesh.transmission_error_phases[0]")
    parts, index = m.group(1).split("."), (int(m.group(2)) if m.group(2) is not None else None)
    sections = _sections(design)
    if parts[0] == "cases":
        if len(parts) != 3 or parts[1] not in design.cases:
            raise DesignError(f"--vary: field {name!r} is not allowed; a case field is cases.NAME.KEY with NAME one "
                              f"of {sorted(design.cases)}")
        cls, obj = OperatingCase, design.cases[parts[1]]
    else:
        if parts[0] not in sections or len(parts) != 2:
            raise DesignError(f"--vary: field {name!r} is unknown; SECTION.KEY with SECTION one of "
                              f"{sorted([*sections, 'cases'])}")
        cls, obj = sections[parts[0]]
    hints = typing.get_type_hints(cls)
    specs = {f.metadata["key"]: f for f in dataclasses.fields(cls) if f.metadata.get("key")}
    key = parts[-1]
    if key not in specs:
        raise DesignError(f"--vary: field {name!r} is unknown; the keys of [{'.'.join(parts[:-1])}] are "
                          f"{sorted(specs)}")
    f = specs[key]
    hint = hints[f.name]
    is_list = typing.get_origin(hint) is tuple
    base = f"{'.'.join(parts)}"
    if hint is not float and not (is_list and typing.get_args(hint)[0] is float):
        raise DesignError(f"--vary: field {base!r} is not allowed; it is {getattr(hint, '__name__', hint)}, "
                          "not a real number")
    value = getattr(obj, f.name)
    if is_list and index is None and base in PITCH_FIELDS:
        teeth = getattr(design, PITCH_FIELDS[base]).teeth
        listed = tuple(float(v) for v in value) or (0.0,) * teeth
        return FieldRef(name=base, path=tuple(parts), index=None, dim=f.metadata["dim"], nominal=0.0,
                        nominal_list=listed, gear=PITCH_FIELDS[base])
    if is_list:
        if index is None:
            raise DesignError(f"--vary: field {base!r} is a list; name one element, e.g. {base}[0]")
        if not 0 <= index < len(value):
            raise DesignError(f"--vary: field {name!r} is not allowed; {base} has {len(value)} element(s), "
                              f"index 0..{len(value) - 1}")
        return FieldRef(name=f"{base}[{index}]", path=tuple(parts), index=index, dim=f.metadata["dim"],
                        nominal=float(value[index]), nominal_list=tuple(float(v) for v in value))
    if index is not None:
        raise DesignError(f"--vary: field {name!r} is not allowed; {base} is not a list (no index)")
    return FieldRef(name=base, path=tuple(parts), index=None, dim=f.metadata["dim"], nominal=float(value))


def _toml_value(value: float, dim: str | None) -> object:
    """An SI value as the design file writes it: ``"<repr> <SI unit>"`` (exact: repr round-trips)."""
    if dim is None:
        return float(value)
    unit = next(u for u, factor in UNITS[dim].items() if factor == 1.0)
    return f"{float(value)!r} {unit}"


def sample_design(data: dict, values: dict[FieldRef, object]):
    """The design of TOML table ``data`` with ``values`` (SI; of a whole pitch list: the drawn deviations, added to
    the listed ones) written in, built and checked by the loader."""
    from reducer.design import design_from_dict

    doc = copy.deepcopy(data)
    for ref, value in values.items():
        table = doc
        for key in ref.path[:-1]:
            table = table.setdefault(key, {})
        key = ref.path[-1]
        if ref.whole_list:
            table[key] = [_toml_value(a + b, ref.dim) for a, b in zip(ref.nominal_list, value, strict=True)]
        elif ref.index is None:
            table[key] = _toml_value(value, ref.dim)
        else:
            current = table.get(key)
            if not isinstance(current, list):  # the key was left to its default
                current = [_toml_value(v, ref.dim) for v in ref.nominal_list]
            current = list(current)
            current[ref.index] = _toml_value(value, ref.dim)
            table[key] = current
    return design_from_dict(doc)


# ---------------------------------------------------------------------------------------------------------------
# Distributions
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Distribution:
    """A deviation distribution in SI (``a``, ``b``: mean and SD of a normal, bounds of a uniform);
    ``unit``/``factor``: the unit the user wrote (the figures' axes), SI per unit."""

    kind: str
    a: float
    b: float
    text: str
    unit: str = ""
    factor: float = 1.0
    grade: int = 0  # iso1328
    gear: object = None  # iso1328: the GearSpec whose teeth are drawn

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n,) deviations, or (n, teeth) for iso1328."""
        if self.kind == "normal":
            return rng.normal(self.a, self.b, n)  # SD 0: exactly the mean (a check of the nominal run)
        if self.kind == "iso1328":
            from reducer.tooth_errors import random_position_deviations

            return np.stack([random_position_deviations(self.grade, self.gear, rng) for _ in range(n)])
        return rng.uniform(self.a, self.b, n)


def _arg(where: str, text: str, dim: str | None) -> tuple[float, str | None]:
    m = _NUMBER.match(text)
    if m is None:
        raise DesignError(f"{where}: {text.strip()!r} is not a number with a unit")
    number, unit = float(m.group(1)), re.sub(r"\s+", " ", m.group(2)) or None
    if unit is not None:
        allowed = UNITS.get(dim, {}) if dim is not None else {}
        if unit not in allowed:
            spelled = ", ".join(allowed) if allowed else "none (the field is dimensionless)"
            raise DesignError(f"{where}: unit {unit!r} is not allowed; units of this field: {spelled}")
    if not math.isfinite(number):
        raise DesignError(f"{where}: {text.strip()!r} is not finite")
    return number, unit


def parse_distribution(text: str, ref: FieldRef, design=None) -> Distribution:
    """``normal(MEAN, SD)`` or ``uniform(LOW, HIGH)`` in ``ref``'s units, ``iso1328(grade=G)`` for a whole pitch
    list of ``design`` (see the module docstring)."""
    where = f"--vary {ref.name}={text}"
    allowed = ("allowed: normal(MEAN, SD) or uniform(LOW, HIGH) in the field's units, e.g. normal(0, 5 um); "
               f"iso1328(grade=1..11) for {' or '.join(PITCH_FIELDS)}")
    m = _DIST.match(str(text))
    if m is None:
        raise DesignError(f"{where}: not a distribution; {allowed}")
    kind, args = m.group(1), [a for a in m.group(2).split(",")]
    if ref.whole_list or kind == "iso1328":
        if not (ref.whole_list and kind == "iso1328"):
            raise DesignError(f"{where}: iso1328(grade=G) is the distribution of a whole pitch list "
                              f"({' or '.join(PITCH_FIELDS)}), and a pitch list takes iso1328 only")
        g = re.fullmatch(r"\s*grade\s*=\s*(\d+)\s*", m.group(2))
        if g is None or not 1 <= int(g.group(1)) <= 11:
            raise DesignError(f"{where}: iso1328 takes grade=G, an ISO 1328-1 flank tolerance class 1..11, "
                              "e.g. iso1328(grade=6)")
        return Distribution(kind="iso1328", a=0.0, b=0.0, text=str(text).strip(), unit="um", factor=1e-6,
                            grade=int(g.group(1)), gear=getattr(design, ref.gear))
    if kind not in ("normal", "uniform"):
        raise DesignError(f"{where}: unknown distribution {kind!r}; {allowed}")
    if len(args) != 2:
        raise DesignError(f"{where}: {kind} takes two arguments; {allowed}")
    (x, ux), (y, uy) = (_arg(where, a, ref.dim) for a in args)
    if ref.dim is not None and ux is None and uy is None:
        raise DesignError(f"{where}: no unit; give one of {', '.join(UNITS[ref.dim])}, e.g. {kind}(0, 5 "
                          f"{next(iter(UNITS[ref.dim]))})")
    unit = uy or ux or ""
    factor = UNITS[ref.dim][unit] if ref.dim is not None else 1.0
    a = x * (UNITS[ref.dim][ux or unit] if ref.dim is not None else 1.0)
    b = y * (UNITS[ref.dim][uy or unit] if ref.dim is not None else 1.0)
    if kind == "normal" and b < 0:
        raise DesignError(f"{where}: the standard deviation {args[1].strip()!r} is negative; it must be >= 0")
    if kind == "uniform" and b < a:
        raise DesignError(f"{where}: LOW {args[0].strip()!r} exceeds HIGH {args[1].strip()!r}")
    return Distribution(kind=kind, a=a, b=b, text=str(text).strip(), unit=unit, factor=factor)


@dataclass(frozen=True)
class Vary:
    """One ``--vary FIELD=DIST``."""

    field: FieldRef
    dist: Distribution


def parse_vary(items: Sequence[str], design) -> list[Vary]:
    """Every ``FIELD=DIST`` of ``items``, each field at most once."""
    out, seen = [], set()
    for item in items:
        name, sep, dist = str(item).partition("=")
        if not sep or not name.strip() or not dist.strip():
            raise DesignError(f"--vary: {item!r} is not FIELD=DISTRIBUTION, e.g. "
                              "planetary_bearing.radial_clearance=uniform(0 um, 10 um)")
        ref = resolve_field(name.strip(), design)
        if ref.name in seen:
            raise DesignError(f"--vary: field {ref.name!r} is given twice; vary each field once")
        seen.add(ref.name)
        out.append(Vary(field=ref, dist=parse_distribution(dist, ref, design)))
    return out


def draw(varies: Sequence[Vary], samples: int, seed: int) -> list[np.ndarray]:
    """Per field, the drawn *values* (nominal + deviation, SI), (samples,); of a whole pitch list the drawn
    deviations (samples, teeth). Sample ``k`` from its own generator (``SeedSequence(seed, spawn_key=(k,))``), its
    fields in order: its values do not depend on ``samples``."""
    per_sample = []
    for k in range(samples):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k,)))
        per_sample.append([v.dist.draw(rng, 1)[0] for v in varies])
    out = []
    for f, v in enumerate(varies):
        col = np.array([row[f] for row in per_sample])
        out.append(col + (0.0 if v.field.whole_list else v.field.nominal))
    return out


def table_value(ref: FieldRef, value) -> float:
    """The table's number for a drawn value: itself, or of a pitch list its F_p (peak to peak of the nominal +
    drawn position deviations)."""
    if ref.whole_list:
        return float(np.ptp(np.asarray(ref.nominal_list) + np.asarray(value)))
    return float(value)


# ---------------------------------------------------------------------------------------------------------------
# Statistics of one run
# ---------------------------------------------------------------------------------------------------------------


def metric_columns(design, bearings: Sequence[str]) -> dict[str, str]:
    """The statistic columns of a sample that hold a judged metric, each with its family in
    :data:`comparison.metrics.METRICS`: their descriptions are its entry's."""
    plates = [f"n{i + 1}" for i in range(design.layout.n_plates)]
    out = {f"mesh_band_amplitude_{p}_N": "mesh_force.mesh_band" for p in plates}
    out |= {f"mesh_force_mean_{p}_N": "mesh_force.mean" for p in plates}
    return out | {f"bearing_{b}_mean_N": "bearing.mean_load" for b in bearings}


def statistic_columns(design, bearings: Sequence[str]) -> list[tuple[str, str]]:
    """(column, description) of the statistics of a sample; plates n1..nN, ``bearings`` as the result names."""
    from comparison.metrics import column_description as metric

    plates = [f"n{i + 1}" for i in range(design.layout.n_plates)]
    cols = [("load_sharing_max", "max over the window and the plates of N F_i / sum_j F_j (1: equal sharing)")]
    cols += [(f"load_sharing_max_{p}", f"max over the window of N F_{p} / sum_j F_j") for p in plates]
    cols += [("mesh_band_amplitude_max_N", "largest over the plates of mesh_band_amplitude_<p>_N")]
    cols += [(f"mesh_band_amplitude_{p}_N", f"{metric('mesh_force.mesh_band', f'plate {p}')} (RMS = it / sqrt(2))")
             for p in plates]
    cols += [(f"mesh_force_mean_{p}_N", f"{metric('mesh_force.mean', f'plate {p}')}, on the window") for p in plates]
    cols += [(f"mesh_force_max_{p}_N", f"largest mesh force of plate {p} on the window") for p in plates]
    for b in bearings:
        cols += [(f"bearing_{b}_mean_N", metric("bearing.mean_load", f"bearing {b}")),
                 (f"bearing_{b}_max_N", f"largest magnitude of bearing {b}'s force")]
    cols += [("window_crank_revolutions", "whole crank revolutions in the steady window")]
    return cols


def sample_statistics(ds, design, *, settle_s: float) -> dict[str, float]:
    """The statistics of :func:`statistic_columns` of one result on its steady window."""
    from comparison import metrics

    window = metrics.steady_window([ds], design, settle_s=settle_s)
    if window.kind != "crank_revolutions":
        raise SolverError(f"the steady window {window.start_s:g}-{window.end_s:g} s holds no whole crank revolution; "
                          "the load-sharing factor and the side bands need one (use a longer --duration)")
    t = window.time
    force = metrics.resample(ds, "mesh_force", t)  # (n, N)
    n = design.layout.n_plates
    total = force.sum(axis=1)
    if not np.all(total > 0):
        raise SolverError("the plates carry no load somewhere in the window (sum of the mesh forces <= 0): no "
                          "load-sharing factor; use a load torque > 0")
    share = n * force / total[:, None]
    out: dict[str, float] = {"load_sharing_max": float(share.max())}
    plates = [f"n{i + 1}" for i in range(n)]
    for i, p in enumerate(plates):
        out[f"load_sharing_max_{p}"] = float(share[:, i].max())
    orders, _, _ = metrics.order_statistics(ds, design, window)  # the comparison's mesh band, one definition
    band = [float(orders[f"mesh_force.mesh_band.{p}"]) for p in plates]
    out["mesh_band_amplitude_max_N"] = max(band)
    for i, p in enumerate(plates):
        out[f"mesh_band_amplitude_{p}_N"] = band[i]
    for i, p in enumerate(plates):
        out[f"mesh_force_mean_{p}_N"] = float(force[:, i].mean())
    for i, p in enumerate(plates):
        out[f"mesh_force_max_{p}_N"] = float(force[:, i].max())
    if "bearing_force" in ds:
        load = np.linalg.norm(metrics.resample(ds, "bearing_force", t), axis=-1)  # (n, bearings)
        for j, b in enumerate(str(v) for v in ds["bearing"].values):
            out[f"bearing_{b}_mean_N"] = float(load[:, j].mean())
            out[f"bearing_{b}_max_N"] = float(load[:, j].max())
    out["window_crank_revolutions"] = float(window.count)
    return out


# ---------------------------------------------------------------------------------------------------------------
# Checks before any work: the window, the size of the study
# ---------------------------------------------------------------------------------------------------------------

# The client's memory per sample: the drawn values, the finished sample's statistics read back from the journal
# (a SampleResult of ~30 floats), its table row and its share of the percentiles and the netCDF table. Measured
# with tracemalloc over 20 000 synthetic samples of the shipped design (tests/studies/test_montecarlo_reliability.py
# holds the estimate above the measurement); the study is refused when the estimate exceeds half the machine's memory.
CLIENT_BYTES_PER_SAMPLE = 16 * 1024


def require_crank_revolution(args, case, settle_s: float) -> None:
    """Refuse, before any run, a duration whose steady window holds no whole crank revolution (a dry run of
    :func:`comparison.metrics.steady_window`: the input crank turns at the case's speed after its ramp, and the
    window starts at ramp + settle); :func:`sample_statistics` would refuse every run after it ran."""
    from reducer.steady import CRANK_REVOLUTIONS, whole_periods
    from reducer.units import rad_per_s_to_rpm

    start = case.ramp_time_s + settle_s
    span = case.input_speed_rad_per_s * (case.duration_s - start)
    from_design = getattr(args, "duration", None) is None
    if span > 0 and whole_periods(span * (1 - 1e-6), 1)[0] == CRANK_REVOLUTIONS:
        return
    need = start + 2 * math.pi / case.input_speed_rad_per_s
    source = "the duration" if from_design else f"--duration {args.duration:g} s"
    raise DesignError(f"{source}: the steady window {start:.4g}-{case.duration_s:.4g} s (after the ramp of "
                      f"{case.ramp_time_s:.4g} s and --settle {settle_s:g} s) holds no whole crank revolution at "
                      f"{rad_per_s_to_rpm(case.input_speed_rad_per_s):g} r/min; the load-sharing factor and the side "
                      f"bands need one: --duration >= {need * 1.01:.4g} s")


def check_study_size(samples: int, fields: int) -> None:
    """Refuse (one line) a study whose client would need more than half the machine's memory
    (:data:`CLIENT_BYTES_PER_SAMPLE` per sample, more with many varied fields)."""
    from reducer.io import _size

    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        total = 8 << 30
    per = CLIENT_BYTES_PER_SAMPLE + 64 * max(fields, 1)
    need = samples * per
    if need > 0.5 * total:
        limit = int(0.5 * total // per)
        raise DesignError(f"--samples {samples}: not allowed; the study would need about {_size(need)} of memory "
                          f"in this process ({_size(per)} per sample) and this machine has {_size(total)} (at most "
                          f"half may be used): at most {limit} samples; split the study over several seeds")


# ---------------------------------------------------------------------------------------------------------------
# The journal: finished samples on disk as they finish, a stopped study resumed
# ---------------------------------------------------------------------------------------------------------------

JOURNAL_FOLDER = "resume"


def study_key(design, nominal_task, varies: Sequence[Vary], *, samples: int, seed: int) -> str:
    """A digest of everything a study's table depends on: the design data, the case, the runs and their code,
    the settling time, the varied fields and distributions, the sample count and the seed."""
    import hashlib

    from reducer.digest import design_hash
    from studies.cache import code_hash

    ident = {"design": design_hash(design), "case": repr(nominal_task.case), "runs": repr(nominal_task.runs),
             "settle": repr(nominal_task.settle_s), "samples": int(samples), "seed": str(int(seed)),
             "vary": [[v.field.name, v.dist.text, v.dist.kind, repr(v.dist.a), repr(v.dist.b), v.dist.grade]
                      for v in varies],
             "code": {s: code_hash(s, design) for s, _ in nominal_task.runs}}
    return hashlib.sha256(repr(sorted(ident.items())).encode()).hexdigest()[:24]


class Journal:
    """``OUT/resume/montecarlo-<study key>.jsonl``: one line per finished run (the nominal run is index -1), written
    and flushed to disk as each finishes, each line carrying a digest of itself. A rerun of the same study
    (:func:`study_key`) reads the intact lines back and runs only the rest; a torn last line (a kill during the
    write) is skipped. The journal is removed once the study's files are in place."""

    def __init__(self, out, path):
        self.out, self.path = out, path
        self._done: dict[int, SampleResult] = {}
        self._fh = None

    @classmethod
    def open(cls, out, key: str) -> Journal:
        import json
        import logging
        from hashlib import sha256

        folder = out.owned_folder(JOURNAL_FOLDER)
        j = cls(out, folder / f"montecarlo-{key}.jsonl")
        torn = 0
        if j.path.is_file() and not j.path.is_symlink():
            for line in j.path.read_bytes().splitlines():
                try:
                    rec = json.loads(line)
                    body = rec.pop("sha256")
                    if body != sha256(json.dumps(rec, sort_keys=True).encode()).hexdigest():
                        raise ValueError("digest")
                    j._done[int(rec["index"])] = SampleResult(
                        index=int(rec["index"]), stats={k: float(v) for k, v in rec["stats"].items()},
                        from_cache=bool(rec["from_cache"]), solver_wall_time_s=float(rec["solver_wall_time_s"]),
                        bearings=[str(b) for b in rec["bearings"]])
                except (ValueError, KeyError, TypeError, AttributeError):
                    torn += 1
            if torn:
                logging.getLogger(__name__).warning("%s: %d damaged line(s) skipped (those runs are run again)",
                                                    j.path, torn)
        for stale in folder.glob("montecarlo-*.jsonl"):  # the journal of another study in this folder: ours, stale
            if stale != j.path and stale.is_file() and not stale.is_symlink():
                stale.unlink()
        return j

    def done(self) -> dict[int, SampleResult]:
        return dict(self._done)

    def append(self, result: SampleResult) -> None:
        import json
        from hashlib import sha256

        rec = {"index": int(result.index), "stats": result.stats, "from_cache": bool(result.from_cache),
               "solver_wall_time_s": float(result.solver_wall_time_s), "bearings": list(result.bearings)}
        rec["sha256"] = sha256(json.dumps(rec, sort_keys=True).encode()).hexdigest()
        if self._fh is None:
            self._fh = open(self.path, "ab")  # noqa: SIM115 - held open while the study runs, closed by close()
        self._fh.write(json.dumps(rec, sort_keys=True).encode() + b"\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._done[int(result.index)] = dataclasses.replace(result, new={})

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def remove(self) -> None:
        self.close()
        if self.path.is_file():
            self.path.unlink()
        self.out.release_folder(JOURNAL_FOLDER)


# ---------------------------------------------------------------------------------------------------------------
# Tasks
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SampleTask(StudyTask):
    """One sample (or the nominal run, ``index`` -1) as data for a worker: its design (without its path), case
    and its one run (solver, options)."""

    @property
    def label(self) -> str:
        return "nominal run" if self.index < 0 else f"sample {self.index}"


@dataclass
class SampleResult:
    index: int
    stats: dict[str, float]
    from_cache: bool
    solver_wall_time_s: float
    new: dict[str, object] = field(default_factory=dict)  # the computed result, for the client's cache
    bearings: list[str] = field(default_factory=list)


def run_sample(task: SampleTask, cached: dict | None = None, expected_code: dict | None = None,
               keep: bool = False) -> SampleResult:
    """Run (or take from ``cached``, solver -> dataset) one sample's solver and compute its statistics (the job of
    :func:`studies.orchestrate.run_tasks`: a worker's, or the client's when cached). A MuJoCo task carries its
    calibrated contact in its options (the orchestration calibrates it first)."""
    from comparison.solvers import solver_function
    from studies.distributed import check_code

    if expected_code:
        check_code(expected_code, task.design)
    solver, options = task.runs[0]
    ds = (cached or {}).get(solver)
    from_cache = ds is not None
    try:
        if ds is None:
            ds = solver_function(solver)(task.design, task.case, case_name=task.case_name, progress=False,
                                         **dict(options))
        stats = sample_statistics(ds, task.design, settle_s=task.settle_s)
        from comparison.metrics import non_finite

        bad = non_finite(stats)  # the shared finite check: a NaN statistic would drop out of the percentiles
        if bad:
            raise SolverError(f"statistic {bad[0]} = {stats[bad[0]]!r} is not a finite number"
                              + (f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""))
    except ThreeRingError as exc:
        raise type(exc)(f"{task.label}: {exc}") from None
    bearings = [str(v) for v in ds["bearing"].values] if "bearing" in ds.coords else []
    return SampleResult(index=task.index, stats=stats, from_cache=from_cache,
                        solver_wall_time_s=float(ds.attrs.get("wall_time_s", float("nan"))),
                        new={solver: ds} if (keep and not from_cache) else {}, bearings=bearings)


# ---------------------------------------------------------------------------------------------------------------
# Summary, figures, files
# ---------------------------------------------------------------------------------------------------------------


def study_table(design, varies: Sequence[Vary], values, samples, *, bearings: Sequence[str]):
    """(columns, rows) of a study's table: per sample its number, the drawn values (of a pitch list its F_p) and the
    statistics of its run (``samples``: the :class:`SampleResult` s in the order of the draws)."""
    columns = [("sample", "sample number (0-based, the order of the draws)")]
    columns += [(v.field.column, f"total cumulative pitch deviation F_p (peak to peak) of the per-tooth {v.field.name} "
                 f"drawn from {v.dist.text}, m" if v.field.whole_list else f"drawn value of {v.field.name} (SI): "
                 f"nominal {v.field.nominal!r} + a deviation from {v.dist.text}") for v in varies]
    columns += statistic_columns(design, bearings)
    rows = []
    for j, res in enumerate(samples):
        row: dict[str, object] = {"sample": j}
        row.update({v.field.column: table_value(v.field, values[k][j]) for k, v in enumerate(varies)})
        row.update(res.stats)
        rows.append(row)
    return columns, rows


def drawn_lists(varies: Sequence[Vary], values) -> dict[str, np.ndarray]:
    """The per-tooth values drawn for the whole pitch lists (nominal + drawn, (samples, teeth)), by field name."""
    return {v.field.name: np.asarray(v.field.nominal_list) + values[k] for k, v in enumerate(varies)
            if v.field.whole_list}


def study_document(design, case_name: str, case, varies: Sequence[Vary], options: dict, *, solver: str,
                   samples: int, seed: int, spec, workers: int, wall: float, pct: dict, nominal: dict,
                   columns, cached: int, computed: int) -> dict:
    """The content of ``montecarlo.json`` (before its ``files``): the study's inputs, the load-sharing factor's
    percentiles, the nominal run's statistics, every percentile and the column descriptions."""
    from reducer.digest import design_hash
    from reducer.results import suite_version
    from reducer.units import rad_per_s_to_rpm

    ls = pct["load_sharing_max"]
    return {
        "schema": SCHEMA_VERSION,
        "suite_version": suite_version(),
        "design": design.name,
        "design_sha256": design_hash(design),
        "case": case_name,
        "input_speed_rpm": rad_per_s_to_rpm(case.input_speed_rad_per_s),
        "load_torque_N_m": case.load_torque_N_m,
        "duration_s": case.duration_s,
        "solver": solver,
        "solver_options": {k: v for k, v in options.items() if k != "contact"},
        "samples": samples,
        "seed": seed,
        "vary": [{"field": v.field.name, "column": v.field.column, "distribution": v.dist.text,
                  "nominal_si": v.field.nominal, "kind": v.dist.kind, "a_si": v.dist.a, "b_si": v.dist.b,
                  **({"grade": v.dist.grade} if v.dist.kind == "iso1328" else {})}
                 for v in varies],
        "load_sharing_max_p50": ls["p50"],
        "load_sharing_max_p95": ls["p95"],
        "load_sharing_max_p99": ls["p99"],
        "load_sharing_max_nominal": nominal["load_sharing_max"],
        "wall_time_s": wall,
        "workers": workers,
        "scheduler": spec.scheduler,
        "runs_from_cache": cached,
        "runs_computed": computed,
        "nominal": nominal,
        "percentiles": pct,
        "columns": dict(columns),
    }


def percentiles(rows: Sequence[dict], columns: Sequence[str]) -> dict[str, dict[str, float]]:
    """Per column: p1, p5, p50, p95, p99 (numpy's linear interpolation), mean, std (ddof 1), min, max."""
    out = {}
    for c in columns:
        x = np.array([r[c] for r in rows], dtype=float)
        x = x[np.isfinite(x)]
        if x.size == 0:
            continue
        d = {f"p{q}": float(np.percentile(x, q)) for q in PERCENTILES}
        d.update(mean=float(x.mean()), std=float(x.std(ddof=1)) if x.size > 1 else 0.0, min=float(x.min()),
                 max=float(x.max()))
        out[c] = d
    return out


def plot_histograms(rows, *, nominal: dict | None, bearings: Sequence[str]):
    """Histograms of the load-sharing factor, the mesh-band amplitude and the largest plate-bearing and output-bearing
    loads over the samples; the nominal run and the 50th/95th percentiles marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plate_bearings = [b for b in bearings if b != "output"]
    panels = [("load_sharing_max", "load-sharing factor max N F_i / sum F", lambda r: r["load_sharing_max"]),
              ("mesh_band_amplitude_max_N", "mesh-band amplitude (k f_m +- j f_c), largest plate [N]",
               lambda r: r["mesh_band_amplitude_max_N"])]
    if plate_bearings:
        panels.append(("plate_bearing_max", "largest plate-bearing load [N]",
                       lambda r: max(r[f"bearing_{b}_max_N"] for b in plate_bearings)))
    if "output" in bearings:
        panels.append(("output_bearing_mean", "output-bearing mean load [N]", lambda r: r["bearing_output_mean_N"]))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8), squeeze=False)
    for ax, (_key, label, value) in zip(axes[0], panels, strict=True):
        x = np.array([value(r) for r in rows], dtype=float)
        ax.hist(x, bins=max(5, min(40, int(math.sqrt(x.size)) * 2)), color="C0", alpha=0.8)
        for q, style in ((50, "--"), (95, ":")):
            ax.axvline(np.percentile(x, q), color="k", linestyle=style, label=f"p{q}")
        if nominal is not None:
            ax.axvline(value(nominal), color="C3", label="nominal")
        ax.set_xlabel(label, fontsize=8)
        ax.set_ylabel("samples")
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{len(rows)} samples")
    fig.tight_layout()
    return fig


def plot_scatter(rows, varies: Sequence[Vary], *, nominal: dict | None):
    """Each varied field (in the unit of its distribution) against the load-sharing factor, one panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = max(1, len(varies))
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False)
    y = np.array([r["load_sharing_max"] for r in rows], dtype=float)
    for ax, v in zip(axes[0], varies, strict=False):
        x = np.array([r[v.field.column] for r in rows], dtype=float) / v.dist.factor
        ax.scatter(x, y, s=10, alpha=0.7)
        if nominal is not None:
            ax.axhline(nominal["load_sharing_max"], color="C3", label="nominal")
            ax.legend(fontsize=7)
        ax.set_xlabel(f"{v.field.name} [{v.dist.unit or '1'}]", fontsize=8)
        ax.set_ylabel("load-sharing factor max")
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def table_dataset(rows, columns: Sequence[tuple[str, str]], *, attrs: dict, arrays: dict | None = None):
    """The table as an xarray Dataset along ``sample`` (one variable a column; netCDF-safe names); ``arrays``:
    name -> (samples, teeth) per-tooth values drawn (dimension ``tooth_<name>``)."""
    import json

    import xarray as xr

    data = {}
    for c, desc in columns:
        if c == "sample":
            continue
        safe = re.sub(r"[^A-Za-z0-9_.\-]", "_", c)
        data[safe] = ("sample", np.array([r[c] for r in rows], dtype=float), {"long_name": desc, "column": c})
    for name, values in (arrays or {}).items():
        safe = re.sub(r"[^A-Za-z0-9_.\-]", "_", name)
        data[f"{safe}_m"] = (("sample", f"tooth_{safe}"), np.asarray(values, dtype=float),
                             {"long_name": f"drawn per-tooth position deviations of {name} (nominal + drawn), m"})
    ds = xr.Dataset(data, coords={"sample": np.array([int(r["sample"]) for r in rows])})
    ds.attrs.update({k: (v if isinstance(v, (str, int, float)) else json.dumps(v)) for k, v in attrs.items()})
    return ds


def output_names() -> list[str]:
    """The files a study writes into its folder (besides its owned ``cache/``)."""
    return [*FIGURES, "montecarlo.csv", "montecarlo.nc", "percentiles.csv", "montecarlo.json"]


def write_outputs(out, rows, columns: Sequence[tuple[str, str]], *, doc: dict, varies: Sequence[Vary],
                  nominal: dict | None, bearings: Sequence[str], arrays: dict | None = None) -> dict[str, object]:
    """Write the figures, ``montecarlo.csv``, ``montecarlo.nc``, ``percentiles.csv`` and (last)
    ``montecarlo.json`` into ``out`` (an :class:`reducer.io.OutputDir` or a path), each atomically; a file of
    those names that threering did not write there is refused. Returns name -> path."""
    import io
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from comparison.metrics import json_safe
    from reducer.io import OutputDir
    from studies.sweep import csv_text

    if not isinstance(out, OutputDir):
        with OutputDir(out, command="montecarlo") as od:
            return write_outputs(od, rows, columns, doc=doc, varies=varies, nominal=nominal, bearings=bearings,
                                 arrays=arrays)
    for name in output_names():
        out.path(name)  # refuse a foreign file before anything is written
    with out.transaction():  # the files of this result move into place together
        paths: dict[str, object] = {}
        for name, fig in ((FIGURES[0], plot_histograms(rows, nominal=nominal, bearings=bearings)),
                          (FIGURES[1], plot_scatter(rows, varies, nominal=nominal))):
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=100)
            plt.close(fig)
            paths[name] = out.write_bytes(name, buf.getvalue())
        names = [c for c, _ in columns]
        paths["montecarlo.csv"] = out.write_text("montecarlo.csv", csv_text(rows, names))
        # the seed as decimal text: netCDF-3 attributes hold at most 32-bit integers, and numpy takes any
        # non-negative integer as a seed (int(ds.attrs["seed"]) gives it back exactly)
        ds = table_dataset(rows, columns, attrs={"schema": SCHEMA_VERSION, "design": doc["design"],
                                                 "seed": str(int(doc["seed"])), "vary": doc["vary"]}, arrays=arrays)
        paths["montecarlo.nc"] = out.save("montecarlo.nc",
                                          lambda tmp: ds.to_netcdf(tmp, engine="scipy", format="NETCDF3_64BIT"))
        pct = doc["percentiles"]
        head = ["statistic", *[f"p{q}" for q in PERCENTILES], "mean", "std", "min", "max"]
        lines = [head] + [[c, *[repr(pct[c][h]) for h in head[1:]]] for c in pct]
        paths["percentiles.csv"] = out.write_text("percentiles.csv", "".join(",".join(line) + "\n" for line in lines))
        files = {**paths, "montecarlo.json": out.root / "montecarlo.json"}
        doc = {**doc, "files": {k: str(v) for k, v in files.items()}}
        paths["montecarlo.json"] = out.write_text("montecarlo.json", json.dumps(json_safe(doc), indent=2) + "\n")
    return paths
