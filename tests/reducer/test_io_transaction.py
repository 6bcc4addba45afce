"""Issue 24, repros 3-4: a result of several files is whole or not at all (:meth:`reducer.io.OutputDir.transaction`).

Each test writes a complete first result, then a second one whose k-th file write (or k-th move into place) fails,
for every k, and checks that the folder holds the first result byte for byte (and the user's own file), with no
staging folder left; a commit cut by a killed process is finished by the next command on the folder."""

from __future__ import annotations

import json
import os

import pytest

from reducer import io as rio
from reducer.io import MANIFEST, STAGING, OutputDir

NAMES = ("a.txt", "b.txt", "figures/c.png", "csv/d.csv")


def _snapshot(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != MANIFEST}


def _write(root, tag, *, fail_at=None):
    with OutputDir(root, command="t") as out, out.transaction():
        for k, name in enumerate(NAMES):
            if k == fail_at:
                raise OSError(28, "No space left on device (injected)")
            out.write_text(name, f"{tag} {name}\n")


@pytest.fixture
def first(tmp_path):
    root = tmp_path / "out"
    root.mkdir()
    (root / "thesis.tex").write_text("mine\n")
    _write(root, "run1")
    return root


@pytest.mark.parametrize("k", range(len(NAMES)))
def test_a_failed_write_of_any_file_leaves_the_previous_result(first, k):
    before = _snapshot(first)
    with pytest.raises(OSError, match="injected"):
        _write(first, "run2", fail_at=k)
    assert _snapshot(first) == before and not (first / STAGING).exists()
    _write(first, "run2")  # and the folder is still usable: the next run replaces the whole result
    assert _snapshot(first) == {**{n: f"run2 {n}\n".encode() for n in NAMES}, "thesis.tex": b"mine\n"}


@pytest.mark.parametrize("k", range(len(NAMES)))
def test_a_failed_move_into_place_puts_back_what_was_moved(first, k, monkeypatch):
    before = _snapshot(first)
    real = os.replace
    calls = []

    def replace(src, dst, *a, **kw):
        if STAGING in str(src) and ".old" not in str(src) and not str(src).endswith(".part.txt") \
                and ".part" not in os.path.basename(str(src)):
            calls.append(dst)
            if len(calls) == k + 1:
                raise OSError(13, "Permission denied (injected)")
        return real(src, dst, *a, **kw)

    monkeypatch.setattr(rio.os, "replace", replace)
    with pytest.raises(OSError, match="injected"):
        _write(first, "run2")
    monkeypatch.setattr(rio.os, "replace", real)
    assert _snapshot(first) == before and not (first / STAGING).exists()
    # the record still knows every file as its own: the next run may replace them
    _write(first, "run3")
    assert _snapshot(first)["a.txt"] == b"run3 a.txt\n"


def test_a_new_result_never_leaves_an_old_one_s_files_beside_it_when_it_fails(tmp_path):
    root = tmp_path / "fresh"
    with pytest.raises(OSError, match="injected"):
        _write(root, "run1", fail_at=2)
    assert not root.exists() or _snapshot(root) == {}


def test_a_commit_cut_by_a_killed_process_is_finished_by_the_next_command(first):
    # what a kill -9 between two moves leaves: the record's commit entry, the staged files not yet moved
    staging = first / STAGING
    (staging / "figures").mkdir(parents=True)
    new = {n: f"run2 {n}\n".encode() for n in NAMES}
    digests = {}
    for n in NAMES[1:]:  # a.txt was moved already
        (staging / n).parent.mkdir(parents=True, exist_ok=True)
        (staging / n).write_bytes(new[n])
        digests[n] = rio.file_digest(staging / n)
    (first / "a.txt").write_bytes(new["a.txt"])
    digests["a.txt"] = rio.file_digest(first / "a.txt")
    rec = json.loads((first / MANIFEST).read_text())
    rec["staging"], rec["commit"] = STAGING, digests
    for n in NAMES:
        rec["files"][n]["sha256"].append(digests[n])
    (first / MANIFEST).write_text(json.dumps(rec))
    with OutputDir(first, command="t"):
        pass
    assert _snapshot(first) == {**new, "thesis.tex": b"mine\n"} and not staging.exists()
    rec = json.loads((first / MANIFEST).read_text())
    assert "commit" not in rec and "staging" not in rec


def test_a_staging_folder_the_record_does_not_own_is_refused_not_deleted(first):
    (first / STAGING).mkdir()
    (first / STAGING / "x").write_text("someone's\n")
    with pytest.raises(OSError, match="was not made by threering"):
        _write(first, "run2")
    assert (first / STAGING / "x").read_text() == "someone's\n"


def test_stale_files_are_pruned_only_after_the_commit(first):
    with OutputDir(first, command="t") as out, out.transaction():
        out.write_text("a.txt", "run2\n")
        assert out.prune() == []  # deferred
        assert (first / "b.txt").exists()
    assert not (first / "b.txt").exists() and (first / "thesis.tex").exists()
