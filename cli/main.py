"""The ``threering`` executable: the parser of every command, the signals, the exit status.

Each command lives in its own module ``cli/<name>.py`` exposing ``register(subparsers)``, which adds a parser
whose ``func(args) -> int`` runs it; the options they share are written once in :mod:`cli.options`. Heavy
imports (mujoco, numba) stay inside the commands' functions so that ``threering --help`` is quick (a test holds
the parsers to importing no solver). Every module named in :data:`COMMANDS` must be there: a missing one is an
error, not a command quietly absent from ``--help``.

Options are never abbreviated (``--torq`` is refused, not taken for ``--torque``).

Interrupts: Ctrl-C (SIGINT) and SIGTERM end every command the same way: the signal raises
:class:`Interrupted` in the command, whose ``finally`` blocks remove the temporary files of writes under way
(:func:`reducer.io.atomic_path`; :func:`reducer.io.remove_partial_files` once more here); one line is
printed, and the exit status is 128 + the signal number (130 for Ctrl-C, 143 for SIGTERM). Files already
written are complete (every output is written atomically), so a rerun works. An interrupt that a library
wrapped in another exception (numba does) is still recognised by its cause. Further signals during the last
clean-up are ignored so that it is not cut short.

Exit status: 0 success, 1 a judged failure (``--strict``, ``regress``), 2 a usage or input error (one line
naming the option or field) or an operating-system error (one line: a full disk, a name too long, no
permission), 130/143 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import importlib
import logging
import signal
import sys
import threading

from reducer.errors import Interrupted, ThreeRingError

COMMANDS = ("design", "ltca", "modal", "lumped", "vp", "view", "render", "compare", "regress", "sweep", "montecarlo",
            "shaker")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="threering", allow_abbrev=False,
        description="Three-ring reducer suite: geometry, 12-DOF lumped model, MuJoCo virtual prototype, comparison.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"cli.{name}":
                raise
            raise ThreeRingError(f"command {name!r}: its module cli/{name}.py is missing; the "
                                 "installation is incomplete (reinstall threering)") from None
        module.register(sub)
    for p in sub.choices.values():
        p.allow_abbrev = False  # read at parse time: no prefix matching of long options in any command
    return parser


def _raise_interrupted(signum, frame) -> None:
    raise Interrupted(signum)


def _interrupt_signal(exc: BaseException) -> int | None:
    """The signal number when ``exc`` is an interrupt or was caused by one (a library may wrap it: numba turns
    an interrupt inside a compiled call into a SystemError whose cause is the interrupt); else None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, KeyboardInterrupt):
            return exc.signum if isinstance(exc, Interrupted) else int(signal.SIGINT)
        exc = exc.__cause__ or exc.__context__
    return None


@contextlib.contextmanager
def _signals_interrupt():
    """SIGINT and SIGTERM raise :class:`Interrupted` while the command runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in previous:
        signal.signal(s, _raise_interrupted)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _close_progress_bars() -> None:
    """Close the progress bars a failed or interrupted run left open, so that the error line comes last."""
    tqdm = sys.modules.get("tqdm")
    if tqdm is not None:
        for bar in list(getattr(tqdm.tqdm, "_instances", ())):
            bar.close()


def _one_line(exc: BaseException) -> str | None:
    """The one-line message of an error the user can act on: the suite's own, an operating-system error (a
    full disk, a name too long, no permission) or memory exhausted; None for anything else (a bug: traceback)."""
    if isinstance(exc, ThreeRingError):
        return str(exc)
    if isinstance(exc, OSError):
        where = f": {exc.filename}" if exc.filename else ""
        return f"{exc.strerror or type(exc).__name__}{where}"
    if isinstance(exc, MemoryError):
        return "out of memory; shorten the run or lower the sample rate"
    return None


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()
    except ThreeRingError as exc:
        print(f"threering: error: {exc}", file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from reducer.io import remove_partial_files

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with _signals_interrupt():
            try:
                return int(args.func(args) or 0)
            finally:
                remove_partial_files()
                _close_progress_bars()
    except BaseException as exc:  # noqa: B036 - an interrupt may arrive wrapped in any type; re-raised if not
        signum = _interrupt_signal(exc)
        if signum is None:
            message = _one_line(exc)
            if message is None:
                raise
            print(f"threering {args.command}: error: {message}", file=sys.stderr)
            return 2
        for s in (signal.SIGINT, signal.SIGTERM):  # the last clean-up is not cut short by a further signal
            with contextlib.suppress(ValueError):
                signal.signal(s, signal.SIG_IGN)
        try:
            remove_partial_files()
            _close_progress_bars()
            print(f"threering {args.command}: interrupted by {signal.Signals(signum).name}; partial files "
                  "removed, finished files kept (a rerun starts over or reuses the cache)", file=sys.stderr)
        finally:
            for s, handler in previous.items():
                with contextlib.suppress(ValueError):
                    signal.signal(s, handler)
        return 128 + int(signum)


def console() -> int:
    """The ``threering`` executable: :func:`main`, then ``gc.freeze()`` before the interpreter exits.

    The interpreter's teardown runs the cycle collector over every object still alive, several times, and a
    command that imported numba, pandas, xarray and dask leaves about a million: a visible part of a short command
    (docs/benchmarks.md). Frozen objects are skipped by those collections and
    are still freed by their reference counts; atexit handlers and stream flushes run as before. Only the
    executable does this: :func:`main` called in-process (the tests) leaves the collector alone.
    """
    try:
        return main()
    finally:
        gc.freeze()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(console())
