"""Regression statistics: the judged metrics' statistics of short runs of both solvers, under ``tests/golden/``.

One JSON file per design and golden run, ``tests/golden/<design name>/<run>.json``, holds for a short run of one
case (:data:`SHORT_RUNS`: ``lumped_ltca`` and ``mbsim_involute`` the judged columns of ``threering compare`` (the
LTCA mesh and the involute contact: reducer's tooth-pair model); ``lumped`` the Table-2 lumped model, support crank
free, 13 DOF; ``lumped_prescribed`` the paper's 12-DOF model; ``mbsim`` the mesh contact; ``mbsim_planar`` its
planar contact) the statistics of :func:`comparison.metrics.order_statistics` of the :data:`GUARDED` families (mean
mesh force per plate and mean output speed, loaded static TE, the mesh bands of the mesh force, the output speed
and acceleration and the loaded TE), for the free support crank also :data:`EXTRA_FAMILIES` (crank-order line,
bearing loads, support-crank lag), and the lumped model's plate phases where the mesh line is a property of the
model. The keys are the metric keys of ``metrics.json``. Each file names the command that produced it, the suite
version and the design's digest (``design_sha256``): :func:`load_golden` refuses a golden made for other design
data.

The tolerances guard *reproducibility of one solver*, not agreement between two models. Each statistic's
bound is ``min(atol + rtol |value|, cap |value|)``: ``atol`` is NOISE_FACTOR x the noise measured when the
golden was written (MuJoCo runs: :func:`measure_noise`), ``rtol`` the code's floor and ``cap`` the code's
ceiling (:data:`GUARD_LIMITS`), so that no golden file can switch its guard off. Reasons and measured numbers:
docs/comparison.md, "Regression statistics".
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from comparison import metrics as M
from comparison.metrics import GuardLimits
from reducer.errors import DesignError
from reducer.gears import InternalPair
from reducer.resources import data_dir
from reducer.results import suite_version

GOLDEN_DIR = data_dir("comparison.golden")  # tests/golden/ of the repository, packaged (reducer.resources)
GOLDEN_SCHEMA = "threering.golden/2"


@dataclass(frozen=True)
class ShortRun:
    """The short case a golden file's statistics come from: a case of the design with a shorter
    duration/ramp, run by ``solver`` with ``options``; ``extra`` names statistic families guarded beside
    :data:`GUARDED` (only where the run defines them)."""

    case: str
    duration_s: float
    ramp_time_s: float
    options: tuple[tuple[str, object], ...] = ()
    solver: str = ""  # default: the golden run's name
    extra: tuple[str, ...] = ()

    def apply(self, design):
        case = design.case(self.case).with_changes(duration_s=self.duration_s, ramp_time_s=self.ramp_time_s)
        return self.case, case


# Short enough for CI on two cores (docs/benchmarks.md, "Whole commands"); long enough for one crank
# revolution in the window, so that means are cycle means and the crank-order amplitude exists.
# "lumped" is the variant the comparison judges (support crank free, as the mechanism and MuJoCo);
# "lumped_prescribed" guards the paper's 12-DOF model.
SHORT_RUNS: dict[str, ShortRun] = {
    "lumped": ShortRun(case="vp360", duration_s=0.25, ramp_time_s=0.05, options=(("support_crank", "free"),),
                       solver="lumped", extra=("mesh_force.crank_order_1", "bearing.mean_load")),
    "lumped_prescribed": ShortRun(case="vp360", duration_s=0.25, ramp_time_s=0.05,
                                  options=(("support_crank", "prescribed"),), solver="lumped"),
    "mbsim": ShortRun(case="vp360", duration_s=0.25, ramp_time_s=0.05, solver="mbsim",
                      options=(("contact_model", "mesh"),),
                      extra=("mesh_force.crank_order_1", "bearing.mean_load")),  # its support crank is free too
    # the planar contact of the same model (mbsim.contacts.planar_kernel): guarded on its own, so that a change of
    # either contact shows; tests/mbsim/test_planar.py holds the two together
    "mbsim_planar": ShortRun(case="vp360", duration_s=0.25, ramp_time_s=0.05, solver="mbsim",
                             options=(("contact_model", "planar"),),
                             extra=("mesh_force.crank_order_1", "bearing.mean_load")),
    # the judged columns of threering compare (comparison.columns): both from reducer's tooth-pair model
    "lumped_ltca": ShortRun(case="vp360", duration_s=0.25, ramp_time_s=0.05, solver="lumped",
                            options=(("stiffness_model", "ltca"), ("support_crank", "free")),
                            extra=("mesh_force.crank_order_1", "bearing.mean_load")),
    "mbsim_involute": ShortRun(case="vp360", duration_s=0.25, ramp_time_s=0.05, solver="mbsim",
                               options=(("contact_model", "involute"),),
                               extra=("mesh_force.crank_order_1", "bearing.mean_load")),
}
# A plate's mesh-frequency phase is a statistic only where that component is a property of the model: an
# amplitude of at least this fraction of T / (N r_b1) (the lumped model's smallest, 5.9 N on 6.2 kN for the
# shipped design, is 1e-3; MuJoCo's 0.02-0.04 N there are contact noise whose phase a rebuild moves by 0.8 rad).
PHASE_AMPLITUDE_FLOOR = 1e-4
GOLDEN_RUNS = tuple(SHORT_RUNS)


def solver_of(run_name: str) -> str:
    """The solver (lumped, mbsim) of golden run ``run_name``."""
    if run_name not in SHORT_RUNS:
        raise DesignError(f"--solvers: golden run {run_name!r} is not allowed; one of {GOLDEN_RUNS}")
    return SHORT_RUNS[run_name].solver or run_name


# The guarded families: the judged metrics of comparison.metrics (kinds invariant, quasi-static, dynamic) on
# the short run's window, and the lumped model's plate phases. ``extra`` of a ShortRun adds EXTRA_FAMILIES.
GUARDED = ("output_speed.mean", "mesh_force.mean", "transmission_error.mean", "mesh_force.mesh_band",
           "output_speed.ripple_mesh_band", "output_acceleration.mesh_band", "transmission_error.mesh_band",
           "mesh_force.phase")
EXTRA_FAMILIES = ("mesh_force.crank_order_1", "bearing.mean_load", "support_crank.mean_deviation")


# Per family, in code (not in the golden file): the guards of the judged metrics are their METRICS entries'
# (comparison.metrics.GuardLimits: floor and cap), and the plate phases are this module's own statistic.
GUARD_LIMITS: dict[str, GuardLimits] = {
    **{family: spec.guard for family, spec in M.METRICS.items() if isinstance(spec.guard, GuardLimits)},
    "mesh_force.phase": GuardLimits(0.02, 0.05),
}


def missing_guard_decisions(metrics: dict | None = None) -> list[str]:
    """The families of ``metrics`` (default :data:`comparison.metrics.METRICS`) whose entry decides nothing about
    the goldens: neither :class:`~comparison.metrics.GuardLimits` nor a reason not to guard them."""
    specs = M.METRICS if metrics is None else metrics
    return [family for family, spec in specs.items()
            if not (isinstance(spec.guard, GuardLimits) or (isinstance(spec.guard, str) and spec.guard.strip()))]
# The measured noise of a MuJoCo run (the spread of its statistics when the calibrated contact stiffness is
# moved by +-NOISE_PERTURBATION, a round-off-sized change that stands in for another platform's arithmetic:
# contact dynamics amplify it) times NOISE_FACTOR is the golden's absolute tolerance, floored as above.
NOISE_PERTURBATION = 1e-9
NOISE_FACTOR = 10.0


def command_for(run_name: str, design) -> str:
    """The command that (re)produces a golden file."""
    from reducer.design import DEFAULT_DESIGN, DESIGNS_DIR

    path = Path(design.path) if design.path else None
    if path is None or path == DEFAULT_DESIGN:
        design_opt = ""
    elif path.parent == DESIGNS_DIR:
        design_opt = f" --design models/designs/{path.name}"  # shipped: as typed from the repository root
    else:
        design_opt = f" --design {path}"
    return f"threering regress --update --solvers {run_name}{design_opt}"


def statistics(ds, design, *, settle_s: float = M.DEFAULT_SETTLE_S, extra: tuple[str, ...] = ()) -> dict[str, object]:
    """The guarded statistics of one result: {"window": {...}, "values": {key: value}}; ``extra``: families
    guarded beside :data:`GUARDED` (a :class:`ShortRun`'s ``extra``, from :data:`EXTRA_FAMILIES`). The values
    are those of :func:`comparison.metrics.order_statistics` (the judged metrics' definitions), and the plate
    phases of the mesh-frequency line where it reaches :data:`PHASE_AMPLITUDE_FLOOR` of T / (N r_b1)."""
    window = M.steady_window([ds], design, settle_s=settle_s)
    order, _, _ = M.order_statistics(ds, design, window)
    old = M.solver_statistics(ds, design, window, harmonics=1)
    load = float(ds.attrs.get("case_load_torque_N_m", 0.0))
    floor = PHASE_AMPLITUDE_FLOOR * load / (design.layout.n_plates * InternalPair.from_design(design).base_radius1)
    families = set(GUARDED) | set(extra)
    values = {k: v for k, v in order.items() if M.family(k) in families}
    for key, value in old.items():  # the phase of a component at noise level is not a statistic of the model
        if M.family(key) == "mesh_force.phase" and old.get(f"_amplitude_for_phase.{key.split('.')[-1]}", 0.0) >= floor:
            values[key] = value
    return {"window": window.as_dict(), "values": values}


def _tolerance(key: str, noise: float | None) -> dict[str, object]:
    """The tolerance entry of one statistic: the measured noise x NOISE_FACTOR as atol (0 when not measured),
    the code's floor as rtol (phases: the larger of the two as atol)."""
    lim = GUARD_LIMITS[M.family(key)]
    if M.family(key) == "mesh_force.phase":
        return {"rtol": 0.0, "atol": max(lim.floor, NOISE_FACTOR * (noise or 0.0)), "angle": True}
    return {"rtol": lim.floor, "atol": NOISE_FACTOR * (noise or 0.0)}


def golden_document(stats: dict, *, design, solver: str, case_name: str, case, noise: dict | None = None) -> dict:
    """A golden file's content: every statistic with its tolerance, the command and versions, the design's
    digest. ``solver`` is the golden run's name (a key of :data:`SHORT_RUNS`); ``noise`` (key -> measured
    spread, :func:`measure_noise`) sets the absolute tolerances of a MuJoCo run."""
    from reducer.digest import design_hash

    noise = noise or {}
    entries = {}
    for key, value in stats["values"].items():
        entries[key] = {"value": value, **_tolerance(key, noise.get(key)),
                        **({"measured_noise": noise[key]} if key in noise else {})}
    run = SHORT_RUNS[solver]
    return {
        "schema": GOLDEN_SCHEMA,
        "design": design.name,
        "design_sha256": design_hash(design),
        "solver": solver_of(solver),
        "run": solver,
        "case": case_name,
        "case_changes": {"duration_s": run.duration_s, "ramp_time_s": run.ramp_time_s},
        "options": dict(run.options),
        "command": command_for(solver, design),
        "suite_version": suite_version(),
        "window": stats["window"],
        "tolerance_rule": (f"bound = min(atol + rtol |value|, cap |value|): atol = {NOISE_FACTOR:g} x the measured "
                           f"noise (contact stiffness x (1 +- {NOISE_PERTURBATION:g})) where measured, rtol and "
                           "cap from comparison.regress.GUARD_LIMITS (code)"),
        "statistics": entries,
    }


def golden_path(design, solver: str, *, golden_dir: Path = GOLDEN_DIR) -> Path:
    """``golden_dir/<design name>/<run>.json``, both names checked by the safe-name rule (reducer.io)."""
    from reducer.io import safe_join

    return safe_join(golden_dir, design.name, f"{solver}.json", field="name")


def load_golden(design, solver: str, *, golden_dir: Path = GOLDEN_DIR, check_design: bool = True) -> dict:
    """The golden document of run ``solver`` for ``design``; refused (DesignError) when absent, of another
    schema, or - with ``check_design`` - made for other design data (its ``design_sha256`` is not the digest of
    ``design``: a golden of the same name but other numbers guards nothing)."""
    from reducer.digest import design_hash

    path = golden_path(design, solver, golden_dir=golden_dir)
    if not path.is_file():
        raise DesignError(
            f"golden statistics {str(path)!r} do not exist for design {design.name!r}, solver {solver!r}; "
            f"create them on purpose with: {command_for(solver, design)}"
        )
    doc = read_golden(path, solver=solver, design=design)
    if check_design and doc.get("design_sha256") != design_hash(design):
        raise DesignError(
            f"golden file {str(path)!r} was made for other design data (design_sha256 "
            f"{str(doc.get('design_sha256'))[:12]}..., this design {design_hash(design)[:12]}...); "
            f"regenerate it on purpose with: {command_for(solver, design)}"
        )
    return doc


GOLDEN_KEYS = ("schema", "design", "design_sha256", "solver", "run", "command", "window", "statistics")


class CorruptGoldenError(DesignError):
    """A golden file that is unreadable, truncated or holds what no golden may (a non-finite number, a tolerance
    that is not finite and positive, a key missing): refused in one line naming the file and the key."""


def read_golden(path: Path, *, solver: str | None = None, design=None) -> dict:
    """The golden document at ``path``, checked on read (:class:`CorruptGoldenError` in one line naming the file
    and the key otherwise): a JSON object of :data:`GOLDEN_SCHEMA` with the keys :data:`GOLDEN_KEYS`, at least one
    statistic, every statistic of a guarded family with a finite ``value``, ``rtol`` and ``atol`` finite and
    >= 0 and its bound ``atol + rtol |value|`` > 0 (a zero bound would fail on round-off; a non-finite one would
    pass anything). ``json`` reads ``NaN`` and ``Infinity``, so these are looked for here."""
    from reducer.errors import CorruptFileError
    from reducer.io import read_json

    fix = f"; regenerate it on purpose with: {command_for(solver, design)}" if solver and design is not None else ""
    where = f"golden file {str(path)!r}"
    try:
        doc = read_json(path, "golden file")
    except CorruptFileError as exc:
        raise CorruptGoldenError(f"{exc}{fix}") from None
    if doc.get("schema") != GOLDEN_SCHEMA:
        raise CorruptGoldenError(f"{where}: key 'schema' is {doc.get('schema')!r}; expected {GOLDEN_SCHEMA!r}{fix}")
    for key in GOLDEN_KEYS:
        if key not in doc:
            raise CorruptGoldenError(f"{where}: key {key!r} is missing{fix}")
    stats = doc["statistics"]
    if not isinstance(stats, dict) or not stats:
        raise CorruptGoldenError(f"{where}: key 'statistics' is not a non-empty object{fix}")

    def number(key: str, entry: dict, field: str) -> float:
        v = entry.get(field) if isinstance(entry, dict) else None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise CorruptGoldenError(f"{where}: key 'statistics.{key}.{field}' = {v!r} is not a finite number{fix}")
        return float(v)

    for key, entry in stats.items():
        if not isinstance(entry, dict):
            raise CorruptGoldenError(f"{where}: key 'statistics.{key}' is not an object{fix}")
        if M.family(key) not in GUARD_LIMITS:
            raise CorruptGoldenError(f"{where}: key 'statistics.{key}': family {M.family(key)!r} is not guarded; "
                                     f"one of {tuple(GUARD_LIMITS)}{fix}")
        value = number(key, entry, "value")
        rtol, atol = number(key, entry, "rtol"), number(key, entry, "atol")
        if rtol < 0 or atol < 0:
            raise CorruptGoldenError(f"{where}: key 'statistics.{key}': rtol {rtol!r} and atol {atol!r} must be >= 0"
                                     f"{fix}")
        if not atol + rtol * abs(value) > 0:
            raise CorruptGoldenError(f"{where}: key 'statistics.{key}': the tolerance atol + rtol |value| is 0; it "
                                     f"must be > 0{fix}")
    return doc


@dataclass(frozen=True)
class Deviation:
    """One statistic out of (or missing from) its golden tolerance."""

    key: str
    value: float | None
    golden: float | None
    bound: float
    difference: float | None

    def __str__(self) -> str:
        if self.value is None:
            return f"{self.key}: missing from the recomputed statistics (golden {self.golden:.6g})"
        if self.golden is None:
            return f"{self.key}: not in the golden file (now {self.value:.6g})"
        if not all(math.isfinite(float(x)) for x in (self.value, self.golden, self.bound)):
            return (f"{self.key}: {self.value:.6g}, golden {self.golden:.6g}, tolerance {self.bound:.4g}: not a "
                    "finite comparison (a non-finite number fails)")
        return (f"{self.key}: {self.value:.6g}, golden {self.golden:.6g}, difference {self.difference:+.4g} "
                f"exceeds the tolerance {self.bound:.4g}")


def check_against(stats: dict, golden: dict) -> list[Deviation]:
    """Statistics out of tolerance (empty when all hold), and statistics present on one side only. Phases
    exist only where the mesh-frequency amplitude reaches :data:`PHASE_AMPLITUDE_FLOOR` (:func:`statistics`),
    so a component crossing that floor shows as a missing or new statistic."""
    out = []
    values = stats["values"]
    gstats = golden["statistics"]
    for key, g in gstats.items():
        v = values.get(key)
        if v is None:
            out.append(Deviation(key, None, g["value"], 0.0, None))
            continue
        diff = v - g["value"]
        if g.get("angle"):
            diff = (diff + math.pi) % (2 * math.pi) - math.pi
        bound = guard_bound(key, g)
        if not M.within(v, g["value"], bound, angle=bool(g.get("angle"))):  # NaN anywhere fails
            out.append(Deviation(key, v, g["value"], bound, diff))
    for key in values:
        if key not in gstats:
            out.append(Deviation(key, values[key], None, 0.0, None))
    return out


def guard_bound(key: str, entry: dict) -> float:
    """The bound of one golden statistic: the file's ``atol + rtol |value|``, capped by the code's
    :data:`GUARD_LIMITS` (``cap |value|``; angles: ``cap`` rad). A family the code does not know is refused."""
    fam = M.family(key)
    if fam not in GUARD_LIMITS:
        raise DesignError(f"golden statistic {key!r}: family {fam!r} is not guarded; one of {tuple(GUARD_LIMITS)}")
    lim = GUARD_LIMITS[fam]
    stated = float(entry["atol"]) + float(entry["rtol"]) * abs(float(entry["value"]))
    cap = lim.cap if entry.get("angle") else lim.cap * abs(float(entry["value"]))
    return min(stated, cap)


def diff_text(old: dict | None, new: dict) -> str:
    """Human-readable diff of two golden documents' statistics (for ``--update``)."""
    lines = []
    old_stats = (old or {}).get("statistics", {})
    for key, entry in new["statistics"].items():
        if key not in old_stats:
            lines.append(f"+ {key}: {entry['value']:.8g}")
            continue
        a, b = old_stats[key]["value"], entry["value"]
        if a != b:
            rel = (b - a) / abs(a) if a else float("inf")
            lines.append(f"~ {key}: {a:.8g} -> {b:.8g} ({100 * rel:+.4f}%)")
    for key in old_stats:
        if key not in new["statistics"]:
            lines.append(f"- {key}: {old_stats[key]['value']:.8g}")
    return "\n".join(lines) if lines else "(no change)"


def compute(design, solver: str, *, progress: bool = False, run_fn=None, **run_options):
    """Run golden run ``solver``'s short case on ``design`` (with its options, and ``run_options`` on top):
    (dataset, statistics, case_name, case)."""
    short = SHORT_RUNS[solver]
    case_name, case = short.apply(design)
    if run_fn is None:
        from comparison.solvers import solver_function

        run_fn = solver_function(solver_of(solver))
    ds = run_fn(design, case, case_name=case_name, progress=progress, **{**dict(short.options), **run_options})
    return ds, statistics(ds, design, extra=short.extra), case_name, case


def measure_noise(design, solver: str, stats: dict, *, progress: bool = False) -> dict[str, float]:
    """The measured noise of a MuJoCo golden run: the largest change of each statistic when the run is repeated
    (run-to-run) and when the calibrated contact stiffness is moved by +-:data:`NOISE_PERTURBATION` (platform
    noise: three more runs). Empty for the lumped runs (a smooth, deterministic solver: their tolerances are the
    code's floors)."""
    if solver_of(solver) != "mbsim":
        return {}
    from dataclasses import replace as dc_replace

    from mbsim import contacts
    from mbsim.builder import BuildOptions
    from mbsim.calibrate import contact_for

    short = SHORT_RUNS[solver]
    _, case = short.apply(design)
    options = dict(short.options)
    contact_model = options["contact_model"]
    calibrated = contacts.get(contact_model).calibrated
    if calibrated:
        contact = contact_for(design, case, options=BuildOptions(contact_model=contact_model))
    spread: dict[str, float] = {k: 0.0 for k in stats["values"]}
    for sign in (0.0, 1.0, -1.0):
        if calibrated:  # the calibrated contact stiffness moved
            moved = dc_replace(contact, stiffness_N_per_m=contact.stiffness_N_per_m * (1 + sign * NOISE_PERTURBATION))
            _, other, _, _ = compute(design, solver, progress=progress, contact=moved)
        else:  # a contact whose stiffness is the tooth compliance: the material's modulus moved
            e = design.material.youngs_modulus_Pa * (1 + sign * NOISE_PERTURBATION)
            _, other, _, _ = compute(dc_replace(design, material=dc_replace(design.material, youngs_modulus_Pa=e)),
                                     solver, progress=progress)
        for key, value in stats["values"].items():
            v = other["values"].get(key)
            if v is None or not math.isfinite(v):
                spread[key] = math.inf
                continue
            d = v - value
            if M.family(key) == "mesh_force.phase":
                d = (d + math.pi) % (2 * math.pi) - math.pi
            spread[key] = max(spread[key], abs(d))
    return spread
