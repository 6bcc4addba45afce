"""``threering sweep``: physics of the swept table, files, parallel = serial, cache, bad input."""

from __future__ import annotations

import csv
import json
import re

import pytest

from cli.main import build_parser, main
from reducer.gears import InternalPair
from reducer.kinematics import speed_ratio
from reducer.units import rpm_to_rad_per_s
from studies import cache, orchestrate
from studies import sweep as S

RPMS = (120.0, 360.0)
TORQUES = (550.0, 1100.0)
LUMPED_ARGS = ["sweep", "--rpm", "120,360", "--torque", "550,1100", "--solvers", "lumped"]
TOL = 1e-3  # the bound asked for; the lumped model is within 6e-7, MuJoCo planar within 3e-4 (docs/sweeps.md)


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def lumped_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "lumped"
    assert main([*LUMPED_ARGS, "--out", str(out)]) == 0
    return out


def _closed_form(design, torque):
    return torque / (design.layout.n_plates * InternalPair.from_design(design).base_radius1)


def test_mean_mesh_force_is_the_closed_form_and_linear_in_torque(lumped_sweep, design):
    rows = S.load_rows(lumped_sweep / "sweep.json")
    assert len(rows) == len(RPMS) * len(TORQUES)
    plates = [f"n{i + 1}" for i in range(design.layout.n_plates)]
    by_point = {(r["input_speed_rpm"], r["load_torque_N_m"]): r for r in rows}
    assert set(by_point) == {(r, t) for r in RPMS for t in TORQUES}
    for (_rpm, torque), r in by_point.items():
        f0 = _closed_form(design, torque)
        for p in plates:
            assert abs(r[f"mesh_force_mean_{p}_N"] - f0) <= TOL * f0, (r, p)
            # the statics holds T / (N r_b1) exactly (torque balance and cyclic symmetry, a direct solve)
            assert abs(r[f"statics_mesh_force_mean_{p}_N"] - f0) <= 1e-9 * f0
    for rpm in RPMS:
        lo, hi = by_point[(rpm, TORQUES[0])], by_point[(rpm, TORQUES[1])]
        for p in plates:
            ratio = hi[f"mesh_force_mean_{p}_N"] / lo[f"mesh_force_mean_{p}_N"]
            assert abs(ratio - TORQUES[1] / TORQUES[0]) <= TOL * TORQUES[1] / TORQUES[0]


def test_mean_output_speed_is_the_kinematic_ratio_times_the_input(lumped_sweep, design):
    for r in S.load_rows(lumped_sweep / "sweep.json"):
        expected = speed_ratio(design) * rpm_to_rad_per_s(r["input_speed_rpm"])
        assert abs(r["output_speed_mean_rad_per_s"] - expected) <= TOL * abs(expected), r
        assert r["kinematic_output_speed_rad_per_s"] == pytest.approx(expected, rel=1e-12)
        assert r["window_crank_revolutions"] == 1  # the short run holds one revolution at every speed


def test_files_are_written_and_complete(lumped_sweep, design):
    names = {p.name for p in lumped_sweep.iterdir()}
    assert {"sweep.csv", "sweep.json", *S.FIGURES, "cache"} <= names
    assert not [n for n in names if n.endswith(".part")]
    for fig in S.FIGURES:
        assert (lumped_sweep / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = _csv(lumped_sweep / "sweep.csv")
    cols = [c for c, _ in S.columns(design)]
    assert list(table[0]) == cols
    assert all(all(v != "" for v in row.values()) for row in table)  # one revolution: every statistic exists
    doc = json.loads((lumped_sweep / "sweep.json").read_text())
    assert doc["schema"] == S.SCHEMA_VERSION and doc["design"] == design.name
    assert doc["solvers"] == ["lumped"] and doc["lumped_support_crank"] == "free"
    assert list(doc["columns"]) == cols
    assert len(doc["rows"]) == len(table) == len(RPMS) * len(TORQUES)
    for row_csv, row_json in zip(table, doc["rows"], strict=True):  # the CSV holds the JSON's values exactly
        for c in cols:
            v = row_json[c]
            assert (row_csv[c] == v) if isinstance(v, str) else (float(row_csv[c]) == v), c
    assert len(list((lumped_sweep / "cache").glob("lumped-*.nc"))) == len(RPMS) * len(TORQUES)


def test_a_rerun_hits_the_cache_and_gives_the_same_table(lumped_sweep, capsys):
    before = (lumped_sweep / "sweep.csv").read_text()
    assert main([*LUMPED_ARGS, "--out", str(lumped_sweep), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs_from_cache"] == len(RPMS) * len(TORQUES) and summary["runs_computed"] == 0
    assert (lumped_sweep / "sweep.csv").read_text() == before


def test_one_and_two_workers_give_the_same_table(lumped_sweep, tmp_path):
    """The module's sweep ran on the default local cluster (one worker per core); 1 and 2 workers, no cache."""
    out = tmp_path / "workers1"
    assert main([*LUMPED_ARGS, "--out", str(out), "--workers", "1", "--no-cache"]) == 0
    assert not (out / "cache").exists()
    assert (out / "sweep.csv").read_text() == (lumped_sweep / "sweep.csv").read_text()
    out = tmp_path / "jobs2"
    assert main([*LUMPED_ARGS, "--out", str(out), "--jobs", "2", "--no-cache"]) == 0  # --jobs: the old name
    assert not (out / "cache").exists()
    assert (out / "sweep.csv").read_text() == (lumped_sweep / "sweep.csv").read_text()


@pytest.mark.parametrize("contact", ["involute", "planar"])
def test_mbsim_point_and_rows_independent_of_the_other_solver(lumped_sweep, design, tmp_path, contact):
    """One MuJoCo point (the involute contact, the sweep default, and the planar one; 1100 N m has a committed
    calibration): the same closed form and kinematic ratio; its lumped row equals the lumped-only sweep's row."""
    out = tmp_path / "both"
    extra = [] if contact == "involute" else ["--mbsim-contact", contact]
    assert main(["sweep", "--rpm", "360", "--torque", "1100", "--out", str(out), *extra]) == 0
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["solvers"] == ["lumped", "mbsim"] and doc["mbsim_contact"] == contact
    rows = {r["solver"]: r for r in S.load_rows(out / "sweep.json")}
    f0 = _closed_form(design, 1100.0)
    mb = rows["mbsim"]
    for i in range(design.layout.n_plates):
        assert abs(mb[f"mesh_force_mean_n{i + 1}_N"] - f0) <= TOL * f0
    expected = speed_ratio(design) * rpm_to_rad_per_s(360.0)
    assert abs(mb["output_speed_mean_rad_per_s"] - expected) <= TOL * abs(expected)
    assert mb["window_crank_revolutions"] == 1
    alone = next(r for r in S.load_rows(lumped_sweep / "sweep.json")
                 if (r["input_speed_rpm"], r["load_torque_N_m"]) == (360.0, 1100.0))
    assert rows["lumped"] == alone
    assert not list((out / "cache").glob("contact-*.json"))  # involute: none; planar: the committed calibration
    assert len(list((out / "cache").glob("mbsim-*.nc"))) == 1


def test_the_contact_is_calibrated_once_per_torque_and_kept(design, tmp_path, monkeypatch, capsys):
    """Two speeds at one torque share one calibration, run as one task and kept by the client (the fake, sent to
    the worker by value, returns the committed contact; very short runs); a rerun finds it in the cache."""
    from mbsim import calibrate

    committed = calibrate.contact_for(design, design.case("vp360"), options=calibrate.calibration_options("planar"))

    def fake(design_, case, contact_model):
        assert design_.path is None  # the worker gets the design as data
        assert contact_model == "planar"  # the sweep's contact: its own calibration
        return committed

    monkeypatch.setattr(cache, "known_contact", lambda *a, **k: None)
    monkeypatch.setattr(orchestrate, "calibration_job", fake)
    out = tmp_path / "cal"
    argv = ["sweep", "--rpm", "360,400", "--torque", "1000", "--solvers", "mbsim", "--mbsim-contact", "planar",
            "--duration", "0.05",
            "--workers", "2", "--out", str(out), "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["contact_calibrations_N_m"] == [1000.0]
    kept = list((out / "cache").glob("contact-*.json"))
    assert len(kept) == 1 and json.loads(kept[0].read_text())["load_torque_N_m"] == 1000.0
    runs = json.loads((out / "sweep.json").read_text())["runs"]
    assert [r["from_cache"] for r in runs] == [False, False]
    monkeypatch.undo()  # the real lookup: the kept contact, no calibration
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["contact_calibrations_N_m"] == [] and summary["runs_from_cache"] == 2


@pytest.mark.parametrize(("argv", "option"), [
    (["--rpm", "", "--torque", "550"], "--rpm"),
    (["--rpm", "fast", "--torque", "550"], "--rpm"),
    (["--rpm=-120", "--torque", "550"], "--rpm"),
    (["--rpm", "0", "--torque", "550"], "--rpm"),
    (["--rpm", "120,120", "--torque", "550"], "--rpm"),
    (["--rpm", "120", "--torque=-550"], "--torque"),
    (["--rpm", "120", "--torque", "550,,1100"], "--torque"),
    (["--rpm", "120", "--torque", "nan"], "--torque"),
    (["--rpm", "120", "--torque", "0,550", "--mbsim-contact", "planar"], "--torque"),  # a calibrated contact:
    # no zero load (the involute contact, the default, takes one)
    (["--rpm", "120", "--torque", "550", "--solvers", "adams"], "--solvers"),
    (["--rpm", "120", "--torque", "550", "--solvers", ""], "--solvers"),
    (["--rpm", "120", "--torque", "550", "--jobs", "0"], "--workers"),
    (["--rpm", "120", "--torque", "550", "--workers", "0"], "--workers"),
    (["--rpm", "120", "--torque", "550", "--scheduler", "nowhere"], "--scheduler"),
    (["--rpm", "120", "--torque", "550", "--settle=-1"], "--settle"),
    (["--rpm", "120", "--torque", "550", "--duration", "0"], "--duration"),
])
def test_bad_options_exit_2_naming_the_option(argv, option, tmp_path, capsys):
    out = tmp_path / "bad"
    assert main(["sweep", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"threering sweep: error: {option}:" in err and "allowed" in err, err
    assert not out.exists()  # refused before anything ran


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_failing_point_stops_the_sweep_with_exit_2_naming_it(workers, tmp_path, capsys):
    """0.03 s at 360 r/min leaves less than a mesh cycle after ramp + settle: the statistics refuse it."""
    out = tmp_path / "short"
    assert main([*LUMPED_ARGS[:2], "360,400", *LUMPED_ARGS[3:], "--duration", "0.03", "--workers", workers,
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    # the first point to fail (with two workers, whichever of the two running ones fails first)
    assert re.search(r"threering sweep: error: point (360|400) r/min, (550|1100) N m: run too short", err), err
    assert not (out / "sweep.csv").exists() and not (out / "sweep.json").exists()


def test_defaults_involute_contact_and_a_local_cluster():
    args = build_parser().parse_args(["sweep", "--rpm", "120", "--torque", "550", "--out", "x"])
    assert args.mbsim_contact == "involute" and args.workers is None and args.scheduler is None
    assert args.solvers == "lumped,mbsim"
    assert args.lumped_support_crank == "free"


def test_short_duration_holds_one_revolution_at_the_point_speed(design):
    case = design.case("vp360")
    for rpm in (60.0, 120.0, 720.0):
        pt = S.grid([rpm], [550.0])[0]
        c = S.point_case(case, pt, settle_s=0.02)
        assert c.input_speed_rad_per_s == rpm_to_rad_per_s(rpm) and c.load_torque_N_m == 550.0
        revolutions = (c.duration_s - c.ramp_time_s - 0.02) * c.input_speed_rad_per_s / (2 * 3.141592653589793)
        assert revolutions == pytest.approx(1.05, rel=1e-12)
    assert S.point_case(case, pt, settle_s=0.02, full=True).duration_s == case.duration_s


def test_figures_draw_from_the_rows(lumped_sweep):
    rows = S.load_rows(lumped_sweep / "sweep.json")
    fig = S.plot_mean_force(rows)
    assert len(fig.axes[0].lines) == 2 * len(RPMS)  # lumped and statics per speed
    fig = S.plot_output_ripple(rows)
    assert len(fig.axes[0].lines) == len(TORQUES)
    import matplotlib.pyplot as plt

    plt.close("all")


def test_the_columns_of_judged_metrics_are_their_metrics_entries(design):
    """A sweep column that reports a judged metric names its METRICS family, carries its unit and its description."""
    from comparison.metrics import METRICS

    suffix = {"N": "_N", "rad/s": "_rad_per_s", "N m": "_N_m", "m": "_m", "rad": "_rad", "rad/s^2": "_rad_per_s2"}
    described = dict(S.columns(design))
    assert S.metric_columns(design)
    for column, family in S.metric_columns(design).items():
        spec = METRICS[family]
        assert column.endswith(suffix[spec.unit]), (column, spec.unit)
        assert spec.description in described[column] and family in described[column], column


# ---------------------------------------------------------------------------------------------------------------
# --compliance-model: the tooth pairs' compliance of every run that has them
# ---------------------------------------------------------------------------------------------------------------


def _design_copy(tmp_path, **lines):
    """A copy of the shipped design file with whole lines replaced (``old line start -> new line``)."""
    from reducer.design import DEFAULT_DESIGN

    text = DEFAULT_DESIGN.read_text(encoding="utf-8").splitlines()
    for start, new in lines.values():
        hits = [i for i, line in enumerate(text) if line.startswith(start)]
        assert len(hits) == 1, start
        text[hits[0]] = new
    path = tmp_path / DEFAULT_DESIGN.name
    path.write_text("\n".join(text) + "\n", encoding="utf-8")
    return path


def test_compliance_model_fe_reaches_a_lumped_ltca_run(design, tmp_path, capsys):
    """A design whose mesh.stiffness_model is ltca (the mesh is not a field of the FE pair law: its committed
    table serves it): the sweep's lumped run evaluates the FE law (``lumped_compliance_model`` of its cached
    result), sweep.json says so, and the mean mesh force is still T / (N r_b1) within the sweep's TOL."""
    import xarray as xr

    path = _design_copy(tmp_path, mesh=("stiffness_model =", 'stiffness_model = "ltca"'))
    out = tmp_path / "fe"
    assert main(["sweep", "--design", str(path), "--rpm", "1200", "--torque", "1100", "--solvers", "lumped",
                 "--workers", "1", "--compliance-model", "fe", "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["compliance_model"] == "fe"
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["compliance_model"] == "fe"
    [result] = (out / "cache").glob("lumped-*.nc")
    with xr.open_dataset(result) as ds:
        assert ds.attrs["lumped_compliance_model"] == "fe" and ds.attrs["lumped_stiffness_model"] == "ltca"
    f0 = _closed_form(design, 1100.0)
    [row] = doc["rows"]
    for p in S.plate_labels(design):
        assert abs(row[f"mesh_force_mean_{p}_N"] - f0) <= TOL * f0


def test_a_design_without_fe_tables_is_refused_before_any_run_under_fe(tmp_path, capsys):
    """Another tooth geometry (W's tips shortened 0.40 mm instead of 0.46) has no committed FE pair-law table: under
    --compliance-model fe with MuJoCo's involute contact the sweep stops before any run, naming the design and the
    other choice; with the lumped Table-2 mesh alone (no tooth pairs) the option is ignored and nothing is refused."""
    path = _design_copy(tmp_path, tip=("tip_shortening = \"0.46 mm\"", 'tip_shortening = "0.40 mm"'))
    out = tmp_path / "refused"
    assert main(["sweep", "--design", str(path), "--rpm", "360", "--torque", "1100", "--solvers", "mbsim",
                 "--compliance-model", "fe", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "compliance_model 'fe' needs its FE pair-law tables" in err[0], err
    assert "'potential_energy'" in err[0]
    assert not out.exists()
    from reducer.design import load_design
    from studies import compliance

    other = load_design(path)
    assert compliance.check_study(other, [("lumped", S.solver_options("lumped"))], "fe") is None
