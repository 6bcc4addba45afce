"""The run cache's key: it follows the design's numbers, the case, the solver and its options."""

from __future__ import annotations

import dataclasses

import pytest

from studies.cache import cache_key


def test_a_changed_design_misses_the_cache(design):
    case = design.case("vp360")
    other = dataclasses.replace(design, mesh=dataclasses.replace(design.mesh, backlash_m=1e-6))
    assert cache_key(design, case, "lumped", {}) != cache_key(other, case, "lumped", {})
    assert cache_key(design, case, "lumped", {}) != cache_key(design, case.with_changes(duration_s=0.2), "lumped", {})
    assert cache_key(design, case, "lumped", {}) != cache_key(design, case, "mbsim", {})


def test_the_lumped_variant_is_part_of_the_cache_key(design):
    from comparison.solvers import lumped_options

    case = design.case("vp360")
    free, held = lumped_options("free"), lumped_options("prescribed")
    assert free == {"support_crank": "free"}
    assert cache_key(design, case, "lumped", free) != cache_key(design, case, "lumped", held)
    assert cache_key(design, case, "lumped", free) == cache_key(design, case, "lumped", dict(free))


def test_the_mujoco_code_version_covers_the_packaged_model_files(design, tmp_path, monkeypatch):
    """The mbsim code version includes the design's generated model files wherever the install keeps them (a
    wheel has them under mbsim/mjcf/, not models/mjcf/): changing a calibration there changes the digest, and
    the digest is over relative names, so a copy of the same files at another path gives the same one."""
    from studies import cache as run_cache

    def copy_to(root):
        (root / design.name).mkdir(parents=True)
        (root / design.name / "calibration_planar.json").write_text('{"k": 1}\n')
        return root

    a = copy_to(tmp_path / "a")
    monkeypatch.setattr(run_cache, "_mjcf_root", lambda: a)
    first = run_cache.code_hash("mbsim", design)
    b = copy_to(tmp_path / "b")
    monkeypatch.setattr(run_cache, "_mjcf_root", lambda: b)
    assert run_cache.code_hash("mbsim", design) == first
    (b / design.name / "calibration_planar.json").write_text('{"k": 22}\n')  # another size: the memo sees it
    assert run_cache.code_hash("mbsim", design) != first


@pytest.mark.parametrize("solver", ["lumped", "mbsim"])
def test_the_code_version_covers_the_fe_pair_law_tables(design, solver, tmp_path, monkeypatch):
    """Both solvers read reducer's committed FE pair-law tables (compliance_model "fe"): a rewritten table changes
    their code version (a cached result made with the old table is not reused); the same tables at another path
    give the same digest."""
    from studies import cache as run_cache

    def copy_to(root):
        root.mkdir(parents=True)
        (root / "index.json").write_text('{"tables": {}}\n')
        (root / "pairlaw-0123.npz").write_bytes(b"table one")
        return root

    monkeypatch.setattr(run_cache, "_fe_tables_root", lambda: copy_to(tmp_path / "a"))
    first = run_cache.code_hash(solver, design)
    b = copy_to(tmp_path / "b")
    monkeypatch.setattr(run_cache, "_fe_tables_root", lambda: b)
    assert run_cache.code_hash(solver, design) == first
    (b / "pairlaw-0123.npz").write_bytes(b"table two, longer")
    assert run_cache.code_hash(solver, design) != first
