"""Issue 24, repros 1-2: a golden holding NaN or infinity, or a truncated golden, is refused in one line naming the
file and the key (never a pass, never a traceback); ``regress --update`` rewrites a corrupt golden and says so; and
the one comparison of every verdict (:func:`comparison.metrics.within`) fails on a non-finite number."""

from __future__ import annotations

import json
import math
import shutil

import pytest

from cli.main import main
from comparison import metrics as M
from comparison import regress
from reducer.design import load_design

NAN_KEY = "mesh_force.mean.n1"


@pytest.fixture
def design():
    return load_design()


@pytest.fixture
def golden_dir(tmp_path, design):
    src = regress.golden_path(design, "lumped")
    dst = tmp_path / "g" / design.name
    dst.mkdir(parents=True)
    shutil.copy(src, dst / "lumped.json")
    return tmp_path / "g"


def _edit(golden_dir, design, fn):
    path = golden_dir / design.name / "lumped.json"
    doc = json.loads(path.read_text())
    fn(doc)
    path.write_text(json.dumps(doc, indent=2))  # json writes NaN / Infinity as the hand edit does
    return path


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_golden_value_is_refused_naming_file_and_key(design, golden_dir, bad):
    path = _edit(golden_dir, design, lambda d: d["statistics"][NAN_KEY].__setitem__("value", bad))
    with pytest.raises(regress.CorruptGoldenError) as err:
        regress.load_golden(design, "lumped", golden_dir=golden_dir)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg and f"statistics.{NAN_KEY}.value" in msg
    assert "threering regress --update --solvers lumped" in msg


@pytest.mark.parametrize(("field", "bad"), [("rtol", math.nan), ("atol", math.inf), ("rtol", -0.1)])
def test_a_tolerance_that_is_not_finite_and_non_negative_is_refused(design, golden_dir, field, bad):
    _edit(golden_dir, design, lambda d: d["statistics"][NAN_KEY].__setitem__(field, bad))
    with pytest.raises(regress.CorruptGoldenError, match=rf"statistics\.{NAN_KEY}"):
        regress.load_golden(design, "lumped", golden_dir=golden_dir)


def test_a_zero_tolerance_and_a_missing_key_are_refused(design, golden_dir):
    def zero(d):
        d["statistics"][NAN_KEY].update(rtol=0.0, atol=0.0)
    _edit(golden_dir, design, zero)
    with pytest.raises(regress.CorruptGoldenError, match="is 0; it must be > 0"):
        regress.load_golden(design, "lumped", golden_dir=golden_dir)
    _edit(golden_dir, design, lambda d: d.pop("window"))
    with pytest.raises(regress.CorruptGoldenError, match="key 'window' is missing"):
        regress.load_golden(design, "lumped", golden_dir=golden_dir)


def test_regress_on_a_nan_or_truncated_golden_exits_2_in_one_line_before_running(design, golden_dir, capsys,
                                                                                monkeypatch):
    def no_run(*a, **k):
        raise AssertionError("the solver ran on a golden that should have been refused")

    monkeypatch.setattr(regress, "compute", no_run)
    path = _edit(golden_dir, design, lambda d: d["statistics"][NAN_KEY].__setitem__("value", math.nan))
    assert main(["regress", "--solvers", "lumped", "--golden-dir", str(golden_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"statistics.{NAN_KEY}.value" in err[0] and "within tolerance" not in err[0]
    path.write_bytes(regress.golden_path(design, "lumped").read_bytes()[:1200])  # the head -c 1200
    assert main(["regress", "--solvers", "lumped", "--golden-dir", str(golden_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "JSONDecodeError" in err[0] and "Traceback" not in err[0]


def test_update_rewrites_a_truncated_golden_and_says_so(design, golden_dir, capsys, monkeypatch):
    good = regress.read_golden(regress.golden_path(design, "lumped"))
    stats = {"window": good["window"], "values": {k: e["value"] for k, e in good["statistics"].items()}}
    case_name, case = regress.SHORT_RUNS["lumped"].apply(design)
    monkeypatch.setattr(regress, "compute", lambda *a, **k: (None, stats, case_name, case))
    path = golden_dir / design.name / "lumped.json"
    path.write_bytes(path.read_bytes()[:1200])
    assert main(["regress", "--solvers", "lumped", "--golden-dir", str(golden_dir), "--update"]) == 0
    err = capsys.readouterr().err
    assert "is unreadable" in err and "rewriting it" in err
    doc = regress.read_golden(path)  # whole again, and checked
    assert doc["statistics"].keys() == good["statistics"].keys()
    assert main(["regress", "--solvers", "lumped", "--golden-dir", str(golden_dir)]) == 0


def test_check_against_fails_a_nan_statistic_and_a_nan_golden(design):
    good = regress.read_golden(regress.golden_path(design, "lumped"))
    values = {k: e["value"] for k, e in good["statistics"].items()}
    assert regress.check_against({"values": values}, good) == []
    bad = {**values, NAN_KEY: math.nan}
    assert [d.key for d in regress.check_against({"values": bad}, good)] == [NAN_KEY]
    nan_golden = json.loads(json.dumps(good))
    nan_golden["statistics"][NAN_KEY]["value"] = math.inf  # the check itself, if a golden ever got past the read
    assert [d.key for d in regress.check_against({"values": values}, nan_golden)] == [NAN_KEY]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, None, "x"])
def test_within_fails_on_anything_not_finite(bad):
    assert M.within(1.0, 1.0, 0.0) and M.within(1.0, 1.1, 0.2) and not M.within(1.0, 1.5, 0.2)
    assert not M.within(bad, 1.0, 1.0)
    assert not M.within(1.0, bad, 1.0)
    assert not M.within(1.0, 1.0, bad)
    assert not M.within(1.0, 1.0, -1.0)
    assert M.within(math.pi - 0.01, -math.pi + 0.01, 0.03, angle=True)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_compare_check_on_a_non_finite_value_fails(bad):
    tol = M.Tolerance(rtol=0.05)
    good = M.judge(100.0, 101.0, tol, names=("a", "b"), resolution=0.0, need_resolution=False)
    assert good["verdict"] == "pass"
    for a, b in ((100.0, bad), (bad, 100.0)):
        out = M.judge(a, b, tol, names=("a", "b"), resolution=0.0, need_resolution=False)
        assert out["verdict"] == "fail" and "not a finite number" in out["reason"]
    assert M.judge(None, 1.0, tol, names=("a", "b"), resolution=0.0, need_resolution=False)["verdict"] == "n/a"
