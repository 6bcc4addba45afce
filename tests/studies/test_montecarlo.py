"""``threering montecarlo``: generic field variation, distributions, the side-band metric, the study's physics
and files, bad input (refused before any work). The runs on an external scheduler: test_distributed.py."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import tomllib
import typing

import numpy as np
import pytest

from cli.main import main
from comparison.statics import solve_statics
from studies import montecarlo as M

CLEARANCE = "planetary_bearing.radial_clearance"


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def data(design):
    with open(design.path, "rb") as fh:
        return tomllib.load(fh)


# ---------------------------------------------------------------------------------------------------------------
# Fields and distributions
# ---------------------------------------------------------------------------------------------------------------


def _real_fields(design):
    """Every real-valued design-file field of the design, found from its dataclasses (as a later one would be)."""
    names = []
    for sec, (cls, obj) in M._sections(design).items():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            key = f.metadata.get("key")
            if not key:
                continue
            if hints[f.name] is float:
                names.append(f"{sec}.{key}")
            elif typing.get_origin(hints[f.name]) is tuple and getattr(obj, f.name):
                names.append(f"{sec}.{key}[0]")
    return names


def test_every_real_field_resolves_and_its_nominal_rebuilds_the_design(design, data):
    names = _real_fields(design)
    assert {"planetary_bearing.radial_clearance", "layout.bearing_offset", "mesh.transmission_error",
            "mesh.transmission_error_phases[0]", "output_gear.tip_shortening"} <= set(names)
    for name in [*names, "cases.vp360.load_torque"]:
        ref = M.resolve_field(name, design)
        assert math.isfinite(ref.nominal)
        assert M.sample_design(data, {ref: ref.nominal}) == design, name  # the loader rebuilds it exactly


def test_a_drawn_deviation_is_added_to_the_nominal_value_in_si(design, data):
    varies = M.parse_vary([f"{CLEARANCE}=normal(3 um, 0 um)", "layout.bearing_offset=uniform(1 um, 2 um)",
                           "mesh.transmission_error_phases[1]=uniform(-2 deg, 2 deg)",
                           "cases.vp360.friction_coefficient=uniform(0.01, 0.02)"], design)
    values = M.draw(varies, 50, seed=3)
    assert np.all(values[0] == 3e-6)  # SD 0: the mean exactly, added to the nominal 0
    assert np.all((values[1] >= 0.107 + 1e-6) & (values[1] <= 0.107 + 2e-6))
    phase = design.mesh.transmission_error_phases_rad[1]
    assert np.all(np.abs(values[2] - phase) <= math.radians(2)) and np.ptp(values[2]) > math.radians(3)
    assert np.all((values[3] >= 0.01) & (values[3] <= 0.02))
    d = M.sample_design(data, {v.field: float(values[k][7]) for k, v in enumerate(varies)})
    assert d.planetary_bearing.radial_clearance_m == values[0][7]
    assert d.layout.bearing_offset_m == values[1][7]
    assert d.mesh.transmission_error_phases_rad[1] == values[2][7]
    assert d.mesh.transmission_error_phases_rad[0] == design.mesh.transmission_error_phases_rad[0]
    assert d.cases["vp360"].friction_coefficient == values[3][7]
    assert d.output_bearing == design.output_bearing  # nothing else moves
    assert varies[2].dist.unit == "deg" and varies[2].dist.factor == pytest.approx(math.pi / 180)


def test_the_draws_depend_on_the_seed_only(design):
    varies = M.parse_vary([f"{CLEARANCE}=uniform(0 um, 10 um)", "mesh.transmission_error=normal(1 um, 0.2 um)"],
                          design)
    a, b, c = (np.column_stack(M.draw(varies, 20, seed)) for seed in (5, 5, 6))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_a_sample_does_not_depend_on_the_sample_count(design):
    """Sample k's values are the same in a study of 5 and of 200 samples (each sample its own generator), so a
    grown study begins with the smaller one; and the samples are not all alike (independent generators)."""
    varies = M.parse_vary([f"{CLEARANCE}=uniform(0 um, 10 um)", "mesh.transmission_error=normal(1 um, 0.2 um)",
                           "tooth_errors.plate_pitch_deviations=iso1328(grade=6)"], design)
    small, large = M.draw(varies, 5, 11), M.draw(varies, 200, 11)
    for s, g in zip(small, large, strict=True):
        assert np.array_equal(s, g[:5])
    assert np.unique(large[0]).size == 200 and np.unique(large[1]).size == 200


def test_iso1328_draws_per_tooth_pitch_deviations_of_the_grade(design, data):
    """iso1328(grade=6) on the plate's pitch list: per sample the generator's reducer.tooth_errors draw (64
    position deviations whose single pitch steps lie within the ISO 1328-1 f_pT, about +-1.2 f_pT after closing the
    circle), written into the design's [tooth_errors]; the table's number is F_p, their peak to peak."""
    from reducer.tooth_errors import iso1328_single_pitch_tolerance, random_position_deviations

    varies = M.parse_vary(["tooth_errors.plate_pitch_deviations=iso1328(grade=6)", f"{CLEARANCE}=uniform(0, 1 um)"],
                          design)
    ref = varies[0].field
    assert ref.whole_list and ref.column == "tooth_errors.plate_pitch_deviations_Fp_m"
    values = M.draw(varies, 4, seed=9)
    assert values[0].shape == (4, design.plate_gear.teeth)
    expected = [random_position_deviations(6, design.plate_gear,
                                           np.random.default_rng(np.random.SeedSequence(9, spawn_key=(k,))))
                for k in range(4)]
    assert np.array_equal(values[0], np.stack(expected))  # drawn first, each sample from its own generator
    g = design.plate_gear
    f_pt = iso1328_single_pitch_tolerance(6, module_m=g.module_m, reference_diameter_m=g.module_m * g.teeth)
    # ISO 1328-1:2013, 5.3.1 for d = 128 mm, m = 2 mm, class 6: (0.001 d + 0.4 m + 5) sqrt(2)^(6 - 5) um = 8.38 um
    assert f_pt == pytest.approx((0.001 * 128 + 0.4 * 2 + 5) * math.sqrt(2) * 1e-6, rel=1e-12)
    assert np.all(np.abs(np.diff(values[0], axis=1)) <= 1.2 * f_pt)
    d = M.sample_design(data, {ref: values[0][2], varies[1].field: float(values[1][2])})
    assert np.array_equal(np.array(d.tooth_errors.plate_pitch_deviations_m), values[0][2])
    assert d.tooth_errors.output_pitch_deviations_m == ()
    assert M.table_value(ref, values[0][2]) == np.ptp(values[0][2]) > 2 * f_pt


def test_the_columns_of_judged_metrics_are_their_metrics_entries(design):
    """A sample's statistic that is a judged metric (the mesh band, the mean force, the mean bearing load) names its
    METRICS family, carries its unit and its description."""
    from comparison.metrics import METRICS

    suffix = {"N": "_N", "rad/s": "_rad_per_s", "N m": "_N_m", "m": "_m", "rad": "_rad", "rad/s^2": "_rad_per_s2"}
    bearings = ["output", "n1_input", "n1_support"]
    described = dict(M.statistic_columns(design, bearings))
    assert "mesh_force.mesh_band" in M.metric_columns(design, bearings).values()
    for column, family in M.metric_columns(design, bearings).items():
        spec = METRICS[family]
        assert column.endswith(suffix[spec.unit]), (column, spec.unit)
        assert spec.description in described[column] and family in described[column], column


BAD = [
    (["--vary", "gearbox.teeth=normal(0, 1)"], "field 'gearbox.teeth' is unknown"),
    (["--vary", "planetary_bearing.clearance=normal(0, 1 um)"], "field 'planetary_bearing.clearance' is unknown"),
    (["--vary", "layout.n_plates=normal(0, 1)"], "'layout.n_plates' is not allowed; it is int"),
    (["--vary", "mesh.stiffness_model=normal(0, 1)"], "'mesh.stiffness_model' is not allowed; it is str"),
    (["--vary", "mesh.transmission_error_phases=normal(0, 1 deg)"], "is a list; name one element"),
    (["--vary", "mesh.transmission_error_phases[3]=normal(0, 1 deg)"], "has 3 element(s)"),
    (["--vary", "cases.nocase.load_torque=normal(0, 1 N m)"], "a case field is cases.NAME.KEY"),
    (["--vary", f"{CLEARANCE}=gauss(0, 5 um)"], "unknown distribution 'gauss'"),
    (["--vary", f"{CLEARANCE}=normal(0, 5 deg)"], "unit 'deg' is not allowed; units of this field: m, mm, um"),
    (["--vary", f"{CLEARANCE}=normal(0, 5)"], "no unit"),
    (["--vary", f"{CLEARANCE}=normal(0, -5 um)"], "standard deviation '-5 um' is negative"),
    (["--vary", f"{CLEARANCE}=uniform(5 um, 1 um)"], "LOW '5 um' exceeds HIGH '1 um'"),
    (["--vary", f"{CLEARANCE}=normal(0, 5 um, 3 um)"], "normal takes two arguments"),
    (["--vary", f"{CLEARANCE}=iso1328(grade=6)"], "iso1328(grade=G) is the distribution of a whole pitch list"),
    (["--vary", "tooth_errors.plate_pitch_deviations=normal(0, 1 um)"], "a pitch list takes iso1328 only"),
    (["--vary", "tooth_errors.plate_pitch_deviations=iso1328(grade=12)"], "class 1..11"),
    (["--vary", f"{CLEARANCE}"], "is not FIELD=DISTRIBUTION"),
    (["--vary", f"{CLEARANCE}=normal(0, 1 um)", "--vary", f"{CLEARANCE}=normal(0, 2 um)"], "given twice"),
    # a drawn value the loader refuses: the clearance must stay >= 0 (the deviation is added to 0 um)
    (["--vary", f"{CLEARANCE}=normal(0, 5 um)"], "(planetary_bearing.radial_clearance = -"),
    (["--vary", f"{CLEARANCE}=normal(0, 1 um)", "--samples", "0"], "--samples: 0 is not allowed"),
    (["--vary", f"{CLEARANCE}=normal(0, 1 um)", "--seed", "-1"], "--seed: -1 is not allowed"),
    (["--vary", f"{CLEARANCE}=normal(0, 1 um)", "--workers", "0"], "--workers: 0 is not allowed"),
    (["--vary", f"{CLEARANCE}=normal(0, 1 um)", "--solvers", "mbsim", "--lumped-stiffness-model", "ltca"],
     "--lumped-stiffness-model: 'ltca' is not allowed with --solvers mbsim"),
]


@pytest.mark.parametrize(("argv", "message"), BAD)
def test_bad_input_is_one_line_naming_it_before_any_work(argv, message, tmp_path, capsys):
    out = tmp_path / "bad"
    base = ["montecarlo", "--samples", "4", "--seed", "2"]
    if "--samples" in argv or "--seed" in argv:
        base = ["montecarlo", *(["--samples", "4"] if "--samples" not in argv else []),
                *(["--seed", "2"] if "--seed" not in argv else [])]
    assert main([*base, *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("threering montecarlo: error: ") and message in err[0], err
    assert not out.exists()  # refused before anything ran


# ---------------------------------------------------------------------------------------------------------------
# Studies (real local clusters)
# ---------------------------------------------------------------------------------------------------------------

STUDY = ["montecarlo", "--samples", "3", "--seed", "7", "--vary", f"{CLEARANCE}=uniform(2 um, 10 um)"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc") / "clearance"
    assert main([*STUDY, "--out", str(out)]) == 0
    return out


def test_files_keys_and_percentiles(study, design):
    names = {p.name for p in study.iterdir()}
    assert {"montecarlo.csv", "montecarlo.nc", "montecarlo.json", "percentiles.csv", *M.FIGURES, "cache",
            ".threering-manifest.json"} == names  # the owned folder's record of what it wrote
    doc = json.loads((study / "montecarlo.json").read_text())
    for key in ("samples", "load_sharing_max_p50", "load_sharing_max_p95", "load_sharing_max_p99", "wall_time_s",
                "workers"):
        assert key in doc, key
    assert doc["samples"] == 3 and doc["seed"] == 7 and doc["workers"] >= 1 and doc["runs_computed"] == 4
    table = _csv(study / "montecarlo.csv")
    assert [int(r["sample"]) for r in table] == [0, 1, 2]
    ls = np.array([float(r["load_sharing_max"]) for r in table])
    for q in (50, 95, 99):
        assert doc[f"load_sharing_max_p{q}"] == np.percentile(ls, q)
    drawn = M.draw(M.parse_vary([f"{CLEARANCE}=uniform(2 um, 10 um)"], design), 3, 7)[0]
    assert [float(r[f"{CLEARANCE}_m"]) for r in table] == list(drawn)  # the table holds the client's draws
    import xarray as xr

    with xr.open_dataset(study / "montecarlo.nc", engine="scipy") as nc:
        assert np.array_equal(nc["load_sharing_max"].values, ls)
        assert np.array_equal(nc[f"{CLEARANCE}_m"].values, drawn)
    for fig in M.FIGURES:
        assert (study / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((study / "cache").glob("lumped-*.nc"))) == 4  # three samples and the nominal run


def test_planetary_bearing_clearance_raises_the_load_sharing_factor(study, design):
    """The documented direction (docs/montecarlo.md): a planetary-bearing clearance lets the plates' crank-order
    share grow; 2-10 um raise the factor above the nominal 1.095, monotonically in the clearance."""
    doc = json.loads((study / "montecarlo.json").read_text())
    nominal = doc["load_sharing_max_nominal"]
    rows = sorted(_csv(study / "montecarlo.csv"), key=lambda r: float(r[f"{CLEARANCE}_m"]))
    ls = [float(r["load_sharing_max"]) for r in rows]
    assert all(x > nominal + 1e-3 for x in ls), (nominal, ls)
    assert ls == sorted(ls)


def test_a_grown_study_begins_with_the_smaller_one_and_its_cache_serves_those_runs(study, tmp_path, capsys):
    """The 3-sample study grown to 4 in a copy of its folder: its first three rows are the 3-sample study's, and
    the cache serves their runs and the nominal one (one run computed)."""
    import shutil

    out = tmp_path / "grown"
    shutil.copytree(study, out)
    capsys.readouterr()
    grown = [a if a != "3" else "4" for a in STUDY]
    assert main([*grown, "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs_from_cache"] == 4 and summary["runs_computed"] == 1, summary
    small, large = _csv(study / "montecarlo.csv"), _csv(out / "montecarlo.csv")
    assert len(large) == 4 and large[:3] == small


def test_zero_variation_gives_the_nominal_run_and_the_nominal_matches_the_statics(study, design, tmp_path, capsys):
    """normal(0, 0 um): every sample is the nominal design, so its statistics equal the nominal run's exactly
    (computed separately: no cache). The nominal factor is the statics' crank-order one (1.0889) plus the
    mesh-frequency dynamics (mesh-band RMS 19 N on 6194 N): within 0.01 of it."""
    out = tmp_path / "zero"
    assert main(["montecarlo", "--samples", "2", "--seed", "1", "--vary", f"{CLEARANCE}=normal(0, 0 um)",
                 "--no-cache", "--workers", "2", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs_computed"] == 3 and not (out / "cache").exists()
    for r in _csv(out / "montecarlo.csv"):
        for key, value in summary["nominal"].items():
            assert float(r[key]) == value, key
    # the same nominal run as the clearance study's (same design, same short run)
    assert summary["load_sharing_max_nominal"] == json.loads((study / "montecarlo.json").read_text())[
        "load_sharing_max_nominal"]
    st = solve_statics(design, design.case("vp360"))  # the lumped study's mesh: the design file's k_m
    static_share = float((design.layout.n_plates * st.mesh_force / st.mesh_force.sum(axis=1)[:, None]).max())
    assert abs(summary["load_sharing_max_nominal"] - static_share) <= 0.01, (summary["nominal"], static_share)


def test_a_floating_output_shaft_evens_the_sharing(design, tmp_path, capsys):
    """An output-bearing clearance lets the output gear float to where the three mesh forces balance: the factor
    falls from 1.095 to within 1% of equal sharing (5-20 um)."""
    out = tmp_path / "floating"
    assert main(["montecarlo", "--samples", "2", "--seed", "4", "--vary",
                 "output_bearing.radial_clearance=uniform(5 um, 20 um)", "--no-cache", "--out", str(out)]) == 0
    doc = json.loads((out / "montecarlo.json").read_text())
    assert doc["load_sharing_max_nominal"] > 1.05
    assert all(1.0 <= float(r["load_sharing_max"]) < 1.01 for r in _csv(out / "montecarlo.csv"))


def test_mujoco_samples_share_one_calibration_and_match_the_nominal(design, tmp_path, capsys):
    """--solvers mbsim with zero variation: the sample and the nominal run have one calibration fingerprint, so
    at most one calibration task runs (none when the committed calibration matches), and the client keeps it; the
    sample's statistics are the nominal run's; MuJoCo's mean mesh force is T / (N r_b1) within 1e-3 and its
    sharing factor (the involute contact, the default) is the crank-order one of the statics with the same tooth
    model (the LTCA mesh) within 0.02 (the mesh band adds to the maximum)."""
    from comparison.statics import statics_mesh_of
    from reducer.gears import InternalPair

    out = tmp_path / "mujoco"
    assert main(["montecarlo", "--samples", "1", "--seed", "1", "--vary", f"{CLEARANCE}=normal(0, 0 um)",
                 "--solvers", "mbsim", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["solver"] == "mbsim" and summary["runs_computed"] == 2
    assert len(list((out / "cache").glob("contact-*.json"))) <= 1
    row = _csv(out / "montecarlo.csv")[0]
    for key, value in summary["nominal"].items():
        assert float(row[key]) == value, key
    f0 = 1100.0 / (design.layout.n_plates * InternalPair.from_design(design).base_radius1)
    for p in ("n1", "n2", "n3"):
        assert abs(summary["nominal"][f"mesh_force_mean_{p}_N"] - f0) <= 1e-3 * f0
    case = design.case("vp360")
    st = solve_statics(design, case, **statics_mesh_of(design, case, {"stiffness_model": "ltca"}))
    static_share = float((design.layout.n_plates * st.mesh_force / st.mesh_force.sum(axis=1)[:, None]).max())
    assert abs(summary["load_sharing_max_nominal"] - static_share) <= 0.02


def test_pitch_errors_move_the_sharing_through_the_ltca_mesh(tmp_path, capsys):
    """iso1328(grade=6) on the plate's pitch list with the lumped solver's LTCA mesh (the stiffness model that reads
    [tooth_errors]): the drawn deviations change the run (each sample's factor differs from the error-free nominal
    one), and one of two draws raises it by more than 0.01 (1.1169 -> 1.1179 and 1.1628 measured, docs)."""
    out = tmp_path / "pitch"
    assert main(["montecarlo", "--samples", "2", "--seed", "1", "--vary",
                 "tooth_errors.plate_pitch_deviations=iso1328(grade=6)", "--lumped-stiffness-model", "ltca",
                 "--no-cache", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["solver_options"] == {"support_crank": "free", "stiffness_model": "ltca"}
    nominal = summary["load_sharing_max_nominal"]
    ls = [float(r["load_sharing_max"]) for r in _csv(out / "montecarlo.csv")]
    assert all(abs(x - nominal) > 1e-4 for x in ls) and max(ls) > nominal + 0.01, (nominal, ls)


# ---------------------------------------------------------------------------------------------------------------
# --compliance-model: the tooth pairs' compliance in every run, refused up front for a varied tooth field under fe
# ---------------------------------------------------------------------------------------------------------------

# the shortest study the crank-revolution window allows: one sample at 1200 r/min (0.17 s simulated) on one worker
FAST = ["--samples", "1", "--seed", "1", "--rpm", "1200", "--workers", "1"]


def test_compliance_model_fe_reaches_every_run_and_a_bearing_field_varies_under_it(design, tmp_path, capsys):
    """--compliance-model fe with the lumped LTCA mesh, varying a bearing clearance (not a field of the FE pair law):
    the study runs, and the sample's and the nominal run's results both say they evaluated the FE law
    (``lumped_compliance_model``, read back from the run cache); the torque balance holds under it (mean mesh force
    T / (N r_b1) within 1e-3, the bound of the MuJoCo test above)."""
    import xarray as xr

    from reducer.gears import InternalPair

    out = tmp_path / "fe"
    assert main(["montecarlo", *FAST, "--vary", f"{CLEARANCE}=uniform(2 um, 10 um)", "--lumped-stiffness-model",
                 "ltca", "--compliance-model", "fe", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["compliance_model"] == "fe"
    assert summary["solver_options"] == {"support_crank": "free", "stiffness_model": "ltca", "compliance_model": "fe"}
    results = sorted((out / "cache").glob("lumped-*.nc"))
    assert len(results) == 2  # the sample and the nominal run
    for path in results:
        with xr.open_dataset(path) as ds:
            assert ds.attrs["lumped_compliance_model"] == "fe" and ds.attrs["lumped_stiffness_model"] == "ltca"
    f0 = 1100.0 / (design.layout.n_plates * InternalPair.from_design(design).base_radius1)
    for p in ("n1", "n2", "n3"):
        assert abs(summary["nominal"][f"mesh_force_mean_{p}_N"] - f0) <= 1e-3 * f0


@pytest.mark.parametrize(("argv", "field", "given"), [
    (["--vary", "output_gear.tip_shortening=uniform(0 um, 10 um)", "--lumped-stiffness-model", "ltca",
      "--compliance-model", "fe"], "output_gear.tip_shortening", True),
    (["--vary", "plate_gear.shift=uniform(0, 0.01)", "--solvers", "mbsim", "--compliance-model", "fe"],
     "plate_gear.shift", True),  # MuJoCo's involute contact (the default) evaluates the tooth pairs too
    # after a bearing field: the varied tooth field is named, whatever the order
    (["--vary", f"{CLEARANCE}=uniform(2 um, 10 um)", "--vary", "material.youngs_modulus=normal(0, 1 GPa)",
      "--lumped-stiffness-model", "ltca_linear", "--compliance-model", "fe"], "material.youngs_modulus", True),
    # no --compliance-model: the default, resolved when the study runs (here made "fe" as issue 20 will make it)
    (["--vary", "output_gear.tip_shortening=uniform(0 um, 10 um)", "--lumped-stiffness-model", "ltca"],
     "output_gear.tip_shortening", False),
])
def test_a_varied_tooth_field_under_fe_is_refused_before_any_run(argv, field, given, tmp_path, capsys,
                                                                 monkeypatch):
    from reducer import compliance_models

    if not given:
        monkeypatch.setattr(compliance_models, "DEFAULT_COMPLIANCE_MODEL", "fe")
    out = tmp_path / "refused"
    assert main(["montecarlo", *FAST, *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"threering montecarlo: error: --vary {field}: not allowed with "), err
    assert ("--compliance-model fe" if given else "compliance model 'fe' (the default)") in err[0]
    assert "tables are computed per tooth geometry" in err[0] and "none is committed for a varied one" in err[0]
    assert "--compliance-model potential_energy" in err[0]
    assert not out.exists()  # refused before the nominal run: no run, no journal, no table


def test_a_varied_tooth_field_is_refused_only_when_the_runs_evaluate_the_tooth_pairs(design, monkeypatch):
    """The refusal's rule (studies.compliance.check_study), no run: with the Table-2 mesh (the design's harmonic k_m)
    or a convex-piece contact the compliance does not matter, so a tooth field varies under fe; under
    potential_energy (given, or the default) it varies with the tooth pairs."""
    from reducer import compliance_models
    from reducer.errors import DesignError
    from studies import compliance

    tip = [("output_gear.tip_shortening", ("output_gear", "tip_shortening"))]
    table2 = [("lumped", {"support_crank": "free"})]
    ltca = [("lumped", {"support_crank": "free", "stiffness_model": "ltca"})]
    assert compliance.check_study(design, table2, "fe", varied=tip) is None
    assert compliance.check_study(design, [("mbsim", {"contact_model": "planar"})], "fe", varied=tip) is None
    assert compliance.check_study(design, ltca, "potential_energy", varied=tip) == "potential_energy"
    assert compliance.check_study(design, ltca, None, varied=tip) == compliance_models.DEFAULT_COMPLIANCE_MODEL
    assert compliance.check_study(design, ltca, "fe",
                                  varied=[("layout.bearing_offset", ("layout", "bearing_offset"))]) == "fe"
    with pytest.raises(DesignError, match="--vary output_gear.tip_shortening: not allowed with --compliance-model fe"):
        compliance.check_study(design, ltca, "fe", varied=tip)
    monkeypatch.setattr(compliance_models, "DEFAULT_COMPLIANCE_MODEL", "fe")
    with pytest.raises(DesignError, match=r"compliance model 'fe' \(the default\)"):
        compliance.check_study(design, ltca, None, varied=tip)


def test_without_the_option_the_run_options_and_keys_are_unchanged(design):
    """The option enters a run's options (its cache key, the study key) only when given and only for a run with
    tooth pairs: a study without it keeps the keys it had; a Table-2 run keeps its key with it."""
    from studies import compliance
    from studies.cache import cache_key

    case = design.case("vp360")
    ltca = {"support_crank": "free", "stiffness_model": "ltca"}
    table2 = {"support_crank": "free"}
    assert compliance.run_options("lumped", ltca, design, None) == ltca
    assert compliance.run_options("lumped", table2, design, "fe") == table2
    assert compliance.run_options("mbsim", {"contact_model": "mesh"}, design, "fe") == {"contact_model": "mesh"}
    assert compliance.run_options("mbsim", {"contact_model": "involute"}, design, "potential_energy") == {
        "contact_model": "involute", "compliance_model": "potential_energy"}
    with_fe = compliance.run_options("lumped", ltca, design, "fe")
    assert with_fe == {**ltca, "compliance_model": "fe"}
    assert cache_key(design, case, "lumped", with_fe) != cache_key(design, case, "lumped", ltca)


def test_a_sample_the_mujoco_model_cannot_represent_is_refused_before_any_run(tmp_path, capsys):
    """MuJoCo's bushings are linear (mbsim.builder.check_design_for_model refuses a bearing clearance > 0): a
    MuJoCo study drawing a clearance is refused for its first such sample, named with its drawn value, before the
    nominal run (it used to fail at sample 0, after the nominal run had been spent); the lumped study of the same
    draw runs (tested above)."""
    out = tmp_path / "refused"
    assert main(["montecarlo", *FAST, "--vary", f"{CLEARANCE}=uniform(2 um, 10 um)", "--solvers", "mbsim",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("threering montecarlo: error: sample 0 ("), err
    assert "radial_clearance" in err[0] and "is not allowed in the MuJoCo model" in err[0]
    assert not out.exists()  # no run, no journal, no table
