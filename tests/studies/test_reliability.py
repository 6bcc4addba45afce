"""Issue 24 on the studies: every Monte Carlo option checked before work, resource limits in one line, a result
folder whole or not at all, finished samples journaled and resumed, and Dask faults (a worker killed, the
scheduler killed) ending a study with one line instead of a silent wait or a traceback. The Dask faults run on
``dask scheduler`` / ``dask worker --no-nanny`` processes on 127.0.0.1 only, and end within seconds."""

from __future__ import annotations

import json
import math
import signal
import socket
import subprocess
import sys
import threading
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from cli.main import main
from reducer.design import load_design
from reducer.io import STAGING
from studies import distributed as D
from studies import montecarlo as M

DASK = str(Path(sys.executable).with_name("dask"))
V = "planetary_bearing.radial_clearance=uniform(0 um, 10 um)"
BEARINGS = ["n1_input", "n1_support", "n2_input", "n2_support", "n3_input", "n3_support", "output"]


@pytest.fixture(scope="module")
def design():
    return load_design()


def _no_cluster(monkeypatch):
    def refuse(*_a, **_k):
        raise AssertionError("a cluster was started for a study that should have been refused")

    monkeypatch.setattr(D, "open_client", refuse)


def _one_line(capsys, *needles):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    for n in needles:
        assert n in err[0], err
    return err[0]


# ---------------------------------------------------------------------------------------------------------------
# Repro 8, 5: options and limits before any work
# ---------------------------------------------------------------------------------------------------------------

def test_a_duration_without_a_whole_revolution_is_refused_before_the_nominal_run(tmp_path, capsys, monkeypatch):
    _no_cluster(monkeypatch)
    t0 = time.perf_counter()
    assert main(["montecarlo", "--samples", "2", "--seed", "1", "--vary", V, "--duration", "0.2",
                 "--out", str(tmp_path / "mc")]) == 2
    line = _one_line(capsys, "--duration 0.2 s", "holds no whole crank revolution", "--duration >=")
    assert time.perf_counter() - t0 < 30, line  # a check, not an 11 s run (generous: the machine is loaded)
    assert not (tmp_path / "mc").exists()


@pytest.mark.parametrize(("argv", "needles"), [
    (["--samples", "1000000000"], ("--samples 1000000000: not allowed", "at most")),
    (["--workers", "999"], ("--workers: 999 is not allowed", "core")),
])
def test_samples_and_workers_are_bounded_by_the_machine_in_one_line(argv, needles, tmp_path, capsys, monkeypatch):
    _no_cluster(monkeypatch)
    base = {"--samples": "2", "--seed": "1"}
    base.update(dict(zip(argv[::2], argv[1::2], strict=True)))
    extra = [x for k, v in base.items() if k == "--workers" for x in (k, v)]
    cmd = ["montecarlo", "--samples", base["--samples"], "--seed", "1", "--vary", V, *extra,
           "--out", str(tmp_path / "mc")]
    tracemalloc.start()
    assert main(cmd) == 2
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    _one_line(capsys, *needles)
    assert peak < 200 * 2**20  # refused before drawing 10^9 values (it grew to 7.9 GB)


def test_the_client_memory_estimate_holds_the_measured_memory_per_sample(design):
    """The estimate of check_study_size against tracemalloc: 20 000 synthetic finished samples read back as the
    study reads its journal, the table, the percentiles and the netCDF table."""
    n = 20_000
    varies = M.parse_vary([V], design)
    cols = [c for c, _ in M.statistic_columns(design, BEARINGS)]
    rng = np.random.default_rng(0)
    tracemalloc.start()
    values = M.draw(varies, n, 1)
    results = [M.SampleResult(index=j, stats={c: float(x) for c, x in zip(cols, rng.random(len(cols)), strict=True)},
                              from_cache=False, solver_wall_time_s=1.0, bearings=list(BEARINGS)) for j in range(n)]
    columns, rows = M.study_table(design, varies, values, results, bearings=BEARINGS)
    M.percentiles(rows, [c for c, _ in columns if c != "sample"])
    ds = M.table_dataset(rows, columns, attrs={"seed": "1"})
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    del ds
    per_sample = peak / n
    assert per_sample < M.CLIENT_BYTES_PER_SAMPLE, per_sample
    print(f"measured client memory per sample: {per_sample:.0f} B (estimate {M.CLIENT_BYTES_PER_SAMPLE} B)")


def test_sweep_torque_zero_with_mbsim_is_refused_as_help_says(tmp_path, capsys, monkeypatch):
    _no_cluster(monkeypatch)
    assert main(["sweep", "--rpm", "360", "--torque", "0", "--solvers", "mbsim", "--out", str(tmp_path / "s")]) == 2
    _one_line(capsys, "--torque", "'0'", "> 0", "with mbsim")


def test_ltca_refuses_an_empty_list_item(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["ltca", "--torque", "1100,,550"])
    assert exc.value.code == 2
    assert "has an empty item" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------------------------
# Repro 3: big seeds, lossless; a failing write leaves the other study whole
# ---------------------------------------------------------------------------------------------------------------

def _synthetic(design, seed, n=4):
    varies = M.parse_vary([V], design)
    values = M.draw(varies, n, seed)
    cols = [c for c, _ in M.statistic_columns(design, BEARINGS)]
    rng = np.random.default_rng(seed)

    def res(j):
        return M.SampleResult(index=j, stats={c: 1.0 + float(x) for c, x in zip(cols, rng.random(len(cols)),
                                                                              strict=True)},
                              from_cache=False, solver_wall_time_s=1.0, bearings=list(BEARINGS))

    columns, rows = M.study_table(design, varies, values, [res(j) for j in range(n)], bearings=BEARINGS)
    pct = M.percentiles(rows, [c for c, _ in columns if c != "sample"])
    doc = {"design": design.name, "seed": seed, "vary": [{"field": varies[0].field.name}], "percentiles": pct}
    return dict(rows=rows, columns=columns, doc=doc, varies=varies, nominal=rows[0], bearings=BEARINGS)


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
            and not p.name.startswith(".")}


@pytest.mark.parametrize("seed", [2**31, 2**63, 2**64 + 12345, 10**30])
def test_any_seed_numpy_takes_is_stored_losslessly(design, tmp_path, seed):
    import xarray as xr

    np.random.default_rng(seed)  # numpy takes it
    M.write_outputs(tmp_path / "mc", **_synthetic(design, seed))
    with xr.open_dataset(tmp_path / "mc" / "montecarlo.nc", engine="scipy") as ds:
        assert int(ds.attrs["seed"]) == seed
    assert json.loads((tmp_path / "mc" / "montecarlo.json").read_text())["seed"] == seed


def test_each_failing_write_leaves_the_previous_study_whole(design, tmp_path, monkeypatch):
    from reducer.io import OutputDir

    root = tmp_path / "mc"
    M.write_outputs(root, **_synthetic(design, 1))
    before = _files(root)
    real = OutputDir.atomic
    names = M.output_names()
    for k in range(len(names)):
        calls = []

        def atomic(self, rel, _real=real, _calls=calls, _k=k):
            _calls.append(rel)
            if len(_calls) == _k + 1:
                raise ValueError("could not safely cast array from int64 to int32 (injected)")
            return _real(self, rel)

        monkeypatch.setattr(OutputDir, "atomic", atomic)
        with pytest.raises(ValueError, match="injected"):
            M.write_outputs(root, **_synthetic(design, 2**31))
        monkeypatch.setattr(OutputDir, "atomic", real)
        assert calls[-1] == sorted(names, key=names.index)[k] or len(calls) == k + 1
        assert _files(root) == before, f"write {k + 1} ({calls[-1]}) failed and the folder changed"
        assert not (root / STAGING).exists()
    M.write_outputs(root, **_synthetic(design, 2**31))
    assert json.loads((root / "montecarlo.json").read_text())["seed"] == 2**31
    assert _files(root).keys() == before.keys() and _files(root) != before


# ---------------------------------------------------------------------------------------------------------------
# Repro 5 (streaming, resume): the journal
# ---------------------------------------------------------------------------------------------------------------

def test_the_journal_keeps_finished_runs_and_skips_a_torn_line(tmp_path):
    from reducer.io import OutputDir

    with OutputDir(tmp_path / "o", command="montecarlo") as out:
        j = M.Journal.open(out, "k1")
        for i in (-1, 0, 1):
            j.append(M.SampleResult(index=i, stats={"a": 0.1 * i + 1 / 3, "b": math.pi}, from_cache=False,
                                    solver_wall_time_s=float("nan"), bearings=["output"]))
        j.close()
        with open(j.path, "ab") as fh:
            fh.write(b'{"index": 2, "stats": {"a"')  # a kill during the write
        again = M.Journal.open(out, "k1").done()
        assert sorted(again) == [-1, 0, 1] and again[1].stats == {"a": 0.1 + 1 / 3, "b": math.pi}  # lossless
        M.Journal.open(out, "k2")  # another study in this folder: the stale journal of k1 is ours and goes
        assert not j.path.exists()


# ---------------------------------------------------------------------------------------------------------------
# Repros 6, 7: Dask faults on a loopback cluster
# ---------------------------------------------------------------------------------------------------------------

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path):
    """(address, scheduler process, worker process): one worker without a nanny, as in the issue's repro."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": tmp_path}
    sched = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                             **quiet)
    worker = subprocess.Popen([DASK, "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
                               "--no-dashboard"], **quiet)
    try:
        from distributed import Client

        with Client(address, timeout=30, set_as_default=False) as c:
            c.wait_for_workers(1, timeout=60)
        yield address, sched, worker
    finally:
        for p in (worker, sched):
            p.kill()
            p.wait(timeout=20)


def _kill_when_running(address, proc, *, ready=None):
    """Kill ``proc`` (SIGKILL) once the scheduler runs a task and ``ready()`` (default: at once)."""
    from distributed import Client

    def watch():
        with Client(address, timeout=30, set_as_default=False) as c:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                busy = c.run_on_scheduler(lambda dask_scheduler: sum(len(ws.processing) for ws in
                                                                     dask_scheduler.workers.values()))
                if busy and (ready is None or ready()):
                    break
                time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)

    t = threading.Thread(target=watch, daemon=True)
    t.start()
    return t


@pytest.mark.parametrize("victim", ["worker", "scheduler"])
def test_gather_ends_in_seconds_when_the_worker_or_the_scheduler_dies(cluster, victim, monkeypatch):
    from distributed import Client

    address, sched, worker = cluster
    monkeypatch.setattr(D, "NO_WORKER_TIMEOUT_S", 2.0)
    with D.open_client(D.ClusterSpec(scheduler=address)) as client:
        futures = [client.submit(time.sleep, 30, pure=False) for _ in range(3)]
        _kill_when_running(address, worker if victim == "worker" else sched)
        t0 = time.monotonic()
        with pytest.raises(D.StudyStalled) as err:
            D.gather(client, futures)
        waited = time.monotonic() - t0
    msg = str(err.value)
    assert "\n" not in msg
    if victim == "worker":
        assert f"no Dask worker for 2 s on scheduler {address}" in msg
    else:
        assert f"the Dask scheduler {address} is gone" in msg and "worker" not in msg.split("gone")[0]
    assert waited < 20, waited  # not the 30 s tasks, not the client's reconnect timeout
    del Client


@pytest.mark.parametrize("victim", ["worker", "scheduler"])
def test_montecarlo_on_a_dead_worker_or_scheduler_ends_with_one_line_keeping_samples(cluster, victim, tmp_path,
                                                                                    capsys, monkeypatch):
    address, sched, worker = cluster
    monkeypatch.setattr(D, "NO_WORKER_TIMEOUT_S", 3.0)
    out = tmp_path / "mc"

    def two_kept():
        return sum(len(f.read_bytes().splitlines()) for f in (out / "resume").glob("*.jsonl")) >= 2

    _kill_when_running(address, worker if victim == "worker" else sched, ready=two_kept)
    code = main(["montecarlo", "--samples", "8", "--seed", "1", "--vary", V, "--no-cache", "--scheduler", address,
                 "--out", str(out)])
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("threering montecarlo:")]
    assert code == 2 and "Traceback" not in err and "CommClosedError" not in err, err
    cause = "no Dask worker for 3 s" if victim == "worker" else "the Dask scheduler"
    assert cause in lines[-1] and "run(s) kept in" in lines[-1] and "rerun the same command to resume" in lines[-1]
    kept = int(lines[-1].split(" run(s) kept")[0].rsplit(";", 1)[1].split()[0])
    journal = list((out / "resume").glob("montecarlo-*.jsonl"))
    assert kept >= 2 and len(journal) == 1 and len(journal[0].read_text().splitlines()) == kept
    assert not (out / "montecarlo.csv").exists()


# ---------------------------------------------------------------------------------------------------------------
# A stopped study resumes from its finished samples (local cluster)
# ---------------------------------------------------------------------------------------------------------------

def test_a_stopped_study_resumes_and_gives_the_fresh_table(tmp_path, capsys, monkeypatch):
    argv = ["montecarlo", "--samples", "3", "--seed", "5", "--vary", V, "--no-cache", "--workers", "1", "--json"]
    real = M.Journal.append
    count = []

    def append(self, result):
        real(self, result)
        count.append(result.index)
        if len(count) == 2:
            raise D.Interrupted(signal.SIGTERM)  # as a SIGTERM after two finished runs

    monkeypatch.setattr(M.Journal, "append", append)
    out = tmp_path / "resumed"
    assert main([*argv, "--out", str(out)]) == 143
    assert "2 of 4 run(s) kept in" in capsys.readouterr().err
    monkeypatch.setattr(M.Journal, "append", real)
    assert main([*argv, "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["runs_resumed"] == 2 and not (out / "resume").exists()
    assert main([*argv, "--out", str(tmp_path / "fresh")]) == 0
    capsys.readouterr()
    assert (out / "montecarlo.csv").read_text() == (tmp_path / "fresh" / "montecarlo.csv").read_text()


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_sample_with_a_non_finite_statistic_fails_naming_it(design, monkeypatch, bad):
    """The Monte Carlo side of the shared finite check: a NaN would have dropped out of the percentiles."""
    import xarray as xr

    from reducer.errors import SolverError

    monkeypatch.setattr(M, "sample_statistics", lambda ds, d, settle_s: {"load_sharing_max": 1.01,
                                                                          "mesh_band_amplitude_max_N": bad})
    task = M.SampleTask(index=3, design=design, case_name="vp360", case=design.case("vp360"),
                        runs=(("lumped", ()),), settle_s=0.02)
    with pytest.raises(SolverError, match=r"sample 3: statistic mesh_band_amplitude_max_N = (nan|inf) is not a "
                       "finite number"):
        M.run_sample(task, cached={"lumped": xr.Dataset()})
