"""The built wheel works on its own: installed into a fresh virtual environment, run from a folder outside the
checkout, it finds its designs, models and goldens as package data and writes its caches to the user cache folder,
never into site-packages."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


def _run(args, cwd, env=None, timeout=420):
    out = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{' '.join(map(str, args))} exited {out.returncode}:\n{out.stdout}\n{out.stderr}"
    return out.stdout


def test_the_wheel_runs_from_outside_the_checkout(tmp_path):
    wheels = tmp_path / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels),
          str(REPO)], cwd=tmp_path)
    (wheel,) = wheels.glob("threering-*.whl")
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    _run([py, "-m", "pip", "install", "--quiet", str(wheel)], cwd=tmp_path, timeout=600)
    work = tmp_path / "elsewhere"
    work.mkdir()
    cache = tmp_path / "cache"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR", "VIRTUAL_ENV")}
    env["THREERING_CACHE_DIR"] = str(cache)
    exe = env_dir / "bin" / "threering"
    design = json.loads(_run([exe, "design", "--json"], cwd=work, env=env))
    assert design["design"] == "aerospace_three_ring"  # the shipped default, found as package data
    assert Path(design["path"]).parent.name == "designs" and REPO not in Path(design["path"]).parents
    ltca = json.loads(_run([exe, "ltca", "--json"], cwd=work, env=env))
    assert 1 <= ltca["pairs_in_contact_min"] <= ltca["pairs_in_contact_max"]
    # the FE pair law's committed tables are package data, read without the FE (the wheel's own dependencies)
    shapes = _run([py, "-c", "from reducer.design import load_design, shipped_designs\n"
                   "from reducer.fe_law_tables import packaged_fe_pair_law\n"
                   "for p in shipped_designs(): print(packaged_fe_pair_law(load_design(p)).approach.shape)"],
                  cwd=work, env=env)
    assert len(shapes.split()) >= 4
    _run([exe, "vp", "--duration", "0.05", "--no-figures", "--out", "vp"], cwd=work, env=env)
    assert any((work / "vp").iterdir())
    site = Path(_run([py, "-c", "import reducer, pathlib; print(pathlib.Path(reducer.__file__).parent.parent)"],
                     cwd=work, env=env).strip())
    assert site != REPO and REPO not in site.parents, "the run imported the checkout, not the wheel"
    assert list(cache.rglob("*.nbi")), "no numba cache in the user cache folder"
    assert not list(site.rglob("*.nbi")), "numba caches written into site-packages"
