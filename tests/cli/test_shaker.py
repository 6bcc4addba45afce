"""``threering shaker``: its outputs and JSON keys, its refusals, and segments on Dask equal to segments in turn."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cli.main import main

# the Table-2 mesh: the default tooth-pair mesh costs about 100x more per step (docs/shaker.md)
SHORT = ["--solvers", "lumped", "--duration", "0.08", "--drive-settle", "0.01", "--no-background",
         "--lumped-stiffness-model", "harmonic"]


def test_a_short_run_writes_the_report_and_the_json_keys(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["shaker", "--no-load", "--level", "-6", *SHORT, "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("drive_grms", "table_grms", "response_grms", "separation_fraction", "impact_force_peak_N"):
        assert key in summary, key
    assert summary["table_grms"] == pytest.approx(6.784 * 10 ** (-6 / 20), rel=1e-3)
    assert set(summary["response_grms"]["lumped"]) == {"W", "n1", "n2", "n3", "mesh_n1", "mesh_n2", "mesh_n3"}
    assert summary["load_torque_N_m"] == 0.0
    assert summary["drive_synthesis_check"]["pass"]  # 16 s of the drive: every band resolved and within 1.5 dB
    assert summary["drive_synthesis_check"]["bands_not_resolved_hz"] == []
    for name in ("shaker.json", "report.md", "report.html", "figures/drive.png", "figures/response.png"):
        assert (out / name).is_file(), name
    full = json.loads((out / "shaker.json").read_text())
    assert len(full["frequency_hz"]) == len(full["solvers"]["lumped"]["psd"])


@pytest.mark.parametrize(("argv", "needle"), [
    (["--level", "100"], "--level 100"),
    (["--duration", "0.001"], "--duration 0.001"),
    (["--solvers", "lumped,adams"], "--solvers lumped,adams"),
    (["--seed", "-1"], "--seed -1"),
    (["--mbsim-timestep", "1e-3"], "--mbsim-timestep 0.001"),
    (["--mbsim-timestep", "3e-5"], "must divide the record interval"),
    (["--psd", "nosuch.csv"], "--psd 'nosuch.csv'"),
])
def test_bad_options_are_refused_in_one_line(tmp_path, capsys, argv, needle):
    assert main(["shaker", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any(needle in line for line in err), err
    assert not (tmp_path / "o").exists()


def test_segments_on_dask_equal_the_segments_run_in_turn(tmp_path, capsys):
    """Two segments on a local cluster of two workers against the same two segments run in turn: the PSDs
    averaged over the segments are the same numbers (the drive's stretches do not depend on who computes them)."""
    runs = {}
    for workers in ("1", "2"):
        out = tmp_path / workers
        assert main(["shaker", *SHORT, "--segment", "0.04", "--workers", workers, "--out", str(out)]) == 0
        runs[workers] = json.loads((out / "shaker.json").read_text())
    capsys.readouterr()
    a, b = (runs[w]["solvers"]["lumped"] for w in ("1", "2"))
    assert runs["2"]["segments"] == 2
    np.testing.assert_array_equal(np.array(a["psd"]), np.array(b["psd"]))
    assert a["impact_force_peak_N"] == b["impact_force_peak_N"]


def test_the_default_lumped_mesh_is_the_judged_lumped_column():
    from cli.shaker import DEFAULT_LUMPED_STIFFNESS
    from comparison import columns

    assert columns.judged_spec("lumped").option_dict()["stiffness_model"] == DEFAULT_LUMPED_STIFFNESS


def test_a_foreign_report_in_out_is_refused_before_any_run_and_kept(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "report.md").write_text("my notes\n")
    (out / "thesis.tex").write_text("x\n")
    assert main(["shaker", *SHORT, "--out", str(out)]) == 2
    assert "report.md" in capsys.readouterr().err
    assert (out / "report.md").read_text() == "my notes\n"
    assert sorted(p.name for p in out.iterdir()) == ["report.md", "thesis.tex"]
