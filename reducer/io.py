"""Safe file output and checked file input: the one place where the suite's names become paths.

What this module guarantees (docs/reliability.md says it for users):

- **Safe names.** :func:`safe_name` admits only ``[A-Za-z0-9_.-]``, no leading dot, at most 100 characters, so a
  name read from a file (a design's ``name``, a case name) can never walk out of its folder; :func:`safe_join`
  joins such names under a root and refuses any result that resolves outside it (a planted symlink included).
- **Atomic, safely named temporary files.** :func:`atomic_path` writes through a temporary file created with
  O_EXCL under an unpredictable name in the target folder (``tempfile.mkstemp``), gives it the mode the user's
  umask asks for (0644 under the usual umask, not mkstemp's 0600) and moves it onto the target in one step.
  A failed or interrupted write leaves the target as it was; the partial file is removed (also by
  :func:`remove_partial_files`, which the CLI calls when a signal ends a command).
- **Owned output folders.** :class:`OutputDir` is the ``--out`` of a command: it writes only the files the
  command names, records each one with its digest in ``.threering-manifest.json``, refuses to overwrite a file
  it did not write (with a one-line reason), deletes only files it wrote itself, and holds an exclusive lock
  on the folder (``flock`` on the directory) so that two commands cannot write into one folder at once.
- **Checked JSON.** :func:`dumps_checked` embeds a sha256 of the content; :func:`read_json_checked` refuses
  (:class:`CorruptFileError`) a file that is truncated, not UTF-8, not a JSON object, or whose digest does not
  match, so the caller can warn once, discard and recompute.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import logging
import math
import os
import re
import shutil
import signal
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from reducer.errors import CorruptFileError, DesignError, OutputError

log = logging.getLogger(__name__)

# ---------------------------------------------------------------------------------------------------------------
# Safe names and contained paths
# ---------------------------------------------------------------------------------------------------------------

SAFE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}")
SAFE_NAME_RULE = "1-100 characters of A-Z a-z 0-9 _ . -, not starting with a dot"


def safe_name(value: object, field: str) -> str:
    """``value`` when it is a safe file-name component, else DesignError naming ``field``."""
    if not isinstance(value, str) or not SAFE_NAME.fullmatch(value):
        raise DesignError(f"{field}: {value!r} is not allowed; a name that becomes a file or folder name must be "
                          f"{SAFE_NAME_RULE}")
    return value


def is_within(path: str | Path, root: str | Path) -> bool:
    """True when ``path`` resolves (symlinks followed) to ``root`` or below it."""
    real, base = os.path.realpath(path), os.path.realpath(root)
    return real == base or real.startswith(base.rstrip(os.sep) + os.sep)


def safe_join(root: str | Path, *parts: str, field: str = "path") -> Path:
    """``root/part/...`` with every part a :func:`safe_name`, refused when it would resolve outside ``root``."""
    for part in parts:
        for piece in str(part).split("/"):
            safe_name(piece, field)
    path = Path(root).joinpath(*parts)
    if not is_within(path, root):
        raise OutputError(f"{field}: {str(path)!r} resolves outside {str(root)!r}; refused")
    return path


# ---------------------------------------------------------------------------------------------------------------
# Atomic writes with safe temporary files
# ---------------------------------------------------------------------------------------------------------------

_PARTIAL: set[str] = set()  # temporary files being written by this process


def file_mode() -> int:
    """The mode a new regular file gets under the process's umask (0644 under umask 022)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def remove_partial_files() -> None:
    """Remove the temporary files of writes still under way (called when a signal ends the command)."""
    for tmp in list(_PARTIAL):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        _PARTIAL.discard(tmp)


def check_output_file(path: str | Path, option: str) -> Path:
    """Refuse, before any compute, an output file ``path`` that cannot be written (``option`` names it)."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a folder; expected a file name")
    _check_creatable(path.parent, f"{option} {path}")
    return path


def _check_creatable(folder: Path, where: str) -> None:
    """``folder`` exists and is writable, or its nearest existing ancestor is a writable folder."""
    probe = folder
    while not os.path.lexists(probe) and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"{where}: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"{where}: folder {probe} is not writable")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); on success move it onto ``path`` in one step.

    The temporary file is created with O_EXCL under a random name (no link planted beforehand can be followed);
    the final file gets the umask's mode. On an exception (an interrupt included) the temporary file is
    removed and ``path`` is left as it was.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder; cannot write a file there")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem[:60]}.", suffix=f".part{path.suffix}", dir=path.parent)
    _PARTIAL.add(tmp)
    try:
        os.fchmod(fd, file_mode())
        os.close(fd)
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        _PARTIAL.discard(tmp)  # after the unlink: an interrupt between the two still finds it registered


def write_text_atomic(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_npz_atomic(path: str | Path, arrays: dict, meta: dict, *, compressed: bool = False) -> Path:
    """``arrays`` and a JSON ``meta`` record (kept as the uint8 array ``meta``) in one ``.npz`` at ``path``,
    atomically (:func:`atomic_path`); read back with :func:`read_npz_with_meta`."""
    import numpy as np

    data = {k: np.asarray(v) for k, v in arrays.items()}
    data["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        (np.savez_compressed if compressed else np.savez)(fh, **data)
    return Path(path)


def read_npz_with_meta(path: str | Path, what: str) -> tuple[dict, dict]:
    """``(meta, arrays)`` of a file of :func:`write_npz_atomic`, no pickles; an unreadable one is a
    CorruptFileError naming ``what`` and the path (the caller checks that the meta is the one it expects)."""
    import numpy as np

    try:
        with np.load(path, allow_pickle=False) as f:
            meta = json.loads(bytes(f["meta"]).decode())
            arrays = {k: f[k] for k in f.files if k != "meta"}
    except (OSError, ValueError, KeyError, UnicodeDecodeError) as exc:
        raise CorruptFileError(f"{what} {str(path)!r} is unreadable ({type(exc).__name__})") from None
    if not isinstance(meta, dict):
        raise CorruptFileError(f"{what} {str(path)!r} is unreadable (its meta record is not a table)")
    return meta, arrays


def file_digest(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------------------------
# Checked JSON (a digest of the content inside the document)
# ---------------------------------------------------------------------------------------------------------------

DIGEST_KEY = "content_sha256"


def _content_digest(doc: dict) -> str:
    body = {k: v for k, v in doc.items() if k != DIGEST_KEY}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def dumps_checked(doc: dict, *, indent: int = 2) -> str:
    """JSON text of ``doc`` with :data:`DIGEST_KEY` holding a sha256 of the rest (checked on reading)."""
    body = {k: v for k, v in doc.items() if k != DIGEST_KEY}
    return json.dumps({**body, DIGEST_KEY: _content_digest(body)}, indent=indent, sort_keys=True) + "\n"


def read_json(path: str | Path, what: str) -> dict:
    """A JSON object from ``path``; CorruptFileError when unreadable, not UTF-8, not JSON or not an object."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
        doc = json.loads(text)
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise CorruptFileError(f"{what} {str(path)!r} is unreadable ({type(exc).__name__}: "
                               f"{str(exc).splitlines()[0] if str(exc) else 'no detail'})") from None
    if not isinstance(doc, dict):
        raise CorruptFileError(f"{what} {str(path)!r} holds a JSON {type(doc).__name__}, not an object")
    return doc


def read_json_checked(path: str | Path, what: str, *, required: tuple[str, ...] = (),
                      numbers: tuple[str, ...] = ()) -> dict:
    """:func:`read_json` and the content digest of :func:`dumps_checked` verified; the keys ``required``
    present and those in ``numbers`` finite numbers > 0 (CorruptFileError if not)."""
    doc = read_json(path, what)
    if doc.get(DIGEST_KEY) != _content_digest(doc):
        raise CorruptFileError(f"{what} {str(path)!r}: its content does not match its {DIGEST_KEY} (edited, "
                               "truncated or written by another version)")
    for key in (*required, *numbers):
        if key not in doc:
            raise CorruptFileError(f"{what} {str(path)!r}: key {key!r} is missing")
    for key in numbers:
        v = doc[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise CorruptFileError(f"{what} {str(path)!r}: {key} = {v!r} is not a finite number > 0")
    return doc


def read_json_or_none(path: str | Path, what: str, *, numbers: tuple[str, ...] = (), then: str) -> dict | None:
    """:func:`read_json_checked` of an optional file: None when it is missing, or (with one warning saying
    ``then``, what the caller does instead) when it is truncated, edited or not what it should be."""
    if not Path(path).is_file():
        return None
    try:
        return read_json_checked(path, what, numbers=numbers)
    except CorruptFileError as exc:
        logging.getLogger(__name__).warning("%s; %s", exc, then)
        return None


# ---------------------------------------------------------------------------------------------------------------
# Memory estimates
# ---------------------------------------------------------------------------------------------------------------

def check_memory(n_bytes: float, what: str, *, fraction: float = 0.5) -> None:
    """Refuse (DesignError with the estimate) a result that would take more than ``fraction`` of the RAM."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        total = 8 << 30
    if not math.isfinite(n_bytes) or n_bytes > fraction * total:
        raise DesignError(f"{what} would need about {_size(n_bytes)} of memory; this machine has {_size(total)} "
                          f"(at most {fraction:.0%} may be used); shorten the run or lower the rate")


def _size(n: float) -> str:
    if not math.isfinite(n):
        return "an unbounded amount"
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"  # pragma: no cover


# ---------------------------------------------------------------------------------------------------------------
# Owned output folders
# ---------------------------------------------------------------------------------------------------------------

MANIFEST = ".threering-manifest.json"
MANIFEST_FORMAT = "threering-outputs/1"
STAGING = ".threering-staging"  # OutputDir.transaction's staging folder, inside the output folder


def _block_signals() -> set | None:
    """Block SIGINT and SIGTERM in this thread (they stay pending); the previous mask, None where impossible."""
    try:
        return signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    except (AttributeError, OSError, ValueError):  # pragma: no cover - not POSIX
        return None


def _unblock_signals(previous) -> None:
    if previous is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class OutputDir:
    """The output folder of one command: writes only named files, refuses foreign ones, locks the folder.

    ``OutputDir(path, option="--out", command="compare")`` checks the folder (not a regular file, creatable,
    writable) at once, before any compute; use it as a context manager to hold its lock while the command
    runs. :meth:`path` gives the path of an output file (refusing one that exists but was not written by a
    threering command into this folder); :meth:`atomic` / :meth:`write_text` / :meth:`write_bytes` write one
    and record it; :meth:`owned_folder` claims a whole sub-folder (the result cache), whose files the command
    manages itself; :meth:`prune` removes the files this command wrote before but not in this run.
    """

    def __init__(self, root: str | Path, *, option: str = "--out", command: str = ""):
        self.root = Path(root)
        self.option = option
        self.command = command
        self._where = f"{option} {self.root}"
        self._fd: int | None = None
        self._created = False
        self._written: set[str] = set()
        self._commit_record: dict[str, str] | None = None
        self._staging_recorded = False
        self._staged: dict[str, str] | None = None  # within transaction(): rel -> digest of the staged file
        self._prune_on_commit = False
        if self.root.is_symlink() and not self.root.exists():
            raise OutputError(f"{self._where}: is a dangling symbolic link")
        if self.root.exists() and not self.root.is_dir():
            raise OutputError(f"{self._where}: is a file, not a folder; name a folder (it is created if missing)")
        _check_creatable(self.root, self._where)  # the folder (or its nearest existing parent) is writable
        self._files, self._folders = self._read_manifest()

    # -- manifest -------------------------------------------------------------------------------------------
    def _manifest_path(self) -> Path:
        return self.root / MANIFEST

    def _read_manifest(self) -> tuple[dict, dict]:
        path = self._manifest_path()
        if not path.exists():
            return {}, {}
        try:
            doc = read_json(path, "output record")
            if doc.get("format") != MANIFEST_FORMAT:
                raise CorruptFileError(f"output record {str(path)!r}: format {doc.get('format')!r} is not "
                                       f"{MANIFEST_FORMAT!r}")
            files, folders = doc.get("files", {}), doc.get("folders", {})
            if not isinstance(files, dict) or not isinstance(folders, dict):
                raise CorruptFileError(f"output record {str(path)!r}: 'files'/'folders' are not objects")
            commit = doc.get("commit")
            self._commit_record = ({k: v for k, v in commit.items() if isinstance(k, str) and isinstance(v, str)}
                                   if isinstance(commit, dict) else None)
            self._staging_recorded = doc.get("staging") == STAGING
            return ({k: v for k, v in files.items() if isinstance(v, dict)},
                    {k: v for k, v in folders.items() if isinstance(v, dict)})
        except CorruptFileError as exc:
            log.warning("%s; treating every file in %s as not written by threering", exc, self.root)
            return {}, {}

    def _save_manifest(self) -> None:
        doc = {"format": MANIFEST_FORMAT, "note": "files written by threering commands into this folder (do not "
               "edit: a file listed here may be replaced or removed by the command that wrote it)",
               "files": dict(sorted(self._files.items())), "folders": dict(sorted(self._folders.items()))}
        if self._staging_recorded:
            doc["staging"] = STAGING  # the staging folder is this record's own: a later run may remove it
        if self._commit_record is not None:
            doc["commit"] = dict(sorted(self._commit_record.items()))  # staged rel -> its digest, being moved
        write_text_atomic(self._manifest_path(), json.dumps(doc, indent=1) + "\n")

    # -- lock -----------------------------------------------------------------------------------------------
    def __enter__(self) -> OutputDir:
        self.lock()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(failed=exc_type is not None)

    def lock(self) -> None:
        if self._fd is not None:
            return
        if not self.root.exists():
            self.root.mkdir(parents=True)
            self._created = True
        fd = os.open(self.root, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputError(f"{self._where}: another threering command is writing into this folder; wait "
                                  "for it to finish or choose another folder") from None
            raise
        self._fd = fd
        self._files, self._folders = self._read_manifest()  # as the previous holder of the lock left it
        self._recover()

    def __del__(self) -> None:
        if getattr(self, "_fd", None) is not None:
            os.close(self._fd)

    def close(self, *, failed: bool = False) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        if failed and self._created:
            with contextlib.suppress(OSError):
                self.root.rmdir()  # only when still empty: we made it, nothing was written

    # -- writing --------------------------------------------------------------------------------------------
    def _check_rel(self, rel: str) -> str:
        rel = Path(rel).as_posix()
        if Path(rel).is_absolute() or any(not SAFE_NAME.fullmatch(p) for p in rel.split("/")):
            raise OutputError(f"{self._where}: output name {rel!r} is not allowed; each part must be "
                              f"{SAFE_NAME_RULE}")
        return rel

    def owns(self, rel: str) -> bool:
        """True when ``rel`` does not exist or is a regular file this folder's record says a command wrote."""
        rel = self._check_rel(rel)
        path = self.root / rel
        if not os.path.lexists(path):
            return True
        if self._in_owned_folder(rel):
            return path.is_file() and not path.is_symlink()
        entry = self._files.get(rel)
        if entry is None or path.is_symlink() or not path.is_file():
            return False
        return file_digest(path) in entry.get("sha256", [])

    def _in_owned_folder(self, rel: str) -> bool:
        return any(rel.startswith(folder + "/") for folder in self._folders)

    def path(self, rel: str) -> Path:
        """The path of output ``rel`` inside the folder, checked: contained, and not someone else's file."""
        rel = self._check_rel(rel)
        path = self.root / rel
        if not is_within(path.parent if path.parent.exists() else self.root, self.root):
            raise OutputError(f"{self._where}: {rel!r} resolves outside the folder; refused")
        for parent in list(Path(rel).parents)[:-1]:
            p = self.root / parent
            if os.path.lexists(p) and (p.is_symlink() or not p.is_dir()):
                raise OutputError(f"{self._where}: {parent.as_posix()!r} exists and is not a plain folder; move it "
                                  "or choose another folder")
        if not self.owns(rel):
            raise OutputError(f"{self._where}: {rel!r} exists and was not written by threering into this folder "
                              f"(or was changed since); move it away or choose another folder")
        return path

    # -- transactions: a result of several files, whole or not at all -----------------------------------------
    def _staging(self) -> Path:
        return self.root / STAGING

    def _recover(self) -> None:
        """After taking the lock: finish a commit that a killed process left (every staged file of the record
        is complete: it is moved into place, so the folder holds the whole new result), then remove a staging
        folder this record owns (a run stopped before its commit: its result was never in place)."""
        staging = self._staging()
        if self._commit_record is not None and staging.is_dir() and not staging.is_symlink():
            for rel, digest in self._commit_record.items():
                src = staging / rel
                if is_regular_file(src) and file_digest(src) == digest:
                    (self.root / rel).parent.mkdir(parents=True, exist_ok=True)
                    os.replace(src, self.root / rel)
                    self._files[rel] = {"sha256": [digest], "command": self._files.get(rel, {}).get("command",
                                                                                               self.command)}
            log.warning("%s: finished moving the result that a stopped command had staged", self._where)
        if self._commit_record is not None or self._staging_recorded:
            self._commit_record = None
            if self._staging_recorded and os.path.lexists(staging):
                if staging.is_dir() and not staging.is_symlink():
                    shutil.rmtree(staging)
                else:
                    staging.unlink()
            self._staging_recorded = False
            self._save_manifest()

    @contextlib.contextmanager
    def transaction(self) -> Iterator[OutputDir]:
        """Within: every :meth:`atomic` write goes to the staging folder ``.threering-staging/`` inside this
        folder; on leaving normally all of them are moved into place together (:meth:`_commit`), on an error
        (an interrupt included) the staging folder is removed and the folder is as it was before. A reader
        therefore finds the previous complete result or the new complete one, never parts of both."""
        self.lock()
        if self._staged is not None:
            yield self  # nested: the outer transaction commits
            return
        staging = self._staging()
        if os.path.lexists(staging):  # not ours (ours was removed by _recover): never deleted
            raise OutputError(f"{self._where}: {STAGING!r} exists and was not made by threering here; move it away")
        self._staging_recorded = True
        self._save_manifest()  # recorded before it exists: a killed run's folder is known as ours
        staging.mkdir()
        self._staged = {}
        try:
            yield self
            self._commit()
        finally:
            self._staged = None
            self._prune_on_commit = False
            with contextlib.suppress(OSError):
                shutil.rmtree(staging)
            if not os.path.lexists(staging):
                self._staging_recorded = False
                self._commit_record = None
                with contextlib.suppress(OSError):
                    self._save_manifest()

    def _commit(self) -> None:
        """Move the staged files into place together. The target folders are made and checked first; while the
        files move, SIGINT and SIGTERM wait (blocked, delivered after); an error while moving puts back the files
        already moved (their previous versions were kept as hard links), so the folder holds the old result."""
        staged = dict(self._staged or {})
        staging = self._staging()
        for rel in staged:
            parent = (self.root / rel).parent
            self.path(rel)  # still ours (or absent), its parents plain folders
            parent.mkdir(parents=True, exist_ok=True)
            if not os.access(parent, os.W_OK | os.X_OK):
                raise OutputError(f"{self._where}: cannot write into {str(parent)!r} (permission denied); nothing of "
                                  "this run was put in place, the previous result is as it was")
        for rel, digest in staged.items():  # the record knows either version of each file while they move
            old = self._files.get(rel, {}).get("sha256", []) if os.path.lexists(self.root / rel) else []
            self._files[rel] = {"sha256": [*old[-1:], digest], "command": self.command}
        self._commit_record = staged
        self._save_manifest()
        blocked = _block_signals()
        moved: list[tuple[str, Path | None]] = []
        try:
            for rel in staged:
                target, keep = self.root / rel, staging / ".old" / rel
                if os.path.lexists(target):
                    keep.parent.mkdir(parents=True, exist_ok=True)
                    try:
                        os.link(target, keep, follow_symlinks=False)
                    except OSError:  # a file system without hard links
                        shutil.copy2(target, keep)
                else:
                    keep = None
                os.replace(staging / rel, target)
                moved.append((rel, keep))
        except BaseException:
            for rel, keep in reversed(moved):
                with contextlib.suppress(OSError):
                    if keep is not None:
                        os.replace(keep, self.root / rel)
                    else:
                        os.unlink(self.root / rel)
            for rel in staged:  # the record as before this commit (both digests kept where the file was there)
                if not os.path.lexists(self.root / rel):
                    self._files.pop(rel, None)
            self._commit_record = None
            raise
        finally:
            _unblock_signals(blocked)
        for rel, digest in staged.items():
            self._files[rel] = {"sha256": [digest], "command": self.command}
            self._written.add(rel)
        self._commit_record = None
        self._save_manifest()
        if self._prune_on_commit:
            self._staged = None
            self.prune()

    @contextlib.contextmanager
    def atomic(self, rel: str) -> Iterator[Path]:
        """Write output ``rel`` through a temporary file (:func:`atomic_path`) and record it; within
        :meth:`transaction` into the staging folder (recorded when the transaction commits)."""
        self.lock()
        path = self.path(rel)
        rel = Path(rel).as_posix()
        if self._staged is not None:
            staged = self._staging() / rel
            with atomic_path(staged) as tmp:
                yield tmp
            self._staged[rel] = file_digest(staged)
            return
        with atomic_path(path) as tmp:
            yield tmp
            if not self._in_owned_folder(rel):
                old = self._files.get(rel, {}).get("sha256", [])
                new = file_digest(tmp)
                # both digests recorded while the file is replaced: an interrupt in between leaves a record
                # that still knows the file, whichever version it holds
                self._files[rel] = {"sha256": [*old[-1:], new] if path.exists() else [new],
                                    "command": self.command}
                self._save_manifest()
        if not self._in_owned_folder(rel):
            self._files[rel] = {"sha256": [new], "command": self.command}
            self._save_manifest()
        self._written.add(rel)

    def save(self, rel: str, writer) -> Path:
        """Write output ``rel`` by calling ``writer(temporary_path)`` (a figure's savefig, a result writer)."""
        with self.atomic(rel) as tmp:
            writer(tmp)
        return self.root / rel

    def write_text(self, rel: str, text: str) -> Path:
        with self.atomic(rel) as tmp:
            tmp.write_text(text, encoding="utf-8")
        return self.root / rel

    def write_bytes(self, rel: str, data: bytes) -> Path:
        with self.atomic(rel) as tmp:
            tmp.write_bytes(data)
        return self.root / rel

    def owned_folder(self, rel: str) -> Path:
        """Claim sub-folder ``rel`` whole for this command (its files are the command's to manage, e.g. a
        cache); refused when it exists but no threering command made it."""
        self.lock()
        rel = self._check_rel(rel)
        path = self.root / rel
        if rel not in self._folders:
            if os.path.lexists(path) and (path.is_symlink() or not path.is_dir() or any(path.iterdir())):
                raise OutputError(f"{self._where}: {rel!r} exists and was not made by threering; move it away or "
                                  "choose another folder")
            path.mkdir(parents=True, exist_ok=True)
            self._folders[rel] = {"command": self.command}
            self._save_manifest()
        elif path.is_symlink() or (path.exists() and not path.is_dir()):
            raise OutputError(f"{self._where}: {rel!r} is not a plain folder any more; move it away")
        path.mkdir(parents=True, exist_ok=True)
        return path

    def release_folder(self, rel: str) -> None:
        """Give up sub-folder ``rel`` claimed by :meth:`owned_folder`: removed when empty, forgotten by the record."""
        rel = self._check_rel(rel)
        if rel in self._folders:
            with contextlib.suppress(OSError):
                (self.root / rel).rmdir()
            if not os.path.lexists(self.root / rel):
                del self._folders[rel]
                self._save_manifest()

    def prune(self) -> list[Path]:
        """Remove the files this command recorded in an earlier run but did not write in this one (stale
        figures), each only when it still holds what was written; returns the removed paths."""
        if self._staged is not None:  # within a transaction: after its files are in place
            self._prune_on_commit = True
            return []
        removed = []
        for rel, entry in list(self._files.items()):
            if rel in self._written or entry.get("command") != self.command:
                continue
            path = self.root / rel
            if os.path.lexists(path) and self.owns(rel):
                path.unlink()
                removed.append(path)
            if not os.path.lexists(path):
                del self._files[rel]
        if removed:
            self._save_manifest()
        return removed


def is_regular_file(path: str | Path) -> bool:
    """True for a regular file that is not a symbolic link."""
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False
