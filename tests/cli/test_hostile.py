"""Hostile and careless input (issue 12): each repro of the issue, and the general mechanism behind its fix.

1. nothing of the user's is lost (owned output folders, reducer.io.OutputDir)
2. no name escapes its folder (reducer.io.safe_name / safe_join, checked when a design is loaded)
3. temporary files cannot be hijacked by a planted link; final files get the umask's mode
4. corrupt or mismatched state is discarded with a warning and recomputed (cache records, calibration digest)
5. options are checked before any compute, named as typed, sizes estimated
6. Ctrl-C and SIGTERM end a command with one line and 130 / 143, no partial file, a rerun works
7. small things: no option abbreviation, no MUJOCO_LOG.TXT, a missing command module is an error
8. two commands on one output folder: the second refuses cleanly
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cli.main import main
from reducer.design import DEFAULT_DESIGN, load_design
from reducer.errors import CorruptFileError, DesignError, OutputError
from reducer.io import (
    MANIFEST,
    OutputDir,
    atomic_path,
    dumps_checked,
    read_json_checked,
    remove_partial_files,
    safe_join,
    safe_name,
    write_text_atomic,
)

ROOT = Path(__file__).resolve().parents[2]


def _design_file(tmp_path: Path, *, old: str = "", new: str = "", raw: bytes | None = None) -> Path:
    """A copy of the shipped design with ``old`` replaced by ``new`` (or the bytes ``raw``)."""
    path = tmp_path / "design.toml"
    text = DEFAULT_DESIGN.read_text(encoding="utf-8")
    if old:
        assert old in text
    path.write_bytes(raw if raw is not None else text.replace(old, new).encode())
    return path


def _one_line_error(err: str, *needles: str) -> None:
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def _partial_files(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if ".part" in p.name]


# ---------------------------------------------------------------------------------------------------------------
# 1. Owned output folders
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_compare_into_a_folder_with_the_users_files_keeps_them(tmp_path, capsys):
    """Repro 1: `mkdir d; echo x > d/thesis.tex; threering compare --solvers lumped --duration 0.2 --out d`."""
    d = tmp_path / "d"
    (d / "chapter").mkdir(parents=True)
    (d / "thesis.tex").write_text("x\n")
    (d / "chapter" / "one.tex").write_text("y\n")
    args = ["compare", "--solvers", "lumped", "--duration", "0.2", "--no-show-other-lumped", "--out", str(d)]
    assert main(args) == 0
    assert (d / "thesis.tex").read_text() == "x\n" and (d / "chapter" / "one.tex").read_text() == "y\n"
    assert (d / "report.html").is_file() and (d / "metrics.json").is_file()
    assert main(args) == 0  # a rerun into its own folder (the cache reused), the user's files still there
    assert "reused cached result" in capsys.readouterr().err
    assert (d / "thesis.tex").read_text() == "x\n"
    assert not _partial_files(d)


@pytest.mark.parametrize("argv, outputs", [
    (["ltca", "--positions", "8"], ("ltca.json",)),
    (["sweep", "--rpm", "360", "--torque", "1100", "--solvers", "lumped", "--duration", "0.3", "--workers", "1"],
     ("sweep.json", "sweep.csv")),
    (["montecarlo", "--samples", "1", "--seed", "1", "--vary", "planetary_bearing.radial_clearance=uniform(0, 1 um)",
      "--duration", "0.3", "--workers", "1"], ("montecarlo.json", "montecarlo.csv")),
], ids=("ltca", "sweep", "montecarlo"))
def test_every_writing_command_keeps_the_users_files_and_refuses_a_foreign_output(argv, outputs, tmp_path, capsys):
    """The owned output folder of ltca, sweep and montecarlo as of compare: the user's files stay, a file of an
    output's name that threering did not write is refused with one line before any work."""
    d = tmp_path / "d"
    d.mkdir()
    (d / "thesis.tex").write_text("x\n")
    assert main([*argv, "--out", str(d)]) == 0
    assert (d / "thesis.tex").read_text() == "x\n"
    assert all((d / name).is_file() for name in outputs)
    assert main([*argv, "--out", str(d)]) == 0  # a rerun into its own folder
    capsys.readouterr()
    foreign = tmp_path / "f"
    foreign.mkdir()
    (foreign / outputs[0]).write_text("my notes\n")
    assert main([*argv, "--out", str(foreign)]) == 2
    _one_line_error(capsys.readouterr().err, outputs[0])
    assert (foreign / outputs[0]).read_text() == "my notes\n"


def test_a_foreign_file_of_an_output_name_is_refused_before_any_compute(tmp_path, capsys):
    d = tmp_path / "d"
    d.mkdir()
    (d / "report.md").write_text("my notes\n")
    t0 = time.perf_counter()
    assert main(["compare", "--solvers", "lumped", "--duration", "0.2", "--out", str(d)]) == 2
    assert time.perf_counter() - t0 < 20  # refused, not run (a run takes longer and prints "running")
    err = capsys.readouterr().err
    _one_line_error(err, "--out", "report.md", "not written by threering")
    assert (d / "report.md").read_text() == "my notes\n"
    assert sorted(p.name for p in d.iterdir()) == ["report.md"]  # nothing written


def test_a_foreign_cache_folder_is_refused(tmp_path, capsys):
    d = tmp_path / "d"
    (d / "cache").mkdir(parents=True)
    (d / "cache" / "mine.dat").write_text("z")
    assert main(["compare", "--solvers", "lumped", "--duration", "0.2", "--out", str(d)]) == 2
    _one_line_error(capsys.readouterr().err, "'cache'", "not made by threering")
    assert (d / "cache" / "mine.dat").read_text() == "z"


def test_output_dir_writes_records_and_prunes_only_its_own_files(tmp_path):
    d = tmp_path / "out"
    d.mkdir()
    (d / "notes.txt").write_text("user")
    with OutputDir(d, command="lumped") as out:
        out.write_text("a.txt", "1")
        out.write_text("figures/b.png", "2")
    record = json.loads((d / MANIFEST).read_text())
    assert set(record["files"]) == {"a.txt", "figures/b.png"}
    (d / "a.txt").write_text("edited by the user")  # changed since threering wrote it: no longer ours
    with OutputDir(d, command="lumped") as out:
        with pytest.raises(OutputError, match="a.txt"):
            out.write_text("a.txt", "3")
        out.write_text("c.txt", "4")
        removed = out.prune()  # figures/b.png was written by this command before, not now: stale, removed
    assert removed == [d / "figures" / "b.png"]
    assert (d / "a.txt").read_text() == "edited by the user" and (d / "notes.txt").read_text() == "user"


def test_an_output_file_that_is_a_link_is_refused_and_its_target_kept(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    d = tmp_path / "d"
    d.mkdir()
    (d / "modal.json").symlink_to(victim)
    assert main(["modal", "--out", str(d)]) == 2
    _one_line_error(capsys.readouterr().err, "modal.json", "not written by threering")
    assert victim.read_text() == "precious"


def test_a_damaged_output_record_makes_every_file_foreign_not_overwritten(tmp_path, caplog):
    d = tmp_path / "d"
    with OutputDir(d, command="modal") as out:
        out.write_text("modal.json", "{}")
    (d / MANIFEST).write_text('{"format": "threering-outputs/1", "files": {"modal.json"')  # truncated
    with OutputDir(d, command="modal") as out:
        with pytest.raises(OutputError, match="modal.json"):
            out.write_text("modal.json", "{}")
        out.write_text("other.json", "{}")  # a new name is still writable, and the record is rewritten whole
    assert any("output record" in r.message for r in caplog.records)
    assert set(json.loads((d / MANIFEST).read_text())["files"]) == {"other.json"}


def test_output_dir_refuses_a_regular_file_and_a_symlinked_subfolder(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(OutputError, match="is a file"):
        OutputDir(f)
    d = tmp_path / "d"
    d.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (d / "figures").symlink_to(elsewhere)
    with OutputDir(d) as out, pytest.raises(OutputError, match="figures"):
        out.write_text("figures/x.png", "1")
    assert not list(elsewhere.iterdir())
    with OutputDir(d) as out:
        for bad in ("../x", "/etc/passwd", ".hidden", "a/../../b"):
            with pytest.raises(OutputError):
                out.path(bad)


def test_out_that_is_a_regular_file_is_refused_before_the_run(tmp_path, capsys):
    f = tmp_path / "plain"
    f.write_text("x")
    for cmd in (["lumped", "--duration", "0.05"], ["vp", "--duration", "0.02"],
                ["compare", "--solvers", "lumped", "--duration", "0.2"]):
        assert main([*cmd, "--out", str(f)]) == 2
        _one_line_error(capsys.readouterr().err, "--out", "is a file")
    assert f.read_text() == "x"


# ---------------------------------------------------------------------------------------------------------------
# 2. Safe names
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["../x", "/tmp/abs", "x/../../victim", "..", ".", ".hidden", "a b", "", "a\\b",
                                  "x" * 101, "naïve"])
def test_unsafe_names_are_refused_at_load_time_naming_the_field(tmp_path, name):
    path = _design_file(tmp_path, old='name = "aerospace_three_ring"', new=f"name = {json.dumps(name)}")
    with pytest.raises(DesignError, match=r"^name: "):
        load_design(path)
    path = _design_file(tmp_path, old="[cases.vp360]", new=f"[cases.{json.dumps(name)}]")
    with pytest.raises(DesignError, match=r"^cases\."):
        load_design(path)


@pytest.mark.parametrize("name", ["aerospace_three_ring", "v1.2-x", "A_0"])
def test_safe_names_pass(name):
    assert safe_name(name, "name") == name


def test_safe_join_refuses_a_link_out_of_its_root(tmp_path):
    root = tmp_path / "mjcf"
    root.mkdir()
    (root / "evil").symlink_to("/")
    with pytest.raises(OutputError, match="outside"):
        safe_join(root, "evil")
    with pytest.raises(DesignError):
        safe_join(root, "..")
    assert safe_join(root, "good", "calibration.json") == root / "good" / "calibration.json"


def test_regress_update_and_the_builder_refuse_an_unsafe_design_name(tmp_path, capsys):
    path = _design_file(tmp_path, old='name = "aerospace_three_ring"', new='name = "../../x"')
    gdir = tmp_path / "golden"
    assert main(["regress", "--update", "--solvers", "lumped", "--design", str(path), "--golden-dir", str(gdir)]) == 2
    _one_line_error(capsys.readouterr().err, "name:", "'../../x'")
    assert not gdir.exists() and not (tmp_path / "x").exists()
    # the models are regenerated by python -m mbsim.calibrate (the builder only builds)
    proc = subprocess.run([sys.executable, "-m", "mbsim.calibrate", str(path)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    _one_line_error(proc.stderr, "name:")


def test_the_cache_key_does_not_follow_a_model_folder_link(tmp_path, monkeypatch, design):
    """A model folder models/mjcf/<name> that is a link out of models/mjcf is refused, not walked."""
    import dataclasses

    from studies import cache as run_cache

    fake_root = tmp_path / "root"
    for package in ("reducer", "mbsim"):
        (fake_root / package).mkdir(parents=True)
        (fake_root / package / "m.py").write_text("x = 1\n")
    (fake_root / "models" / "mjcf").mkdir(parents=True)
    (fake_root / "models" / "mjcf" / "linked").symlink_to("/")
    monkeypatch.setattr(run_cache, "ROOT", fake_root)
    monkeypatch.setattr(run_cache, "_mjcf_root", lambda: fake_root / "models" / "mjcf")
    with pytest.raises(OutputError, match="outside"):
        run_cache.code_hash("mbsim", dataclasses.replace(design, name="linked"))


# ---------------------------------------------------------------------------------------------------------------
# 3. Temporary files and modes
# ---------------------------------------------------------------------------------------------------------------


def test_a_planted_link_at_the_old_temporary_name_is_not_followed(tmp_path):
    """Repro 3: render --video wrote through .<stem>.part<suffix>; a link planted there overwrote its target."""
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    target = tmp_path / "video.mp4"
    (tmp_path / ".video.part.mp4").symlink_to(victim)
    with atomic_path(target) as tmp:
        assert tmp.suffix == ".mp4" and tmp.parent == tmp_path and not tmp.is_symlink()
        tmp.write_bytes(b"frames")
    assert victim.read_text() == "precious" and target.read_bytes() == b"frames"


def test_final_files_have_the_umask_mode_not_0600(tmp_path):
    old = os.umask(0o022)
    try:
        p = write_text_atomic(tmp_path / "a.json", "{}")
        with OutputDir(tmp_path / "o") as out:
            q = out.write_text("r.md", "x")
    finally:
        os.umask(old)
    assert p.stat().st_mode & 0o777 == 0o644 and q.stat().st_mode & 0o777 == 0o644


def test_an_interrupted_write_leaves_no_partial_file_and_the_old_content(tmp_path):
    from cli.main import Interrupted

    d = tmp_path / "d"
    with OutputDir(d, command="x") as out:
        out.write_text("r.txt", "old")
    with pytest.raises(Interrupted), OutputDir(d, command="x") as out, out.atomic("r.txt") as tmp:
        tmp.write_text("half")
        raise Interrupted(signal.SIGTERM)
    assert (d / "r.txt").read_text() == "old" and not _partial_files(d)
    with OutputDir(d, command="x") as out:  # the rerun may replace it: the record still knows the file
        out.write_text("r.txt", "new")
    assert (d / "r.txt").read_text() == "new"
    remove_partial_files()


# ---------------------------------------------------------------------------------------------------------------
# 4. Corrupt or mismatched state
# ---------------------------------------------------------------------------------------------------------------


@pytest.fixture()
def fake_solver(monkeypatch, design):
    """The cache's solver_function returning a synthetic result (counted), so the cache logic runs in milliseconds."""
    from studies import cache as run_cache
    from tests.comparison.test_metrics import synthetic_result

    calls = []

    def solve(design_, case, *, case_name, progress, **options):
        calls.append(options)
        return synthetic_result(design_, case, dt=1e-3, mesh_ripple=0.08 * (1 + len(calls)), duration=0.2)

    monkeypatch.setattr(run_cache, "solver_function", lambda name: solve)
    return calls


@pytest.mark.parametrize("damage", ["truncate", "empty", "garbage", "other_variant", "no_record", "bad_record"])
def test_a_damaged_cache_entry_is_warned_discarded_and_recomputed(tmp_path, design, fake_solver, caplog, damage):
    from studies import cache as run_cache

    case = design.case("vp360").with_changes(duration_s=0.2)
    cache = tmp_path / "cache"
    a, from_cache = run_cache.run_or_load("lumped", design, case, "vp360", cache_dir=cache, progress=False,
                                     options={"support_crank": "free"})
    assert not from_cache and len(fake_solver) == 1
    b, _ = run_cache.run_or_load("lumped", design, case, "vp360", cache_dir=cache, progress=False,
                            options={"support_crank": "prescribed"})
    key = run_cache.cache_key(design, case, "lumped", {"support_crank": "free"})
    nc, record = cache / f"lumped-{key}.nc", cache / f"lumped-{key}.json"
    other = next(p for p in cache.glob("lumped-*.nc") if p != nc)
    if damage == "truncate":
        nc.write_bytes(nc.read_bytes()[: nc.stat().st_size // 2])
    elif damage == "empty":
        nc.write_bytes(b"")
    elif damage == "garbage":
        nc.write_bytes(os.urandom(4096))
    elif damage == "other_variant":  # a result of the other variant copied over this key, record and all
        nc.write_bytes(other.read_bytes())
        record.write_bytes(other.with_suffix(".json").read_bytes())
    elif damage == "no_record":
        record.unlink()
    else:
        record.write_text("[1, 2")
    again, from_cache = run_cache.run_or_load("lumped", design, case, "vp360", cache_dir=cache, progress=False,
                                         options={"support_crank": "free"})
    assert not from_cache and len(fake_solver) == 3  # recomputed, not trusted
    assert any("cache" in r.message and "recomputing" in r.message for r in caplog.records)
    again2, from_cache = run_cache.run_or_load("lumped", design, case, "vp360", cache_dir=cache, progress=False,
                                          options={"support_crank": "free"})
    assert from_cache and len(fake_solver) == 3  # healed: the next run reuses the fresh entry


@pytest.mark.parametrize("damage", ["truncate", "list", "binary", "softer", "missing_key"])
def test_a_damaged_calibration_is_ignored_with_a_warning(tmp_path, monkeypatch, design, caplog, damage):
    """Repro 4/6: calibration_mesh.json truncated, list-shaped, binary, or edited to a 10x softer contact with its
    fingerprint intact: read_calibration refuses it (warned), so the contact is recalibrated, not used."""
    from mbsim import calibrate

    folder = tmp_path / design.name
    folder.mkdir()
    original = calibrate.calibration_path(design, "mesh").read_text(encoding="utf-8")
    monkeypatch.setattr(calibrate, "MJCF_DIR", tmp_path)
    path = calibrate.calibration_path(design, "mesh")
    assert path.parent == folder
    path.write_text(original)
    assert calibrate.read_calibration(design, "mesh")["fingerprint"] == json.loads(original)["fingerprint"]
    doc = json.loads(original)
    if damage == "truncate":
        path.write_text(original[: len(original) // 2])
    elif damage == "list":
        path.write_text("[1, 2, 3]\n")
    elif damage == "binary":
        path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe" + os.urandom(64))
    elif damage == "softer":
        doc["contact_stiffness_N_per_m"] /= 10
        path.write_text(json.dumps(doc, indent=2, sort_keys=True))
    else:  # digest recomputed but a value the run reads is gone
        del doc["contact_impedance"]
        path.write_text(dumps_checked(doc))
    assert calibrate.read_calibration(design, "mesh") is None
    assert any("calibration" in r.message for r in caplog.records if r.levelname == "WARNING")


def test_checked_json_refuses_edits_and_non_objects(tmp_path):
    p = tmp_path / "x.json"
    p.write_text(dumps_checked({"a": 1.5, "b": [1, 2]}))
    assert read_json_checked(p, "x", numbers=("a",))["b"] == [1, 2]
    p.write_text(p.read_text().replace("1.5", "15"))
    with pytest.raises(CorruptFileError, match="does not match"):
        read_json_checked(p, "x")
    p.write_text(dumps_checked({"a": -1}))
    with pytest.raises(CorruptFileError, match="a = -1"):
        read_json_checked(p, "x", numbers=("a",))


def test_vp_with_a_too_short_duration_is_refused_before_it_runs(tmp_path, capsys):
    """Repro 4/7: `vp --duration 1e-4` reported a "steady" output speed of +49.5 r/min; `--duration 0.10005`
    wrote its files, then exited 2."""
    for duration in ("1e-4", "0.10005"):
        out = tmp_path / duration
        assert main(["vp", "--duration", duration, "--out", str(out)]) == 2
        _one_line_error(capsys.readouterr().err, f"--duration {float(duration):g} s", "too short", "mesh cycle")
        assert not out.exists()


@pytest.mark.slow
def test_lumped_sample_rate_does_not_set_the_integration_step(design):
    """Repro 4: the mesh-force RMS was 4.28 N at 20 kHz and 8.13 N at 2 kHz (the step followed the sampling).
    With the step held at <= 25 us, the RMS of the varying part agrees within 10 % (the 2 kHz samples still
    hold 11 per mesh cycle at 164.75 r/min; what differs is sampling, not integration)."""
    from lumped import solve

    case = design.case("paper").with_changes(duration_s=0.3)
    rms = {}
    for rate in (20_000.0, 2_000.0):
        ds = solve.run(design, case, case_name="paper", sample_rate_hz=rate)
        rms[rate] = solve.steady_summary(ds)["mesh_force_rms_N"]
        assert ds.attrs["lumped_step_s"] == pytest.approx(solve.DEFAULT_MAX_STEP_S)  # the same step at both rates
    for hi, lo in zip(rms[20_000.0], rms[2_000.0], strict=True):
        assert lo == pytest.approx(hi, rel=0.10)


def test_the_run_size_estimate_covers_a_real_run(design):
    from comparison import solvers
    from lumped import solve

    case = design.case("paper").with_changes(duration_s=0.05)
    ds = solve.run(design, case, case_name="paper")
    assert solvers.run_size_bytes("lumped", case) >= ds.nbytes


# ---------------------------------------------------------------------------------------------------------------
# 5. Validation before compute, as typed
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("argv", "needles"), [
    (["lumped", "--torque", "-100"], ["--torque -100", "N m"]),
    (["lumped", "--rpm", "-360"], ["--rpm -360", "r/min"]),
    (["vp", "--rpm", "nan"], ["--rpm nan"]),
    (["lumped", "--duration", "-1"], ["--duration -1"]),
    (["lumped", "--duration", "inf"], ["--duration inf"]),
    (["lumped", "--duration", "1e-6"], ["--duration 1e-06 s", "too short"]),
    (["lumped", "--duration", "1e9"], ["memory", "72.8 PiB"]),  # 1e9 s x 20 kHz x 4 kB
    (["lumped", "--duration", "0.2", "--sample-rate", "1e12"], ["memory", "TiB"]),
    (["lumped", "--duration", "0.2", "--sample-rate", "1"], ["--sample-rate 1", "mesh cycle"]),
    (["vp", "--duration", "1e9"], ["memory"]),
    (["vp", "--duration", "0.02", "--timestep", "-1"], ["--timestep -1"]),
    (["vp", "--duration", "0.02", "--timestep", "1e-12"], ["--timestep 1e-12", ">= 1e-08 s"]),
    (["compare", "--settle", "nan"], ["--settle nan"]),
    (["compare", "--mbsim-timestep", "-1"], ["--mbsim-timestep -1"]),
    (["compare", "--mbsim-timestep", "1e-4"], ["--mbsim-timestep 0.0001", "not allowed", "omega dt <= 1.2"]),
    (["compare", "--duration", "0.11"], ["--duration 0.11 s", "too short"]),
    (["compare", "--rpm", "0.001"], ["too short", "mesh cycle", "0.001 r/min"]),
    (["compare", "--duration", "1e7"], ["memory", "745 TiB"]),
    (["compare", "--solvers", "lumped,lumped"], ["--solvers"]),
    (["compare", "--rpm", "1e6"], ["--rpm 1e+06", "too fast", "r/min"]),  # aliased at the 20 kHz sampling
    (["vp", "--rpm", "1e6", "--duration", "0.02"], ["--rpm 1e+06", "too fast"]),
    (["render", "--video-duration", "nan"], ["--video-duration nan"]),
    (["render", "--video", "x.avi"], ["--video", ".avi"]),
    (["render", "--out", "x.txt"], ["--out x.txt", ".txt"]),
    (["design", "--crank-angle", "inf"], ["--crank-angle inf"]),
])
def test_bad_options_are_refused_at_once_naming_the_option_as_typed(tmp_path, capsys, caplog, argv, needles):
    out_opt = [] if argv[0] in ("design", "render") else ["--out", str(tmp_path / "o")]
    t0 = time.perf_counter()
    assert main([*argv, *out_opt]) == 2
    assert time.perf_counter() - t0 < 20  # no solver ran
    err = capsys.readouterr().err
    _one_line_error(err, *needles)
    assert "cases." not in err  # the option as typed, not the design field it would set
    assert not [r for r in caplog.records if r.levelname == "WARNING"]  # refused, not warned first
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("raw", "needle"), [
    (DEFAULT_DESIGN.read_bytes() + "# caf\xe9\n".encode("latin-1"), "not UTF-8"),
    (b"x = " + b"[" * 100_000 + b"]" * 100_000 + b"\n", "nested"),
    (b"a = 1\n" + b"[t]\n" * 3, "not valid TOML"),
    (b"\x00\x01\x02\xff" * 100, "not UTF-8"),
    (b"# padding\n" * 200_000, "larger than"),
])
def test_a_broken_design_file_is_one_line(tmp_path, capsys, raw, needle):
    path = _design_file(tmp_path, raw=raw)
    assert main(["design", "--design", str(path)]) == 2
    _one_line_error(capsys.readouterr().err, "design file", needle)


def test_option_prefixes_are_not_taken(capsys):
    """Repro 8: `--torq 1100` was taken for `--torque`."""
    for argv in (["lumped", "--torq", "1100"], ["compare", "--dur", "0.2"], ["--verb", "design"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
    assert "unrecognized arguments" in capsys.readouterr().err


def test_a_missing_command_module_is_an_error(monkeypatch, capsys):
    from cli import main as cli

    monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, "nosuch"))
    assert cli.main(["design", "--json"]) == 2
    _one_line_error(capsys.readouterr().err, "cli/nosuch.py", "missing")


def test_render_without_ffmpeg_names_the_video_extra(tmp_path, monkeypatch, capsys):
    import builtins
    import shutil

    from cli import render as cmd_render

    real_import = builtins.__import__

    def no_imageio(name, *args, **kwargs):
        if name == "imageio_ffmpeg":
            raise ImportError("No module named 'imageio_ffmpeg'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setattr(builtins, "__import__", no_imageio)
    with pytest.raises(DesignError, match=r"\.\[video\]"):
        cmd_render._video_writer_check(tmp_path / "v.mp4")
    assert cmd_render._video_writer_check(tmp_path / "v.gif") is None


def test_mujoco_writes_no_log_file_into_the_working_folder(tmp_path):
    code = ("import mbsim.builder, mujoco\n"
            "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><joint/><geom size=\".1\"/></body>"
            "</worldbody></mujoco>')\n"
            "d = mujoco.MjData(m); d.qvel[:] = 1e30\n"
            "[mujoco.mj_step(m, d) for _ in range(3)]\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "MuJoCo: Nan, Inf or huge value" in proc.stderr  # the warning is logged ...
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()  # ... not written into the working folder


# ---------------------------------------------------------------------------------------------------------------
# 6. Interrupts
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(("command", "sig", "status"), [
    ("vp", signal.SIGINT, 130), ("vp", signal.SIGTERM, 143),
    ("lumped", signal.SIGINT, 130),  # inside numba-compiled code: numba wraps the interrupt in a SystemError
])
def test_an_interrupt_ends_the_command_in_seconds_with_one_line(tmp_path, command, sig, status):
    out = tmp_path / "o"
    extra = ["--contact", "planar"] if command == "vp" else []
    argv = [sys.executable, "-m", "cli", command, *extra, "--out", str(out)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([*argv, "--duration", "20"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 120
    while not out.exists() and time.monotonic() < deadline:  # the folder is made (and locked) before the run
        time.sleep(0.2)
    time.sleep(3.0)  # inside the run
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10
    assert proc.returncode == status
    assert "Traceback" not in err
    last = err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith(f"threering {command}: interrupted by {signal.Signals(sig).name}"), err[-500:]
    assert not _partial_files(tmp_path)
    assert not out.exists() or not [p for p in out.iterdir() if p.suffix == ".nc"]  # no result pretends to be done
    rerun = subprocess.run([*argv, "--duration", "0.05", "--no-figures"], cwd=tmp_path, capture_output=True,
                           text=True, env=env, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]


# ---------------------------------------------------------------------------------------------------------------
# 8. Concurrency
# ---------------------------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_two_compares_on_one_out_both_complete_or_one_refuses(tmp_path):
    out = tmp_path / "shared"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    argv = [sys.executable, "-m", "cli", "compare", "--solvers", "lumped", "--duration", "0.3",
            "--no-show-other-lumped", "--out", str(out)]
    first = subprocess.Popen(argv, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    second = subprocess.Popen(argv, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    results = [(p.wait(timeout=600), p.communicate()[1]) for p in (first, second)]
    assert any(code == 0 for code, _ in results)
    for code, err in results:
        assert code == 0 or (code == 2 and "another threering command is writing into this folder" in err), err
        assert "Traceback" not in err
    assert json.loads((out / "metrics.json").read_text())["sources"][0] == "lumped"
    assert not _partial_files(out)



def test_a_second_command_on_a_locked_output_folder_refuses_cleanly(tmp_path, capsys):
    d = tmp_path / "d"
    with OutputDir(d, command="compare"):  # another command holds the folder (flock on the directory)
        assert main(["compare", "--solvers", "lumped", "--duration", "0.2", "--out", str(d)]) == 2
        _one_line_error(capsys.readouterr().err, "--out", "another threering command")
    code = ("import fcntl, os, sys, time\n"
            "fd = os.open(sys.argv[1], os.O_RDONLY | os.O_DIRECTORY)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX)\nprint('locked', flush=True)\ntime.sleep(60)\n")
    holder = subprocess.Popen([sys.executable, "-c", code, str(d)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert main(["modal", "--out", str(d)]) == 2  # another process holds it
        _one_line_error(capsys.readouterr().err, "another threering command")
    finally:
        holder.kill()
        holder.wait()
    assert main(["modal", "--out", str(d)]) == 0  # released when the holder ended, however it ended
    assert (d / "modal.json").is_file()


@pytest.mark.parametrize("damage", ["truncate", "list", "edited", "empty"])
def test_a_damaged_cached_contact_is_discarded(tmp_path, caplog, damage):
    """A truncated contact-*.json broke every sweep rerun; read_cached_contact returns None (warned) instead."""
    from studies import cache as run_cache

    path = tmp_path / "contact-0123456789abcdef.json"
    doc = {"load_torque_N_m": 1100.0, "stiffness_N_per_m": 4.2e7, "damping_N_s_per_m": 66.3, "impedance": 1e-3,
           "friction": 0.0}
    run_cache.write_cached_contact(path, doc)
    assert run_cache.read_cached_contact(path)["stiffness_N_per_m"] == 4.2e7
    text = path.read_text()
    path.write_text({"truncate": text[: len(text) // 2], "list": "[]", "empty": "",
                     "edited": text.replace("42000000.0", "4200000.0")}[damage])
    assert run_cache.read_cached_contact(path) is None
    assert any("cached contact" in r.message for r in caplog.records)


def test_a_lumped_divergence_names_the_time_and_the_diverged_coordinate(design):
    """Repro 8: the message named the last good sample; it now reads the diverged state itself, so the named
    coordinate is beyond its runaway bound (ratio > 1) at the named time."""
    import re

    from lumped import solve
    from reducer.errors import SolverError

    case = design.case("paper").with_changes(load_torque_N_m=1e10, duration_s=0.05)
    with pytest.raises(SolverError) as exc:
        solve.run(design, case, case_name="paper")
    m = re.search(r"diverged at t = ([0-9.e+-]+) s: .*largest deviation in (\w+) = \S+ \(([0-9.e+-]+) x its runaway",
                  str(exc.value))
    assert m, str(exc.value)
    from lumped import model

    assert 0 < float(m.group(1)) < 0.05  # the time it went, inside the run
    assert m.group(2) in model.dof_names(design.layout.n_plates, support_crank="prescribed")
    assert float(m.group(3)) > 1.0  # the diverged state (the last good sample was inside its bound)


@pytest.mark.slow
def test_a_calibration_divergence_is_reported_when_it_happens_without_the_noise(design, caplog):
    """Repro 8: a diverging calibration was reported at the end of its static run (t = 0.012 s) after 50 lines
    of MuJoCo warnings; now it stops within 10 steps of the first bad state, and each kind of warning is logged
    once. The divergence: Euler, which takes the support bushings' damping explicitly on every MuJoCo version
    (unstable at the calibration's 1e-5 s; implicitfast does too on 4.2 but not on 4.0-4.1; the repro's 2e5 N m
    load no longer diverges under the discrete integrator, its teeth pass through and the static run refuses that
    instead)."""
    import logging
    import re

    from mbsim import calibrate, mujoco_log
    from mbsim.builder import BuildOptions
    from reducer.errors import SolverError

    case = design.case("vp360")
    caplog.set_level(logging.WARNING, logger="mbsim")
    with pytest.raises(SolverError, match="contact calibration, static run") as exc:
        calibrate.calibrate(design, case, options=BuildOptions(contact_model="mesh", integrator="euler"))
    t = float(re.search(r"diverged at t = ([0-9.e+-]+) s", str(exc.value)).group(1))
    assert t < 1e-3  # the first warnings say Time = 0.0001
    mujoco_log.to_log("Linesearch objective is not convex")
    mujoco_log.to_log("Linesearch objective is not convex")
    assert sum("Linesearch" in r.message for r in caplog.records if r.levelname == "WARNING") <= 1


def test_render_without_an_offscreen_context_is_one_line(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT), MUJOCO_GL="no-such-backend")
    proc = subprocess.run([sys.executable, "-m", "cli", "render", "--out", str(tmp_path / "r.png")],
                          cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2
    _one_line_error(proc.stderr, "OpenGL", "MUJOCO_GL='no-such-backend'")
    assert not list(tmp_path.iterdir())


def test_operating_system_errors_are_one_line(tmp_path, capsys):
    """A name too long, an --out under a regular file: one line naming it, exit 2, no traceback."""
    assert main(["modal", "--out", str(tmp_path / ("x" * 300))]) == 2
    _one_line_error(capsys.readouterr().err, "File name too long")
    (tmp_path / "plain").write_text("x")
    assert main(["modal", "--out", str(tmp_path / "plain" / "sub")]) == 2
    _one_line_error(capsys.readouterr().err, "--out", "is not a folder")
