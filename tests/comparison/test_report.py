"""Report: pure figure functions, and one atomic writer of html/md/json/figures."""

from __future__ import annotations

import html
import json

import matplotlib.pyplot as plt
import pytest

from comparison import metrics, report
from comparison.statics import solve_statics
from tests.comparison.test_metrics import synthetic_result


@pytest.fixture(scope="module")
def case(design):
    return design.case("vp360").with_changes(duration_s=0.47)  # two crank revolutions in the window


@pytest.fixture(scope="module")
def inputs(design, case):
    s = solve_statics(design, case, n_angles=90)
    a = synthetic_result(design, case, statics=s, dt=1e-4)
    b = synthetic_result(design, case, solver="mbsim", statics=s, mesh_ripple=0.09, dt=5e-5)
    return {"lumped": a, "mbsim": b}, s


def test_every_figure_is_a_pure_function_of_results(design, inputs):
    results, s = inputs
    window = metrics.steady_window(list(results.values()), design)
    figs = report.all_figures(results, window, design, s)
    assert set(figs) == set(report.FIGURES)
    n = design.layout.n_plates
    assert len(figs["mesh_force_time"].axes) == 2 * n  # whole run and zoom per plate (Fig. 17)
    assert len(figs["output_speed"].axes) == 4  # speed and acceleration, whole run and zoom (Fig. 16)
    assert len(figs["spectra"].axes) == 3  # mesh force, output speed, loaded TE
    assert figs["spectra"].axes[-1].get_xlabel().startswith("crank order")
    assert len(figs["transmission_error"].axes) == 2
    assert len(figs["load_sharing"].axes) == 3  # two solvers and the statics
    for f in figs.values():
        assert isinstance(f, plt.Figure)
        plt.close(f)


def test_write_report_writes_everything_atomically(design, case, inputs, tmp_path):
    results, s = inputs
    out = tmp_path / "rep"
    (out / "cache").mkdir(parents=True)
    (out / "cache" / "keep.txt").write_text("cached")
    (out / "notes.txt").write_text("the user's file")
    html_path = report.write_report(out, results=results, design=design, case=case, case_name="vp360", statics=s)
    assert html_path == out / "report.html"
    assert (out / "cache" / "keep.txt").read_text() == "cached"  # nothing the report did not write is touched
    assert (out / "notes.txt").read_text() == "the user's file"
    text = html_path.read_text()
    assert text.count("data:image/png;base64,") == len(report.FIGURES)
    assert "src='http" not in text and 'src="http' not in text  # opens with no server
    md = (out / "report.md").read_text()
    for key in report.FIGURES:
        assert f"figures/{key}.png" in md and (out / "figures" / f"{key}.png").stat().st_size > 1000
    data = json.loads((out / "metrics.json").read_text())
    assert data["versions"]["mujoco"] and data["versions"]["threering"]
    assert data["design"]["name"] == design.name and len(data["design"]["sha256"]) == 64
    assert data["case"]["input_speed_rpm"] == pytest.approx(360.0)
    assert data["sources"] == ["lumped", "mbsim", "statics"]
    m = data["metrics"]["mesh_force.mean.n1"]
    assert set(m["values"]) == {"lumped", "mbsim", "closed_form"} and m["kind"] == "invariant"
    assert {"difference", "rtol", "atol", "bound", "resolution", "verdict"} <= set(m["checks"][0])
    assert not [p for p in out.rglob(".*") if p.name != ".threering-manifest.json"]  # no temporary file left


def test_a_failed_report_leaves_the_old_one(design, case, inputs, tmp_path, monkeypatch):
    results, s = inputs
    out = tmp_path / "rep"
    report.write_report(out, results=results, design=design, case=case, case_name="vp360", statics=s)
    previous = (out / "report.html").read_text()

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(report, "render_html", broken)
    with pytest.raises(RuntimeError):
        report.write_report(out, results=results, design=design, case=case, case_name="vp360", statics=s)
    assert (out / "report.html").read_text() == previous
    assert not [p for p in out.rglob(".*") if p.name != ".threering-manifest.json"]


def test_shown_results_are_drawn_and_named_but_judge_nothing(design, case, inputs, tmp_path):
    """The paper's 12-DOF lumped result shown beside the judged one: drawn (grey) in the figures of
    report.SHOWS_OTHERS, named in the report's head as shown only, absent from every check."""
    results, s = inputs
    held = synthetic_result(design, case, statics=s, dt=1e-4, force_scale=1.1)
    held.attrs["lumped_support_crank"] = "prescribed"
    shown = {"lumped_prescribed": held}
    comparison = metrics.compare(results["lumped"], results["mbsim"], s, design=design, shown_results=shown)
    window = metrics.steady_window(list(results.values()), design)
    figs = report.all_figures(results, window, design, s, shown=shown)
    for key in report.SHOWS_OTHERS:
        labels = [line.get_label() for line in figs[key].axes[0].get_lines()]
        assert "lumped_prescribed (shown)" in labels, key
    for f in figs.values():
        plt.close(f)
    out = tmp_path / "rep"
    report.write_report(out, results=results, design=design, case=case, case_name="vp360", statics=s,
                        comparison=comparison, shown=shown,
                        extra_meta={"lumped_support_crank": {"judged": "free", "shown": "prescribed"}})
    md = (out / "report.md").read_text()
    assert "Judged lumped column: support crank free" in md
    assert "Shown only, judging nothing: lumped_prescribed (both cranks prescribed" in md
    header = next(line for line in md.splitlines() if line.startswith("| metric") and "lumped_prescribed" in line)
    assert "verdict" not in header  # the shown columns' table judges nothing
    data = json.loads((out / "metrics.json").read_text())
    assert data["sources"] == ["lumped", "mbsim", "statics"]
    assert all("lumped_prescribed" not in c["between"] for m in data["metrics"].values() for c in m["checks"])


def test_report_leads_with_a_badge_and_groups_by_kind(design, case, inputs, tmp_path):
    """The verdict badge with counts per kind first; one section per kind; every family's note once."""
    results, s = inputs
    comparison = metrics.compare(results["lumped"], results["mbsim"], s, design=design)
    out = tmp_path / "rep"
    report.write_report(out, results=results, design=design, case=case, case_name="vp360", statics=s,
                        comparison=comparison, speed_unit="deg/s", csv=True)
    text = (out / "report.html").read_text()
    assert text.index("class='badge'") < text.index("<h2>")
    for kind in ("Invariant metrics", "Quasi-static metrics", "Dynamic metrics"):
        assert kind in text
    assert text.index("Invariant metrics") < text.index("Quasi-static metrics") < text.index("Dynamic metrics")
    for note in comparison["notes"].values():
        assert text.count(html.escape(note)) == 1
    md = (out / "report.md").read_text()
    assert md.splitlines()[2].startswith(f"**Verdict: {comparison['verdict'].upper()}**")
    for name in results:  # time histories exported
        head = (out / "csv" / f"{name}.csv").read_text().splitlines()[0]
        assert head.startswith('"time [s]"') and "mesh_force[n1] [N]" in head


def test_speed_unit_is_checked(design, inputs):
    results, s = inputs
    window = metrics.steady_window(list(results.values()), design)
    fig = report.plot_output_speed(results, window, design, speed_unit="deg/s")
    assert "deg/s" in fig.axes[0].get_ylabel()
    plt.close(fig)
    with pytest.raises(ValueError, match="speed_unit"):
        report.plot_output_speed(results, window, design, speed_unit="rad")


def test_a_report_is_one_run_s_whatever_write_fails(design, case, inputs, tmp_path, monkeypatch):
    """Issue 24, repro 4: a report at 1100 N m with --csv, then one at 550 N m whose k-th file write fails, for
    every k (the csv folder made unwritable in the issue): the folder holds the whole 1100 N m report each time,
    never the 550 N m figures beside the 1100 N m html."""
    from reducer.io import STAGING, OutputDir

    results, s = inputs
    out = tmp_path / "cmp"
    report.write_report(out, results=results, design=design, case=case, case_name="vp360", statics=s, csv=True)
    snap = {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    other = case.with_changes(load_torque_N_m=550.0)
    s2 = solve_statics(design, other, n_angles=90)
    from tests.comparison.test_metrics import synthetic_result

    results2 = {"lumped": synthetic_result(design, other, statics=s2, dt=1e-4),
                "mbsim": synthetic_result(design, other, solver="mbsim", statics=s2, mesh_ripple=0.09, dt=5e-5)}
    # the 550 N m figures drawn once (the drawing is what this test does not test): each attempt reuses them
    window = metrics.steady_window(list(results2.values()), design)
    pngs = {key: report._png(fig) for key, fig in report.all_figures(results2, window, design, s2).items()}
    monkeypatch.setattr(report, "all_figures", lambda *a, **k: {key: key for key in pngs})
    monkeypatch.setattr(report, "_png", lambda key: pngs[key])
    real = OutputDir.atomic
    n_files = sum(1 for k in snap if k != ".threering-manifest.json")
    for k in range(n_files):
        calls = []

        def atomic(self, rel, _calls=calls, _k=k):
            _calls.append(rel)
            if len(_calls) == _k + 1:
                raise PermissionError(13, "Permission denied (injected)", str(out / rel))
            return real(self, rel)

        monkeypatch.setattr(OutputDir, "atomic", atomic)
        with pytest.raises(PermissionError):
            report.write_report(out, results=results2, design=design, case=other, case_name="vp360", statics=s2,
                                csv=True)
        monkeypatch.setattr(OutputDir, "atomic", real)
        now = {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()}
        now.pop(".threering-manifest.json")
        assert now == {k2: v for k2, v in snap.items() if k2 != ".threering-manifest.json"}, calls[-1]
        assert not (out / STAGING).exists()
    report.write_report(out, results=results2, design=design, case=other, case_name="vp360", statics=s2, csv=True)
    meta = json.loads((out / "metrics.json").read_text())
    assert "550" in (out / "report.md").read_text() and meta["case"]["load_torque_N_m"] == 550.0
