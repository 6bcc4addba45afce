"""The execution layer of ``threering sweep`` and ``threering montecarlo``: tasks on Dask distributed.

By default a :class:`distributed.LocalCluster` on this machine: one worker *process* per core (``os.cpu_count()``;
``--workers N`` sets the number), one thread each (the solvers hold the GIL in places, so threads would not run
them in parallel), no dashboard. ``--scheduler ADDRESS`` (or the environment variable ``THREERING_SCHEDULER``)
connects to a running scheduler instead, so the same command runs on workers started elsewhere with
``dask scheduler`` / ``dask worker`` or dask-jobqueue (docs/distributed.md). ``--workers`` given on the command
line wins over the environment variable.

What a task gets is data: the design object (its ``path`` removed: a path of the submitting machine means nothing
on a worker), the case, the solver options and, for a run whose result is cached, the result itself; what it
returns comes back to the client, which alone writes files (the cache included). A worker must run the same code
as the client: each task carries the client's :func:`studies.cache.code_hash` of the solver and the
worker refuses to run with other sources (:func:`check_code`), so no cached result is labelled with code that
did not make it.

:func:`gather` collects the futures as they finish (progress), stops at the first failure (cancelling the rest)
and returns the results in submission order, so what a command writes does not depend on the number of workers
or on the order in which they finish. :func:`interruptible` turns SIGTERM and Ctrl-C into :class:`Interrupted`;
the command catches it after :func:`open_client` has cancelled the futures and closed the cluster, prints one
line and exits 128 + the signal number (130 for Ctrl-C, 143 for SIGTERM).
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import signal
import socket
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from reducer.errors import DesignError, Interrupted, SolverError

log = logging.getLogger(__name__)

ENV_SCHEDULER = "THREERING_SCHEDULER"
CONNECT_TIMEOUT_S = 10.0
_ADDRESS = re.compile(r"^(?:(tcp|tls|inproc|ucx|ws|wss)://)?([A-Za-z0-9._\-\[\]:]+):(\d{1,5})$")


def add_options(parser, *, jobs_alias: bool = False) -> None:
    """``--workers N`` | ``--scheduler ADDRESS`` (mutually exclusive); ``--jobs`` as an alias of ``--workers``."""
    g = parser.add_mutually_exclusive_group()
    names = ["--workers", "--jobs"] if jobs_alias else ["--workers"]
    g.add_argument(*names, dest="workers", type=int, default=None, metavar="N",
                   help="worker processes of the local Dask cluster, one thread each (default: one per core"
                   + (", here " + str(os.cpu_count() or 1) if os.cpu_count() else "") + "; results do not depend "
                   "on N)" + ("; --jobs is an old name of it" if jobs_alias else ""))
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask scheduler (e.g. tcp://10.0.0.5:8786, started with `dask "
                   f"scheduler`) instead of a local cluster; default: ${ENV_SCHEDULER} when set. docs/distributed.md")


# The memory allowed for one local worker process: a worker's peak RSS over lumped Monte Carlo samples was measured
# at 283 MiB (docs/reliability.md, section 11); 1 GiB leaves room for MuJoCo runs (not measured) and larger results.
WORKER_MEMORY_BYTES = 1 << 30


def max_local_workers() -> int:
    """Worker processes this machine allows: one per core, and no more than half its memory holds."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        total = 8 << 30
    return max(1, min(os.cpu_count() or 1, int(0.5 * total // WORKER_MEMORY_BYTES)))


@dataclass(frozen=True)
class ClusterSpec:
    """Where tasks run: ``scheduler`` (an address) or a local cluster of ``workers`` processes."""

    workers: int | None = None
    scheduler: str | None = None

    def describe(self) -> str:
        return f"scheduler {self.scheduler}" if self.scheduler else f"local cluster of {self.local_workers} worker(s)"

    @property
    def local_workers(self) -> int:
        return self.workers if self.workers is not None else max(1, os.cpu_count() or 1)


def resolve(workers: object = None, scheduler: str | None = None, *, environ=None) -> ClusterSpec:
    """Check ``--workers`` / ``--scheduler`` (default ``$THREERING_SCHEDULER`` unless ``--workers`` is given)."""
    environ = os.environ if environ is None else environ
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise DesignError(f"--workers: {workers!r} is not allowed; an integer >= 1")
    if workers is not None and workers > max_local_workers():
        cores = os.cpu_count() or 1
        raise DesignError(f"--workers: {workers} is not allowed; this machine allows at most {max_local_workers()} "
                          f"local worker process(es) (one per core, {cores} core(s), and "
                          f"{WORKER_MEMORY_BYTES / 2**30:.3g} GiB of memory each); more would only compete for them")
    option = "--scheduler"
    if scheduler is None and workers is None and environ.get(ENV_SCHEDULER, "").strip():
        scheduler, option = environ[ENV_SCHEDULER].strip(), ENV_SCHEDULER
    if scheduler is not None:
        m = _ADDRESS.match(str(scheduler).strip())
        if m is None or not 0 < int(m.group(3)) < 65536:
            raise DesignError(f"{option}: {scheduler!r} is not allowed; a scheduler address HOST:PORT or "
                              "tcp://HOST:PORT (what `dask scheduler` prints)")
        scheduler = str(scheduler).strip()
        if "://" not in scheduler:
            scheduler = "tcp://" + scheduler
        return ClusterSpec(workers=None, scheduler=scheduler)
    return ClusterSpec(workers=workers, scheduler=None)


@contextlib.contextmanager
def open_client(spec: ClusterSpec) -> Iterator[object]:
    """A :class:`distributed.Client` on ``spec``; on leaving (normally, on an error or an interrupt) the client
    is closed (its remaining tasks released) and a local cluster shut down with its worker processes."""
    from distributed import Client, LocalCluster

    quiet = logging.getLogger("distributed")
    level = quiet.level
    if not logging.getLogger().isEnabledFor(logging.INFO):  # Dask's INFO lines only with threering -v
        quiet.setLevel(logging.ERROR)
    cluster = client = None
    try:
        if spec.scheduler is not None:
            try:
                client = Client(spec.scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise SolverError(f"--scheduler: cannot connect to {spec.scheduler!r} within "
                                  f"{CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}: {exc}); is `dask scheduler` "
                                  "running there?") from None
        else:
            verbose = quiet.level < logging.ERROR
            with _starting() as stopped:
                if not verbose:  # a start cut by a signal logs the workers' deaths: the one line says it
                    quiet.setLevel(logging.CRITICAL)
                try:
                    cluster = LocalCluster(n_workers=spec.local_workers, threads_per_worker=1, processes=True,
                                           dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                                           silence_logs=logging.INFO if verbose else logging.CRITICAL,
                                           host="127.0.0.1")
                except Exception as exc:  # a SIGTERM to the process group killed the starting workers
                    if stopped:
                        raise Interrupted(stopped[0]) from None
                    raise SolverError(f"--workers: the local Dask cluster of {spec.local_workers} worker(s) did "
                                      f"not start ({type(exc).__name__}: {exc}); run with -v for Dask's log") from None
                finally:
                    if not verbose:
                        quiet.setLevel(logging.ERROR)
            if stopped:  # a SIGTERM during the start: now that the cluster exists, stop and close it
                raise Interrupted(stopped[0])
            client = Client(cluster, set_as_default=False)
        yield client
    finally:  # the futures are cancelled by gather() on its way out; closing releases the rest
        if client is not None:
            lost = getattr(client, "status", "running") != "running"
            client_log = logging.getLogger("distributed.client")
            client_level = client_log.level
            if lost and not logging.getLogger().isEnabledFor(logging.INFO):  # the study's own line says it
                client_log.setLevel(logging.CRITICAL + 1)
            with contextlib.suppress(Exception):
                client.close(timeout=2 if lost else None)
            client_log.setLevel(client_level)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()
        quiet.setLevel(level)


@contextlib.contextmanager
def _starting() -> Iterator[list[int]]:
    """While a local cluster starts: SIGINT ignored, so that the worker processes inherit an ignored SIGINT
    (Ctrl-C in a terminal reaches the whole process group; the client alone stops a study, else each worker
    would die with a traceback; Python keeps an inherited SIG_IGN for SIGINT); a SIGTERM is held back and
    returned in the yielded list, to be raised once the cluster exists (and can be closed). A Ctrl-C during
    the start (about a second) is lost."""
    stopped: list[int] = []
    try:
        previous = {signal.SIGINT: signal.signal(signal.SIGINT, signal.SIG_IGN),
                    signal.SIGTERM: signal.signal(signal.SIGTERM, lambda signum, _frame: stopped.append(signum))}
    except ValueError:  # not the main thread: leave the signals alone
        yield stopped
        return
    try:
        yield stopped
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def worker_count(client) -> int:
    """Workers the scheduler has now."""
    return len(client.scheduler_info().get("workers", {}))


def wait_for_workers(client, spec: ClusterSpec, timeout_s: float = 60.0) -> int:
    """Block until a scheduler has at least one worker (``--scheduler`` with none connected is an error)."""
    if spec.scheduler is None:
        return worker_count(client)
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except TimeoutError:
        raise SolverError(f"--scheduler: {spec.scheduler} has no worker after {timeout_s:g} s; start one with "
                          f"`dask worker {spec.scheduler}`") from None
    return worker_count(client)


# A study that can no longer progress ends with one line: no worker for this long, or the scheduler gone
# (docs/reliability.md). The client polls every POLL_S seconds while it waits for results.
NO_WORKER_TIMEOUT_S = 60.0
POLL_S = 0.5


class StudyStalled(SolverError):
    """The study cannot progress: no worker for :data:`NO_WORKER_TIMEOUT_S`, or the scheduler is gone."""


def _comm_errors() -> tuple[type[BaseException], ...]:
    import asyncio

    from distributed.comm.core import CommClosedError

    return (OSError, CommClosedError, asyncio.CancelledError, TimeoutError, asyncio.TimeoutError)


def _scheduler_gone(client, address: str) -> StudyStalled:
    return StudyStalled(f"the Dask scheduler {address} is gone (its connection closed); the study cannot go on")


def live_workers(client, address: str) -> int:
    """Workers the scheduler has now (a round trip); :class:`StudyStalled` when the scheduler is gone."""
    # "connecting" after running: the client lost the scheduler and tries to reconnect; a scheduler that comes
    # back knows none of this study's tasks, so the study ends now rather than after the reconnect timeout
    if getattr(client, "status", "running") not in ("running", "newly-created"):
        raise _scheduler_gone(client, address)
    try:
        return len(client.nthreads())
    except _comm_errors():
        raise _scheduler_gone(client, address) from None


def gather(client, futures: Sequence[object], *, labels: Sequence[str] | None = None,
           on_done: Callable[[int, object], Sequence[object] | None] | None = None,
           no_worker_timeout_s: float | None = None) -> list[object]:
    """Results of ``futures`` (of ``client``) in their order, collected as they finish.

    ``on_done(index, result)`` runs in the client as each finishes (progress, writing the cache) and may return
    new futures, which are waited for too (appended, in the order returned). The first task that fails stops
    everything: the others are cancelled and its exception is raised again, its message prefixed with its label
    (``labels[index]``) when the message does not begin with it already.

    A study that can no longer progress raises :class:`StudyStalled` (one line, no Dask traceback): the
    scheduler has had no worker for ``no_worker_timeout_s`` (default :data:`NO_WORKER_TIMEOUT_S`), or the
    scheduler is gone (its connection closed: checked every :data:`POLL_S` s, and whenever a task is cancelled).
    """
    from distributed import as_completed

    timeout = NO_WORKER_TIMEOUT_S if no_worker_timeout_s is None else float(no_worker_timeout_s)
    address = getattr(getattr(client, "scheduler", None), "address", None) or "of this study"
    futures = list(futures)
    labels = list(labels) if labels is not None else [f"task {j}" for j in range(len(futures))]
    index = {f.key: j for j, f in enumerate(futures)}
    results: dict[int, object] = {}
    pending = as_completed(futures, with_results=False, loop=client.loop)

    def progress_check(since: float | None) -> float | None:
        """StudyStalled when the scheduler is gone or has had no worker for ``timeout`` s; the new 'since'."""
        if live_workers(client, address) > 0:
            return None
        since = since or time.monotonic()
        if time.monotonic() - since >= timeout:
            raise StudyStalled(f"no Dask worker for {timeout:g} s on scheduler {address} (every worker died or "
                               "left); the study cannot go on")
        return since

    no_worker_since: float | None = None
    last_check = time.monotonic()
    try:
        while not pending.is_empty():
            batch = pending.next_batch(block=False) if pending.has_ready() else []
            if not batch:
                time.sleep(0.05)
                if time.monotonic() - last_check >= POLL_S:
                    last_check = time.monotonic()
                    no_worker_since = progress_check(no_worker_since)
                continue
            for fut in batch:
                j = index[fut.key]
                if fut.status == "error":
                    exc = fut.exception()
                    if isinstance(exc, _comm_errors()):
                        live_workers(client, address)  # a scheduler gone is said as that
                    raise _labelled(exc, labels[j]) from None
                if fut.status == "cancelled":
                    live_workers(client, address)  # raises when the scheduler is gone: not a worker's fault
                    raise SolverError(f"{labels[j]}: the task was cancelled (a worker died or left the cluster)")
                while True:  # a result held by a worker that dies meanwhile is computed again: wait, checking
                    try:
                        results[j] = fut.result(timeout=POLL_S)
                        break
                    except TimeoutError:
                        no_worker_since = progress_check(no_worker_since)
                    except _comm_errors():
                        live_workers(client, address)
                        raise _scheduler_gone(client, address) from None
                more = on_done(j, results[j]) if on_done is not None else None
                for new, label in more or ():
                    index[new.key] = len(futures)
                    futures.append(new)
                    labels.append(label)
                    pending.add(new)
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(futures, force=True)
        raise
    return [results[j] for j in range(len(futures))]


def _labelled(exc: BaseException, label: str) -> BaseException:
    if str(exc).startswith(label):
        return exc
    try:
        return type(exc)(f"{label}: {exc}")
    except TypeError:  # an exception type whose constructor takes other arguments
        return SolverError(f"{label}: {type(exc).__name__}: {exc}")


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """Within: SIGTERM and SIGINT (Ctrl-C) raise :class:`Interrupted` in the main thread (so that the ``with``
    blocks around it close the cluster); further signals are then ignored until the block is left, so that
    the clean-up is not cut short; the previous handlers are restored on leaving."""
    def handler(signum, _frame):
        for sig in previous:
            signal.signal(sig, signal.SIG_IGN)
        raise Interrupted(signum)

    previous = {}
    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread: leave the signals alone
            pass
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def check_code(expected: dict[str, str], design) -> None:
    """On a worker: refuse to run when its sources of a solver differ from the client's (``expected``:
    solver -> :func:`studies.cache.code_hash` on the client)."""
    from studies.cache import code_hash

    for solver, digest in expected.items():
        mine = code_hash(solver, design)
        if mine != digest:
            raise SolverError(f"worker {socket.gethostname()} runs other {solver!r} code than the client "
                              f"(source hash {mine[:12]} against {digest[:12]}); install the same checkout of "
                              "threering on every worker")


def portable(design):
    """``design`` without its file path (data for a worker; the path exists only on the client)."""
    import dataclasses

    return dataclasses.replace(design, path=None) if getattr(design, "path", None) is not None else design


def restore_design_attrs(ds, design) -> None:
    """Give a result computed on a worker (design without path) the design attributes a local run writes."""
    from pathlib import Path

    if getattr(design, "path", None) is not None and not ds.attrs.get("design_toml"):
        ds.attrs["design_path"] = str(design.path)
        ds.attrs["design_toml"] = Path(design.path).read_text(encoding="utf-8")
