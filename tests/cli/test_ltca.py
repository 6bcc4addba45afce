"""``threering ltca`` end to end: the JSON keys for both shipped designs, their consistency, figures, bad input."""

from __future__ import annotations

import json

import pytest

from cli.main import main
from reducer.design import shipped_designs

KEYS = ("torque_Nm", "pairs_in_contact_min", "pairs_in_contact_max", "loaded_te_pp_um",
        "mesh_stiffness_secant_N_per_m", "mesh_stiffness_tangent_N_per_m", "stiffness_variation_pp_fraction",
        "single_pair_stiffness_N_per_m", "load_share_max")


@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_json_keys_and_consistency(path, capsys):
    assert main(["ltca", "--design", str(path), "--torque", "550,1100", "--positions", "32", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["torque_Nm"] for r in rows] == [550.0, 1100.0]
    for r in rows:
        assert set(KEYS) <= set(r)
        assert 1 <= r["pairs_in_contact_min"] <= r["pairs_in_contact_max"]
        assert r["mesh_stiffness_tangent_N_per_m"] >= r["mesh_stiffness_secant_N_per_m"]
        # several pairs share the load: the mesh is stiffer than one pair, no pair carries it all
        assert r["mesh_stiffness_secant_N_per_m"] > r["single_pair_stiffness_N_per_m"]
        assert 0 < r["load_share_max"] < 1
    assert rows[1]["pairs_in_contact_max"] >= rows[0]["pairs_in_contact_max"]


def test_out_writes_json_and_figures(tmp_path, capsys):
    out = tmp_path / "ltca"
    assert main(["ltca", "--positions", "16", "--out", str(out)]) == 0
    assert "pairs" in capsys.readouterr().out
    names = {p.name for p in out.iterdir()}
    assert {"ltca.json", "load_share.png", "loaded_te.png", "stiffness_vs_load.png"} <= names
    data = json.loads((out / "ltca.json").read_text())
    assert data["single_pair"]["iso6336_method_b_N_per_m"] > 0


@pytest.mark.parametrize("argv, option", [
    (["--torque", "-100"], "--torque"), (["--torque", "nan"], "--torque"), (["--torque", "0"], "--torque"),
    (["--positions", "3"], "--positions"),
])
def test_bad_input_is_one_line_and_exit_2(argv, option, capsys):
    with pytest.raises(SystemExit) as exc:
        code = main(["ltca", *argv])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert option in err


# ---------------------------------------------------------------------------------------------------------------
# --compliance fe: the FE-LTCA beside the analytic LTCA (small, fast options: 4 positions, one torque; the FE tables
# in pytest's cache folder, shared with tests/fe)
# ---------------------------------------------------------------------------------------------------------------

FE_MODELS = ("fe", "analytic", "analytic_fe")


@pytest.fixture
def fe_cache(request, tmp_path_factory, monkeypatch):
    pytest.importorskip("skfem")
    pytest.importorskip("gmsh")
    cache = getattr(request.config, "cache", None)
    folder = cache.mkdir("fe-tables") if cache is not None else tmp_path_factory.mktemp("fe-tables")
    monkeypatch.setenv("THREERING_FE_CACHE", str(folder))
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("path", shipped_designs(), ids=lambda p: p.stem)
def test_compliance_fe_json_beside_the_analytic_ltca(path, fe_cache, capsys):
    """Both shipped designs: every model's row, its pairs, shares that sum per position to the plate's torque, the
    FE softer than the potential-energy LTCA (docs/fe-validation.md: 22-57%) and the FE pair law near the FE."""
    assert main(["ltca", "--compliance", "fe", "--design", str(path), "--torque", "1100", "--positions", "4",
                 "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == ""  # the progress bars draw on a terminal only
    rep = json.loads(out)
    assert rep["positions"] == 4 and "cycle" not in rep
    assert rep["fe_pair_law_source"].startswith("committed")  # the default FE options: the solvers' tables
    (row,) = rep["torques"]
    assert row["torque_Nm"] == 1100.0
    for which in FE_MODELS:
        r = row[which]
        assert 1 <= r["pairs_in_contact_min"] <= r["pairs_in_contact_max"] <= 8
        assert r["mesh_stiffness_tangent_N_per_m"] > r["mesh_stiffness_secant_N_per_m"] > 0
        peaks = r["load_share_per_pair"]
        assert max(peaks.values()) == pytest.approx(r["load_share_max"])
        assert len(peaks) >= r["pairs_in_contact_max"] and all(0 < v < 1 for v in peaks.values())
        assert len(r["te_mesh_order_lines_um"]) == 3
    # the FE is the softer mesh by far more than its convergence (0.1%) ...
    assert row["fe_minus_analytic_relative"]["mesh_stiffness_secant_N_per_m"] < -0.15
    # ... and the analytic LTCA with the FE pair law lies on it (docs: 0.4%; here within 2%)
    for key in ("loaded_te_mean_um", "mesh_stiffness_secant_N_per_m", "mesh_stiffness_tangent_N_per_m"):
        assert abs(row["analytic_fe_minus_fe_relative"][key]) < 0.02, key


@pytest.mark.slow
def test_compliance_fe_table_and_figures(fe_cache, tmp_path, capsys):
    out = tmp_path / "fe"
    assert main(["ltca", "--compliance", "fe", "--torque", "550,1100", "--positions", "4", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "FE-LTCA of aerospace_three_ring beside the analytic LTCA" in text
    assert "load share per pair" in text and "an+FElaw" in text
    assert {p.name for p in out.iterdir()} >= {"fe_ltca.json", "fe_load_share.png", "fe_loaded_te.png",
                                              "fe_stiffness_vs_load.png"}
    rep = json.loads((out / "fe_ltca.json").read_text())
    # the per-position shares of each model carry the plate's whole torque at every position and torque
    for which in ("fe_share", "analytic_share", "analytic_fe_share"):
        for per_torque in rep["cycle"][which]:
            for s in per_torque:
                assert sum(s.values()) == pytest.approx(1.0, abs=1e-6), which


@pytest.mark.parametrize("argv, message", [
    (["--compliance", "fe", "--positions", "2"], "--positions: 2 is not allowed with --compliance fe"),
    (["--compliance", "fe", "--flank-size", "1"], "--flank-size: 1.0 m is not allowed"),
    (["--flank-size", "1e-4"], "--flank-size: only with --compliance fe"),
    (["--no-pair-law"], "--no-pair-law: only with --compliance fe"),
    (["--compliance", "stiff"], "--compliance"),
])
def test_compliance_fe_bad_input_is_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(["ltca", *argv]))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err


def test_compliance_fe_without_the_extra_says_how_to_install(monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "gmsh" else real(name, *a))
    assert main(["ltca", "--compliance", "fe", "--positions", "4"]) == 2
    err = capsys.readouterr().err
    assert "optional extra [fe]" in err and "gmsh" in err
