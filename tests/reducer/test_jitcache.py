"""numba's caches of the suite are keyed on every compiled source (reducer/jitcache.py): a callee's change in
another file recompiles the caller, where numba's own stamp (the caller's file only) kept the stale machine code."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

from reducer import jitcache

CALLEE = "from numba.extending import register_jitable\n\n\n@register_jitable\ndef f(x):\n    return x + {value}\n"
CALLER = textwrap.dedent("""\
    import numba

    from reducer import jitcache

    jitcache.install()

    from pkg.callee import f  # noqa: E402


    @numba.njit(cache=True)
    def g(x):
        return f(x)
    """)
RUN = textwrap.dedent("""\
    import sys
    from pathlib import Path

    from reducer import jitcache

    root = Path(sys.argv[1])
    sys.path.insert(0, str(root))
    if sys.argv[2] == "suite":
        jitcache.ROOT, jitcache.PACKAGES = root, ("pkg",)
    else:  # numba's own locators only
        jitcache.install = lambda: None
    from pkg.caller import g

    print(g(1.0))
    """)


def _tree(root: Path, value: float) -> None:
    (root / "pkg").mkdir(parents=True, exist_ok=True)
    (root / "pkg" / "__init__.py").write_text("")
    (root / "pkg" / "callee.py").write_text(CALLEE.format(value=value))
    (root / "pkg" / "caller.py").write_text(CALLER)


def _g_of_one(root: Path, mode: str) -> float:
    """g(1.0) in a fresh process; the suite's caches in ``root / "cache"`` (THREERING_CACHE_DIR)."""
    script = root / "run.py"
    script.write_text(RUN)
    repo = Path(jitcache.__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, str(script), str(root), mode], capture_output=True, text=True, check=True,
                         cwd=repo, env={"PYTHONPATH": str(repo), "PATH": "/usr/bin:/bin",
                                        # no bytecode cache: a source rewritten within the same second at the same
                                        # size would otherwise be imported from its stale .pyc
                                        "PYTHONDONTWRITEBYTECODE": "1", "THREERING_CACHE_DIR": str(root / "cache")})
    return float(out.stdout.strip())


def test_a_callee_change_in_another_file_recompiles_the_cached_caller(tmp_path):
    """Two processes, the callee's file changed between them (10 -> 200, another size too, so that Python itself
    never takes the old source's bytecode): with the suite's locators the second process gives the new value;
    with numba's own (the control) it keeps the stale cached code."""
    for mode, second in (("suite", 201.0), ("numba", 11.0)):
        root = tmp_path / mode
        _tree(root, 10.0)
        assert _g_of_one(root, mode) == 11.0
        _tree(root, 200.0)
        assert _g_of_one(root, mode) == second, mode


def test_the_digest_covers_the_files_that_use_numba(tmp_path):
    """A change to a file that mentions numba changes the digest; a change to one that does not, does not."""
    _tree(tmp_path, 10.0)
    (tmp_path / "pkg" / "plain.py").write_text("X = 1\n")
    before = jitcache.sources_digest(tmp_path, ("pkg",))
    (tmp_path / "pkg" / "plain.py").write_text("X = 2\n")
    assert jitcache.sources_digest(tmp_path, ("pkg",)) == before
    _tree(tmp_path, 30.0)
    assert jitcache.sources_digest(tmp_path, ("pkg",)) != before


def test_the_suites_cached_functions_use_the_suites_stamp():
    """The compiled functions the runs cache (one per package) are located by the suite's locators, whose stamp
    carries the digest of the suite's compiled sources."""
    from lumped import solve
    from mbsim import measures
    from reducer import ltca

    for fn in (measures.measure_row, ltca._cycle, solve.rhs_compiled):
        locator = fn._cache._impl._locator
        assert isinstance(locator, (jitcache.SuiteUserCacheLocator, jitcache.SuiteUserProvidedCacheLocator))
        assert locator.get_source_stamp()[1] == jitcache.compiled_sources_digest()
        assert not Path(locator.get_cache_path()).is_relative_to(Path(solve.__file__).resolve().parent.parent), (
            "a cache beside the sources")


def test_the_caches_go_to_the_user_cache_folder(tmp_path):
    """Without NUMBA_CACHE_DIR the suite's caches are written under THREERING_CACHE_DIR (the user cache folder's
    override), not beside the sources: the first process writes index files there, the second reuses them."""
    _tree(tmp_path, 10.0)
    assert _g_of_one(tmp_path, "suite") == 11.0
    written = sorted((tmp_path / "cache" / "numba").rglob("*.nbi"))
    assert written, "no numba index in the user cache folder"
    assert not list((tmp_path / "pkg").rglob("*.nbi"))


KINDS = "from typing import NamedTuple\n\n\nclass Kind(NamedTuple):\n    a: float\n"
CALLER_KIND = textwrap.dedent("""\
    import numba

    from reducer import jitcache

    jitcache.install()


    @numba.njit(cache=True)
    def g(x):
        return x[0] + 1.0
    """)
RUN_KIND = textwrap.dedent("""\
    import sys
    from pathlib import Path

    from reducer import jitcache

    root = Path(sys.argv[1])
    sys.path.insert(0, str(root))
    jitcache.ROOT, jitcache.PACKAGES = root, ("pkg",)
    from pkg.caller import g

    if sys.argv[2] == "kind":
        from pkg.kinds import Kind

        print(g(Kind(1.0)))
    else:  # a plain tuple: another signature, whose lookup reads the index first
        print(g((1.0,)))
    """)


def test_an_index_naming_a_module_that_is_gone_does_not_break_a_checkout_without_it(tmp_path):
    """A cached function called with a type of a module (process 1), then that module deleted and a numba source
    changed, as a checkout of an earlier commit does (process 2): the second process compiles afresh. Before the
    version folders numba unpickled the old index's signatures before comparing its stamp and raised
    ModuleNotFoundError (seen on the rolled-mesh experiment's branch, 2026-12-21)."""
    repo = Path(jitcache.__file__).resolve().parent.parent
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "kinds.py").write_text(KINDS)
    (tmp_path / "pkg" / "caller.py").write_text(CALLER_KIND)
    script = tmp_path / "run.py"
    script.write_text(RUN_KIND)
    env = {"PYTHONPATH": str(repo), "PATH": "/usr/bin:/bin", "PYTHONDONTWRITEBYTECODE": "1",
           "THREERING_CACHE_DIR": str(tmp_path / "cache")}

    def run(mode):
        return subprocess.run([sys.executable, str(script), str(tmp_path), mode], capture_output=True, text=True,
                              cwd=repo, env=env)

    first = run("kind")
    assert first.returncode == 0, first.stderr
    assert float(first.stdout) == 2.0
    (tmp_path / "pkg" / "kinds.py").unlink()
    (tmp_path / "pkg" / "caller.py").write_text(CALLER_KIND + "\n# another version\n# numba\n")
    second = run("float")
    assert second.returncode == 0, second.stderr[-2000:]
    assert float(second.stdout) == 2.0
    assert len(list((tmp_path / "cache" / "numba").glob("src-*"))) == 2


def test_pruning_keeps_the_versions_used_last_and_the_recent_ones(tmp_path):
    """Of ten version folders, the current one, the newest keep - 1 others and any used within the recent window
    stay; only src-* folders are touched."""
    import os

    now = 1_000_000.0
    for k in range(10):
        d = tmp_path / f"src-{k:016x}"
        d.mkdir()
        os.utime(d, (now - 1e5 * (k + 1), now - 1e5 * (k + 1)))
    recent = tmp_path / "src-recent0000000"
    recent.mkdir()
    os.utime(recent, (now - 10.0, now - 10.0))
    legacy = tmp_path / "contacts_0123"
    legacy.mkdir()
    os.utime(legacy, (now - 1e7, now - 1e7))
    gone = jitcache.prune_versions(tmp_path, keep=4, recent_s=3600.0, now=now)
    left = sorted(d.name for d in tmp_path.iterdir())
    # the recent one plus the two newest of the old ones make keep - 1 = 3 others; the other eight old ones go
    assert sorted(d.name for d in gone) == [f"src-{k:016x}" for k in range(2, 10)]
    assert left == sorted(["contacts_0123", "src-recent0000000", "src-0000000000000000", "src-0000000000000001"])
