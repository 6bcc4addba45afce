"""The Dask layer on a real cluster: a scheduler and two workers started here as ``dask scheduler`` / ``dask worker``
processes on 127.0.0.1 (free ports); sweep and Monte Carlo through ``--scheduler`` give the tables of the default
local cluster; the same seed gives the same table with one and two workers; a failing sample stops the study;
SIGTERM / Ctrl-C leave no process behind."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

from cli.main import main
from studies import distributed as D
from studies import montecarlo as M

DASK = str(Path(sys.executable).with_name("dask"))
VARY = ["--vary", "planetary_bearing.radial_clearance=uniform(0 um, 8 um)",
        "--vary", "mesh.transmission_error_phases[1]=normal(0, 2 deg)"]
MC = ["montecarlo", "--samples", "3", "--seed", "11", *VARY]
SWEEP = ["sweep", "--rpm", "360", "--torque", "550,1100", "--solvers", "lumped"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """tcp://127.0.0.1:PORT of a scheduler with two one-thread workers, all stopped at the end."""
    cwd = tmp_path_factory.mktemp("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": cwd}
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              **quiet)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([DASK, "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                                           "--nworkers", "1", "--no-dashboard"], **quiet))
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_options_and_the_environment_variable():
    assert D.resolve(None, None, environ={}) == D.ClusterSpec(workers=None, scheduler=None)
    assert D.resolve(None, None, environ={D.ENV_SCHEDULER: "127.0.0.1:8786"}).scheduler == "tcp://127.0.0.1:8786"
    assert D.resolve(2, None, environ={D.ENV_SCHEDULER: "127.0.0.1:8786"}) == D.ClusterSpec(workers=2)  # --workers
    assert D.resolve(None, "tcp://10.1.2.3:8786", environ={}).scheduler == "tcp://10.1.2.3:8786"
    for bad in ("nowhere", "host:99999", "http://x:1"):
        with pytest.raises(D.DesignError, match="--scheduler"):
            D.resolve(None, bad, environ={})
    with pytest.raises(D.DesignError, match=D.ENV_SCHEDULER):
        D.resolve(None, None, environ={D.ENV_SCHEDULER: "nowhere"})


def test_sweep_through_the_scheduler_equals_the_local_cluster(scheduler, tmp_path):
    assert main([*SWEEP, "--scheduler", scheduler, "--out", str(tmp_path / "remote")]) == 0
    assert main([*SWEEP, "--out", str(tmp_path / "local")]) == 0
    remote = (tmp_path / "remote" / "sweep.csv").read_text()
    assert remote == (tmp_path / "local" / "sweep.csv").read_text()
    assert len(list((tmp_path / "remote" / "cache").glob("lumped-*.nc"))) == 2  # written by the client


def test_montecarlo_through_the_scheduler_and_with_one_and_two_workers(scheduler, tmp_path, monkeypatch, capsys):
    """One table: on the external scheduler (named by $THREERING_SCHEDULER), on local clusters of 1 and 2."""
    monkeypatch.setenv(D.ENV_SCHEDULER, scheduler)
    assert main([*MC, "--no-cache", "--out", str(tmp_path / "remote"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["scheduler"] == scheduler and summary["workers"] == 2
    monkeypatch.delenv(D.ENV_SCHEDULER)
    tables = {}
    for workers in ("1", "2"):
        out = tmp_path / f"local{workers}"
        assert main([*MC, "--no-cache", "--workers", workers, "--out", str(out), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["workers"] == int(workers)
        tables[workers] = (out / "montecarlo.csv").read_text()
    assert tables["1"] == tables["2"] == (tmp_path / "remote" / "montecarlo.csv").read_text()
    pct = [(tmp_path / d / "percentiles.csv").read_text() for d in ("remote", "local1")]
    assert pct[0] == pct[1]


def test_a_failing_sample_stops_the_study_with_exit_2_naming_it(scheduler, tmp_path, capsys, design):
    """--duration 0.4 s: a sample whose ramp is lengthened past 0.213 s keeps less than a crank revolution
    (0.167 s at 360 r/min) after ramp + settle, and its statistics refuse it; the nominal ramp (0.1 s) passes."""
    vary = ["--vary", "cases.vp360.ramp_time=uniform(0 s, 0.2 s)"]
    argv = ["montecarlo", "--samples", "6", "--seed", "3", *vary, "--duration", "0.4", "--scheduler", scheduler]
    ramps = M.draw(M.parse_vary([vary[1]], design), 6, 3)[0]
    failing = {j for j, r in enumerate(ramps) if 0.4 - r - 0.02 < 1 / 6}
    assert failing and len(failing) < 6  # the seed draws both kinds
    out = tmp_path / "failing"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    m = re.search(r"threering montecarlo: error: sample (\d+): the steady window .* holds no whole crank", err)
    assert m and int(m.group(1)) in failing, err
    assert not (out / "montecarlo.csv").exists() and not (out / "montecarlo.json").exists()
    assert not (out / "montecarlo.nc").exists() and not list(out.glob("*.png"))


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys):
    port = _free_port()  # nobody listens there
    D.CONNECT_TIMEOUT_S, old = 2.0, D.CONNECT_TIMEOUT_S
    try:
        assert main([*MC, "--scheduler", f"127.0.0.1:{port}", "--out", str(tmp_path / "x")]) == 2
    finally:
        D.CONNECT_TIMEOUT_S = old
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("threering montecarlo: error: --scheduler: cannot connect to"), err


@pytest.mark.parametrize(("sig", "code", "name"), [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "SIGINT")])
def test_an_interrupt_cancels_closes_the_cluster_and_leaves_no_process(sig, code, name, tmp_path):
    """The signal goes to the whole process group, as Ctrl-C in a terminal does: the command (its own session
    here) exits 130/143 with its one line and no worker traceback, and no worker, nanny or resource-tracker
    process of it is left."""
    out = tmp_path / "stopped"
    argv = [sys.executable, "-m", "cli", "montecarlo", "--samples", "200", "--seed", "1", *VARY,
            "--workers", "2", "--no-cache", "--out", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    chunks: list[str] = []
    reader = threading.Thread(target=lambda: chunks.extend(iter(lambda: proc.stderr.read(64), "")), daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:  # until samples are done: the tasks are running
        if re.search(r"\|\s*[1-9]\d*/201 ", "".join(chunks)):
            break
        time.sleep(0.2)
    children = psutil.Process(proc.pid).children(recursive=True)
    assert len(children) >= 2 and proc.poll() is None, "".join(chunks)
    os.killpg(proc.pid, sig)
    proc.wait(timeout=60)
    reader.join(timeout=10)
    err = "".join(chunks)
    assert proc.returncode == code, err
    said = re.findall(r"threering montecarlo: .*", err)  # (a line may follow a progress bar's last refresh)
    assert len(said) == 2 and said[0].startswith("threering montecarlo: 200 sample(s)"), err
    assert said[1].startswith(f"threering montecarlo: interrupted by {name}: tasks cancelled, cluster closed; ")
    assert said[1].endswith("rerun the same command to resume (no table written)"), said[1]
    assert " of 201 run(s) kept in " in said[1]
    assert "Traceback" not in err and "Error" not in err, err  # no worker noise
    _, alive = psutil.wait_procs(children, timeout=15)
    assert not alive, [(p.pid, p.cmdline()) for p in alive]
    assert not (out / "montecarlo.csv").exists()
