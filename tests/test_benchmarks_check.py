"""The speed guard: ``python benchmarks/check.py`` compares each measured ratio with its record in
benchmarks/results.json (benchmarks/bench_results.py) and fails, naming the benchmark, when the ratio falls more
than the tolerance below it. Nothing here is timed: the records and measurements are made up, except the figures
of the issue-22 regression that check.py measured on the project's machine (docs/benchmarks.md, "The speed
guard")."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCHMARK = "benchmarks/lumped_speed.py"
WHAT = "reference kernel / sdirk wall time, design aerospace_three_ring, case paper, 0.2 s simulated"


@pytest.fixture()
def bench(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    import bench_results
    import check

    return bench_results, check


def _measurement(bench_results, ratio, what=WHAT):
    return bench_results.Measurement(benchmark=BENCHMARK, what=what, ratio=ratio, reference="a fixed kernel",
                                     command=f"python {BENCHMARK}")


def _record(bench_results, ratio, machine=None, what=WHAT):
    return bench_results.as_record(_measurement(bench_results, ratio, what), machine=machine,
                                   date="2026-12-21 14:00 UTC", commit="abc1234")


def test_compare_fails_only_more_than_the_tolerance_below(bench):
    bench_results, _ = bench
    rec = _record(bench_results, 2.0, machine={"class": "m"})
    assert bench_results.compare(rec, _measurement(bench_results, 1.51)).status == "pass"
    assert bench_results.compare(rec, _measurement(bench_results, 3.0)).status == "pass"  # faster passes
    v = bench_results.compare(rec, _measurement(bench_results, 1.49))
    assert v.status == "fail"
    assert BENCHMARK in v.message and "abc1234" in v.message
    assert bench_results.compare(rec, _measurement(bench_results, 1.2), tolerance=0.5).status == "pass"


def test_compare_without_a_record_says_so(bench):
    bench_results, _ = bench
    v = bench_results.compare(None, _measurement(bench_results, 1.0))
    assert v.status == "no record" and BENCHMARK in v.message


def test_the_issue_22_regression_fails_against_the_record(bench):
    """check.py's ratios on the project's machine (docs/benchmarks.md, "The speed guard"): the record written after
    the fix (0.901), check.py on the commit that reverts the fix (0.413-0.448, three runs) and on the fix
    (0.804-0.929, five runs)."""
    bench_results, _ = bench
    rec = _record(bench_results, 0.901, machine={"class": "m"})
    for regressed in (0.413, 0.425, 0.448):
        assert bench_results.compare(rec, _measurement(bench_results, regressed)).status == "fail"
    for fixed in (0.804, 0.929):
        assert bench_results.compare(rec, _measurement(bench_results, fixed)).status == "pass"


def test_check_fails_naming_the_benchmark(bench, tmp_path):
    bench_results, check = bench
    results = tmp_path / "results.json"
    machine = bench_results.machine_class()
    results.write_text(json.dumps({"records": [_record(bench_results, 2.0, machine=machine)]}), encoding="utf-8")
    lines = []
    status = check.main(["--results", str(results)], checks=[lambda out: [_measurement(bench_results, 0.9)]],
                        out=lines.append)
    assert status == 1
    assert lines[-1] == f"check failed: {BENCHMARK}"
    assert any(line.startswith("FAIL:") for line in lines)
    lines.clear()
    assert check.main(["--results", str(results)], checks=[lambda out: [_measurement(bench_results, 1.9)]],
                      out=lines.append) == 0
    assert any(line.startswith("PASS:") for line in lines)


def test_check_on_a_new_machine_class_passes_and_records_with_the_flag(bench, tmp_path):
    bench_results, check = bench
    results = tmp_path / "results.json"
    other = {"class": "another machine"}
    results.write_text(json.dumps({"records": [_record(bench_results, 2.0, machine=other)]}), encoding="utf-8")
    lines = []
    measured = [lambda out: [_measurement(bench_results, 0.5)]]
    assert check.main(["--results", str(results)], checks=measured, out=lines.append) == 0
    assert any(line.startswith("NO RECORD:") for line in lines)
    assert len(bench_results.load(results)) == 1  # nothing written without --record
    assert check.main(["--results", str(results), "--record"], checks=measured, out=lines.append) == 0
    recs = bench_results.load(results)
    mine = bench_results.find(recs, BENCHMARK, WHAT, bench_results.machine_class()["class"])
    assert mine["ratio"] == 0.5 and mine["command"] == f"python {BENCHMARK}"
    assert {"date", "commit", "reference", "machine"} <= set(mine)
    assert bench_results.find(recs, BENCHMARK, WHAT, "another machine")["ratio"] == 2.0
    # the new record now guards this machine class
    assert check.main(["--results", str(results)], checks=[lambda out: [_measurement(bench_results, 0.3)]],
                      out=lines.append) == 1


def test_record_replaces_the_same_benchmark_what_and_machine(bench, tmp_path):
    bench_results, _ = bench
    path = tmp_path / "results.json"
    assert bench_results.record(_measurement(bench_results, 1.0), path=path) is None
    old = bench_results.record(_measurement(bench_results, 1.5), path=path)
    assert old["ratio"] == 1.0
    bench_results.record(_measurement(bench_results, 7.0, what="another ratio"), path=path)
    recs = bench_results.load(path)
    assert sorted(r["ratio"] for r in recs) == [1.5, 7.0]
    assert not list(tmp_path.glob("*.part"))
