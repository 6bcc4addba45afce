"""Operating-point sweeps: every (input speed, load torque) pair through one or both solvers and the statics.

A sweep is a grid of :class:`Point` s (input speed in rad/s, load torque in N m: SI inside; r/min only at the
command line). Each point is one case of the design (:func:`point_case`: the base case with the point's speed
and torque, and by default the short duration of ``threering compare``: ramp + settle + 1.05 crank
revolutions at the point's speed). Per point and solver the run is cached as :func:`studies.cache.run_or_load`
caches it (the same file names, keys and checked records, so a cache directory makes a rerun reuse its results,
also those of ``compare``), and the quasi-static reference :func:`comparison.statics.solve_statics` is solved for
the same case.

Statistics are those of :mod:`comparison.metrics` (:func:`~comparison.metrics.steady_window`,
:func:`~comparison.metrics.solver_statistics`, :func:`~comparison.metrics.statics_statistics`), each solver on its
own steady window, so that a row does not depend on which other solvers ran. One row per point and solver
(:func:`columns` names them, units in the names; the descriptions of the judged metrics' columns are their
:data:`comparison.metrics.METRICS` entries').

The points run as the tasks of :func:`studies.orchestrate.run_tasks` (the job :func:`run_point`): a calibrated
MuJoCo contact is calibrated once per load torque that needs it and kept in the cache, cached results are looked up
by the client, the rest runs on the Dask layer. :func:`write_outputs` is the one function that touches the disk
(atomically); the figures are pure functions of the rows (:func:`plot_mean_force`, ...), so ``sweep.json`` redraws
them (:func:`load_rows`).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from comparison.solvers import SOLVERS
from mbsim.contacts import registry as contacts
from reducer.errors import DesignError, ThreeRingError
from reducer.units import rpm_to_rad_per_s
from studies.orchestrate import StudyTask

log = logging.getLogger(__name__)

SCHEMA_VERSION = "threering.sweep/1"
FIGURES = ("mean_mesh_force.png", "mesh_force_rms.png", "output_speed_ripple.png")


# ---------------------------------------------------------------------------------------------------------------
# Input
# ---------------------------------------------------------------------------------------------------------------


def parse_values(option: str, text: str, *, unit: str, positive: bool, example: str = "",
                 reason: str = "") -> tuple[float, ...]:
    """Comma-separated numbers of command-line option ``option`` (in ``unit``), distinct, finite and > 0
    (``positive``) or >= 0. Raises :class:`DesignError` naming the option, the value and what is allowed."""
    bound = "> 0" if positive else ">= 0"
    allowed = (f"allowed: a comma-separated list of distinct finite numbers in {unit}, each {bound}"
               + (f" ({reason})" if reason else "") + (f", e.g. {example}" if example else ""))
    items = [s.strip() for s in str(text).split(",")]
    if not text or not str(text).strip() or any(not s for s in items):
        raise DesignError(f"{option}: {text!r} is not a list of numbers; {allowed}")
    values = []
    where = f" in {text!r}" if len(items) > 1 else ""
    for s in items:
        try:
            v = float(s)
        except ValueError:
            raise DesignError(f"{option}: {s!r}{where} is not a number; {allowed}") from None
        if not math.isfinite(v) or (v <= 0 if positive else v < 0):
            raise DesignError(f"{option}: {s!r}{where} is out of range; {allowed}")
        values.append(v)
    if len(set(values)) != len(values):
        raise DesignError(f"{option}: {text!r} repeats a value; {allowed}")
    return tuple(values)


def parse_solvers(text: str) -> tuple[str, ...]:
    """``lumped``, ``mbsim`` or both, comma-separated, each at most once."""
    names = [s.strip() for s in str(text).split(",") if s.strip()]
    if not names or len(set(names)) != len(names) or any(n not in SOLVERS for n in names):
        raise DesignError(f"--solvers: {text!r} is not allowed; one or both of {', '.join(SOLVERS)}, comma-separated, "
                          "each once")
    return tuple(n for n in SOLVERS if n in names)  # a fixed order: the table does not depend on how they are typed


@dataclass(frozen=True)
class Point:
    """One operating point: input crank speed [rad/s] and load torque [N m]; ``rpm`` labels it as the user typed
    it (r/min, the table's first column: converting the speed back would print 239.99999999999997)."""

    input_speed_rad_per_s: float
    load_torque_N_m: float
    rpm: float


def grid(rpms: Sequence[float], torques: Sequence[float]) -> list[Point]:
    """Every (speed, torque) pair, speed-major in the given orders. ``rpms`` in r/min (the user's edge)."""
    return [Point(rpm_to_rad_per_s(r), float(t), float(r)) for r in rpms for t in torques]


def point_case(case, point: Point, *, settle_s: float, duration_s: float | None = None, full: bool = False):
    """The base ``case`` at ``point``: its speed and torque, and the duration.

    ``duration_s`` given: that (the ramp already fitted to it by the caller); ``full``: the case's own duration;
    otherwise the short run of ``threering compare`` at the point's speed (ramp + settle + 1.05 revolutions),
    *not* capped at the case's duration as ``compare`` caps it, so that every point's window holds one revolution.
    """
    from comparison.solvers import short_duration

    c = case.with_changes(input_speed_rad_per_s=point.input_speed_rad_per_s, load_torque_N_m=point.load_torque_N_m)
    if duration_s is not None:
        return c.with_changes(duration_s=duration_s)
    if full:
        return c
    return c.with_changes(duration_s=short_duration(c, settle_s=settle_s))


def solver_options(solver: str, *, lumped_support_crank: str = "free", mbsim_contact: str = contacts.DEFAULT):
    """Options of the solver's run (part of the cache key), as ``threering compare`` builds them."""
    from comparison.solvers import lumped_options

    if solver == "lumped":
        return lumped_options(lumped_support_crank)
    if solver == "mbsim":
        if mbsim_contact not in contacts.names():
            raise DesignError(f"--mbsim-contact: {mbsim_contact!r} is not allowed; one of {contacts.names()}")
        return {"contact_model": mbsim_contact}
    raise DesignError(f"--solvers: {solver!r} is not allowed; one of {SOLVERS}")


# ---------------------------------------------------------------------------------------------------------------
# Columns and statistics
# ---------------------------------------------------------------------------------------------------------------


def plate_labels(design) -> list[str]:
    return [f"n{i + 1}" for i in range(design.layout.n_plates)]


def metric_columns(design) -> dict[str, str]:
    """The columns of a sweep row that hold a judged metric (solver and statics), each with its family in
    :data:`comparison.metrics.METRICS`: their descriptions are its entry's."""
    out = {}
    for p in plate_labels(design):
        out |= {f"mesh_force_mean_{p}_N": "mesh_force.mean", f"statics_mesh_force_mean_{p}_N": "mesh_force.mean",
                f"mesh_force_crank_order_1_{p}_N": "mesh_force.crank_order_1",
                f"statics_mesh_force_crank_order_1_{p}_N": "mesh_force.crank_order_1"}
    return out | {"output_speed_mean_rad_per_s": "output_speed.mean", "output_bearing_mean_load_N": "bearing.mean_load",
                  "statics_output_bearing_mean_load_N": "bearing.mean_load"}


def columns(design) -> list[tuple[str, str]]:
    """(column name, description) of a sweep row, units in the names; plates ``n1..nN`` of ``design``."""
    from comparison.metrics import column_description as metric

    cols = [
        ("input_speed_rpm", "input crank speed of the point, r/min"),
        ("input_speed_rad_per_s", "input crank speed of the point, rad/s"),
        ("load_torque_N_m", "load torque of the point, N m"),
        ("solver", "lumped (with the support-crank variant of the sweep) or mbsim (with its contact model)"),
        ("closed_form_mean_mesh_force_N", "T / (N r_b1): the mean mesh force per plate of torque balance"),
    ]
    for p in plate_labels(design):
        cols += [
            (f"mesh_force_mean_{p}_N", f"{metric('mesh_force.mean', f'plate {p}')}, on the steady window"),
            (f"statics_mesh_force_mean_{p}_N", f"statics: {metric('mesh_force.mean', f'plate {p}')}, over a crank "
             "revolution"),
            (f"mesh_force_rms_varying_{p}_N", f"RMS of the varying part of plate {p}'s mesh force (mesh_force."
             "rms_varying)"),
            (f"statics_mesh_force_rms_varying_{p}_N", f"statics: RMS of plate {p}'s mesh force variation with crank "
             "angle (the slow, crank-order part only: no mesh-frequency dynamics)"),
            (f"mesh_force_crank_order_1_{p}_N", f"{metric('mesh_force.crank_order_1', f'plate {p}')}, projected on "
             "the window's time grid (metrics.solver_statistics); empty when the window holds less than a "
             "revolution"),
            (f"statics_mesh_force_crank_order_1_{p}_N", f"statics: {metric('mesh_force.crank_order_1', f'plate {p}')}"),
        ]
    cols += [
        ("output_speed_mean_rad_per_s", f"{metric('output_speed.mean')}; absolute, negative: the output turns "
         "clockwise"),
        ("kinematic_output_speed_rad_per_s", "speed_ratio x the point's input speed"),
        ("output_speed_ripple_rms_rad_per_s", "RMS of the output speed about its mean (output_speed.ripple_rms)"),
        ("output_bearing_mean_load_N", metric("bearing.mean_load", "the output bearing")),
        ("statics_output_bearing_mean_load_N", f"statics: {metric('bearing.mean_load', 'the output bearing')}"),
        ("window_crank_revolutions", "whole crank revolutions in the steady window (0: a mesh-cycle window)"),
        ("window_start_s", "start of the steady window, s"),
        ("window_end_s", "end of the steady window (end of the run), s"),
    ]
    return cols


def point_rows(design, point: Point, results: dict, statics, *, settle_s: float) -> list[dict[str, object]]:
    """The rows of one point: ``results`` maps solver name -> result dataset, ``statics`` the point's
    :class:`~comparison.statics.StaticsResult`. Missing statistics are NaN."""
    from comparison import metrics
    from reducer.gears import InternalPair
    from reducer.kinematics import speed_ratio

    nan = float("nan")
    st = metrics.statics_statistics(statics, design)
    st_rms = statics.summary()["mesh_force_variation_rms_N"]
    closed = point.load_torque_N_m / (design.layout.n_plates * InternalPair.from_design(design).base_radius1)
    rows = []
    for solver, ds in results.items():
        window = metrics.steady_window([ds], design, settle_s=settle_s)
        s = metrics.solver_statistics(ds, design, window, harmonics=1)
        row: dict[str, object] = {
            "input_speed_rpm": point.rpm,
            "input_speed_rad_per_s": point.input_speed_rad_per_s,
            "load_torque_N_m": point.load_torque_N_m,
            "solver": solver,
            "closed_form_mean_mesh_force_N": closed,
        }
        for p in plate_labels(design):
            row[f"mesh_force_mean_{p}_N"] = s.get(f"mesh_force.mean.{p}", nan)
            row[f"statics_mesh_force_mean_{p}_N"] = st.get(f"mesh_force.mean.{p}", nan)
            row[f"mesh_force_rms_varying_{p}_N"] = s.get(f"mesh_force.rms_varying.{p}", nan)
            row[f"statics_mesh_force_rms_varying_{p}_N"] = float(st_rms[p])
            row[f"mesh_force_crank_order_1_{p}_N"] = s.get(f"mesh_force.crank_order_1.{p}", nan)
            row[f"statics_mesh_force_crank_order_1_{p}_N"] = st.get(f"mesh_force.crank_order_1.{p}", nan)
        row.update({
            "output_speed_mean_rad_per_s": s["output_speed.mean"],
            "kinematic_output_speed_rad_per_s": speed_ratio(design) * point.input_speed_rad_per_s,
            "output_speed_ripple_rms_rad_per_s": s["output_speed.ripple_rms"],
            "output_bearing_mean_load_N": s.get("bearing.mean_load.output", nan),
            "statics_output_bearing_mean_load_N": st.get("bearing.mean_load.output", nan),
            "window_crank_revolutions": window.count if window.kind == "crank_revolutions" else 0,
            "window_start_s": window.start_s,
            "window_end_s": window.end_s,
        })
        rows.append({k: (float(v) if isinstance(v, float) else v) for k, v in row.items()})
    return rows


# ---------------------------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PointTask(StudyTask):
    """One point of a sweep as data for a worker (:class:`studies.orchestrate.StudyTask` and the point)."""

    point: Point

    @property
    def label(self) -> str:
        return f"point {self.point.rpm:g} r/min, {self.point.load_torque_N_m:g} N m"


@dataclass
class PointResult:
    """What a worker returns: the point's rows, per solver how its result was obtained, and the results it
    computed (``new``: solver -> dataset, only when the client keeps a cache)."""

    index: int
    rows: list[dict[str, object]]
    runs: list[dict[str, object]] = field(default_factory=list)
    new: dict[str, object] = field(default_factory=dict)


def run_point(task: PointTask, cached: dict | None = None, expected_code: dict | None = None,
              keep: bool = False) -> PointResult:
    """Run every solver of one point that ``cached`` (solver -> dataset, loaded by the client) does not hold,
    solve its statics and compute its rows (a worker's job). ``expected_code``: the client's source hash per
    solver (:func:`studies.distributed.check_code`); ``keep``: return the computed results (for the cache)."""
    from comparison.solvers import solver_function
    from comparison.statics import solve_statics
    from studies.distributed import check_code

    if expected_code:
        check_code(expected_code, task.design)
    cached = cached or {}
    results, info, new = {}, [], {}
    for solver, options in task.runs:
        ds = cached.get(solver)
        if ds is None:
            try:
                ds = solver_function(solver)(task.design, task.case, case_name=task.case_name, progress=False,
                                             **dict(options))
            except ThreeRingError as exc:
                raise type(exc)(f"{task.label}, {solver}: {exc}") from None
            if keep:
                new[solver] = ds
        results[solver] = ds
        info.append({"input_speed_rpm": task.point.rpm, "load_torque_N_m": task.point.load_torque_N_m,
                     "solver": solver, "from_cache": solver in cached, "simulated_s": float(task.case.duration_s),
                     "solver_wall_time_s": float(ds.attrs.get("wall_time_s", float("nan")))})
    try:
        statics = solve_statics(task.design, task.case)
        rows = point_rows(task.design, task.point, results, statics, settle_s=task.settle_s)
    except ThreeRingError as exc:
        raise type(exc)(f"{task.label}: {exc}") from None
    return PointResult(index=task.index, rows=rows, runs=info, new=new)


# ---------------------------------------------------------------------------------------------------------------
# Figures (pure functions of the rows)
# ---------------------------------------------------------------------------------------------------------------


def _plate_mean(row: dict, prefix: str, suffix: str) -> float:
    values = [v for k, v in row.items() if k.startswith(prefix) and k.endswith(suffix)]
    return float(sum(values) / len(values)) if values else float("nan")


_STYLE = {"lumped": dict(marker="o", linestyle="-"), "mbsim": dict(marker="s", linestyle="--"),
          "statics": dict(marker="x", linestyle=":")}


def _series(rows, *, group: str, x: str, y: Callable[[dict], float], solver: str | None):
    """{group value: (xs, ys)} sorted by x, for one solver's rows (``solver`` None: one row per point)."""
    out: dict[float, list[tuple[float, float]]] = {}
    seen = set()
    for r in rows:
        if solver is not None and r["solver"] != solver:
            continue
        key = (r["input_speed_rpm"], r["load_torque_N_m"])
        if solver is None:
            if key in seen:
                continue
            seen.add(key)
        out.setdefault(r[group], []).append((r[x], y(r)))
    return {g: tuple(zip(*sorted(v), strict=True)) for g, v in sorted(out.items())}


def _figure(rows, *, group: str, group_label: str, x: str, xlabel: str, ylabel: str, title: str,
            value: Callable[[dict], float], statics_value: Callable[[dict], float] | None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    groups = sorted({r[group] for r in rows})
    colors = {g: f"C{j % 10}" for j, g in enumerate(groups)}
    for solver in [s for s in SOLVERS if any(r["solver"] == s for r in rows)]:
        for g, (xs, ys) in _series(rows, group=group, x=x, y=value, solver=solver).items():
            ax.plot(xs, ys, color=colors[g], label=f"{solver}, {group_label(g)}", **_STYLE[solver])
    if statics_value is not None:
        for g, (xs, ys) in _series(rows, group=group, x=x, y=statics_value, solver=None).items():
            ax.plot(xs, ys, color=colors[g], label=f"statics, {group_label(g)}", **_STYLE["statics"])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def plot_mean_force(rows):
    """Mean mesh force (average over the plates) against load torque: a line per speed, per solver and statics."""
    return _figure(rows, group="input_speed_rpm", group_label=lambda g: f"{g:g} r/min", x="load_torque_N_m",
                   xlabel="load torque [N m]", ylabel="mean mesh force per plate [N]",
                   title="Mean mesh force (plate average)",
                   value=lambda r: _plate_mean(r, "mesh_force_mean_", "_N"),
                   statics_value=lambda r: _plate_mean(r, "statics_mesh_force_mean_", "_N"))


def plot_force_rms(rows):
    """RMS of the varying part of the mesh force (plate average) against speed: a line per torque and solver;
    the statics' line is its crank-angle variation only."""
    return _figure(rows, group="load_torque_N_m", group_label=lambda g: f"{g:g} N m", x="input_speed_rpm",
                   xlabel="input speed [r/min]", ylabel="RMS of the varying mesh force [N]",
                   title="Mesh-force variation (plate average; statics: crank-angle part only)",
                   value=lambda r: _plate_mean(r, "mesh_force_rms_varying_", "_N"),
                   statics_value=lambda r: _plate_mean(r, "statics_mesh_force_rms_varying_", "_N"))


def plot_output_ripple(rows):
    """RMS output-speed ripple against speed: a line per torque and solver."""
    return _figure(rows, group="load_torque_N_m", group_label=lambda g: f"{g:g} N m", x="input_speed_rpm",
                   xlabel="input speed [r/min]", ylabel="output speed ripple RMS [rad/s]",
                   title="Output-speed ripple", value=lambda r: r["output_speed_ripple_rms_rad_per_s"],
                   statics_value=None)


# ---------------------------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------------------------


def csv_text(rows, cols: Sequence[str]) -> str:
    """The table as CSV: floats at full precision (``repr``), NaN as an empty cell."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if isinstance(r[c], float) and not math.isfinite(r[c]) else
                    (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in cols])
    return buf.getvalue()


def sweep_document(rows, *, design, meta: dict, runs: list[dict]) -> dict:
    """The content of ``sweep.json``: schema, design, the sweep's options, column descriptions, rows, runs."""
    from comparison.metrics import json_safe
    from reducer.digest import design_hash
    from reducer.results import suite_version

    return json_safe({
        "schema": SCHEMA_VERSION,
        "suite_version": suite_version(),
        "design": design.name,
        "design_sha256": design_hash(design),
        **meta,
        "columns": dict(columns(design)),
        "rows": rows,
        "runs": runs,
    })


def output_names() -> list[str]:
    """The files a sweep writes into its folder (besides its owned ``cache/``)."""
    return [*FIGURES, "sweep.csv", "sweep.json"]


def write_outputs(out, rows, *, design, meta: dict, runs: list[dict]) -> dict[str, Path]:
    """Write the figures, ``sweep.csv`` and (last) ``sweep.json`` into ``out`` (an :class:`reducer.io.OutputDir`
    or a path), each atomically; a file of those names that threering did not write there is refused."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from reducer.io import OutputDir

    if not isinstance(out, OutputDir):
        with OutputDir(out, command="sweep") as od:
            return write_outputs(od, rows, design=design, meta=meta, runs=runs)
    for name in output_names():
        out.path(name)  # refuse a foreign file before anything is written
    with out.transaction():  # the files of this result move into place together
        paths = {}
        for name, fn in zip(FIGURES, (plot_mean_force, plot_force_rms, plot_output_ripple), strict=True):
            fig = fn(rows)
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=100)
            plt.close(fig)
            paths[name] = out.write_bytes(name, buf.getvalue())
        paths["sweep.csv"] = out.write_text("sweep.csv", csv_text(rows, [c for c, _ in columns(design)]))
        doc = sweep_document(rows, design=design, meta=meta, runs=runs)
        paths["sweep.json"] = out.write_text("sweep.json", json.dumps(doc, indent=2) + "\n")
    return paths


def load_rows(path: Path) -> list[dict]:
    """The rows of a ``sweep.json`` (null back to NaN), e.g. to redraw its figures."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    if doc.get("schema") != SCHEMA_VERSION:
        raise DesignError(f"sweep file {str(path)!r}: schema {doc.get('schema')!r}; expected {SCHEMA_VERSION!r}")
    return [{k: (float("nan") if v is None else v) for k, v in r.items()} for r in doc["rows"]]
