"""The one runner for many independent runs: in-process, a local process pool, or Dask.

``reproduce`` and ``campaign`` (and the scripts) hand it a picklable function
and a list of picklable items; it yields ``(index, result)`` as each run
finishes. Progress is a bar on a terminal and, otherwise, a log line every
:data:`PROGRESS_EVERY` seconds (done/total, rate, ETA) on logger ``"ftc_pin"``,
whether or not a run finished in between; ``ftc-pin --log FILE`` also writes
them to a file (on a terminal too). On SIGINT or SIGTERM it stops cleanly:
pending runs are cancelled, worker processes are ended (a further signal during
that is ignored), and :class:`Interrupted` is raised in the caller, which keeps
every result it already received. A run that swallowed the signal (a broad
``except``) yields no result, and every further signal raises again. Workers
ignore SIGINT (a Ctrl-C reaches the whole process group; the parent ends them)
and exit if their parent dies.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from typing import Any, TypeVar

from tqdm.auto import tqdm

from ..exceptions import ArgumentError, FtcPinError

__all__ = ["PROGRESS_EVERY", "Interrupted", "Progress", "check_workers", "run_all"]

log = logging.getLogger("ftc_pin")

T = TypeVar("T")

#: seconds between two progress log lines (``ftc-pin --progress-every`` sets it)
PROGRESS_EVERY = 10.0

#: ``extra`` of progress records that only files should get (a bar is on the terminal)
FILE_ONLY = {"ftc_pin_progress": "file"}


class Interrupted(FtcPinError, RuntimeError):
    """A run of many was stopped by a signal; ``signum`` is the signal's number."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        super().__init__(f"stopped by signal {signal.Signals(self.signum).name}")


def check_workers(workers: object) -> int:
    """Number of local processes: ``None`` means all cores; otherwise an integer >= 1."""
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ArgumentError("workers", workers, "an integer >= 1 (or omit it for all cores)")
    return workers


def _logs_to_file() -> bool:
    lg: logging.Logger | None = log
    while lg is not None:
        if any(isinstance(h, logging.FileHandler) for h in lg.handlers):
            return True
        lg = lg.parent if lg.propagate else None
    return False


class Progress:
    """Done/total, rate and ETA: a tqdm bar on a terminal, log lines every ``every`` s otherwise.

    The log lines come from a timer thread, so a long run does not silence them;
    one more line is logged when the last run is done. On a terminal, the lines
    still go to log files (records marked with :data:`FILE_ONLY`).
    """

    def __init__(
        self, total: int, desc: str, *, enabled: bool | None = None, every: float | None = None
    ):
        self.total = int(total)
        self.desc = desc
        self.done = 0
        self._t0 = time.perf_counter()
        self._every = float(PROGRESS_EVERY if every is None else every)
        tty = sys.stderr.isatty()
        self._bar = None
        self._extra: dict[str, str] | None = None
        self._log = enabled is not False and (not tty or _logs_to_file())
        if enabled is not False and tty:
            self._bar = tqdm(total=total, desc=desc, unit="run")
            self._extra = FILE_ONLY
        self._stop = threading.Event()
        self._thread = None
        if self._log:
            log.info("%s: %d runs to do", desc, self.total, extra=self._extra)
            if self.total and self._every > 0:
                self._thread = threading.Thread(
                    target=self._tick, name="ftc_pin progress", daemon=True
                )
                self._thread.start()

    def line(self) -> str:
        """The progress as one line of text."""
        el = time.perf_counter() - self._t0
        done = self.done
        rate = done / el if el > 0 else 0.0
        left = (self.total - done) / rate if rate > 0 else math.inf
        eta = f"{left:.0f} s" if math.isfinite(left) else "?"
        pct = 100.0 * done / self.total if self.total else 100.0
        return (
            f"{self.desc}: {done}/{self.total} done ({pct:.0f} %), "
            f"{rate:.2f} runs/s, elapsed {el:.0f} s, ETA {eta}"
        )

    def _tick(self) -> None:
        while not self._stop.wait(self._every):
            if self.done < self.total:
                log.info("%s", self.line(), extra=self._extra)

    def update(self, n: int = 1) -> None:
        self.done += n
        if self._bar is not None:
            self._bar.update(n)
        if self._log and self.done == self.total:
            log.info("%s", self.line(), extra=self._extra)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._bar is not None:
            self._bar.close()


class _SignalGuard:
    """Turn SIGINT and SIGTERM into :class:`Interrupted` in the main thread while active.

    Every signal raises, so a run that swallowed the first one (a broad ``except``
    in user code) still stops on the next; only while ``shielded`` (the workers
    are being ended) is a further signal recorded and not raised, so that the
    clean-up is not cut short. ``signum`` is the first signal received, if any.
    """

    def __enter__(self) -> _SignalGuard:
        self._old: dict[int, Any] = {}
        self.signum: int | None = None
        self.shielded = False
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._raise)
        except ValueError:  # not the main thread: leave the handlers alone
            self._old = {}
        return self

    def _raise(self, signum: int, frame: object) -> None:
        if self.signum is None:
            self.signum = signum
        if self.shielded:
            return
        raise Interrupted(signum)

    def check(self) -> None:
        """Raise :class:`Interrupted` if a signal came (and was swallowed by the run)."""
        if self.signum is not None:
            raise Interrupted(self.signum)

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _watch_parent(parent: int) -> None:  # pragma: no cover - runs in the workers
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)


def _worker_init(parent: int) -> None:  # pragma: no cover - runs in the workers
    # workers leave signals to the parent, which ends them; a Ctrl-C in the
    # terminal reaches the whole process group and must not kill a worker mid-write
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # tqdm would make a multiprocessing lock (a named semaphore) here; a worker ended
    # by the parent could not free it, and Python warns of "leaked semaphore objects"
    from tqdm import tqdm as _tqdm

    _tqdm.set_lock(threading.RLock())
    # a worker whose parent is gone (SIGKILL) would wait on its queue forever
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def run_all(
    fn: Callable[[T], Any],
    items: Sequence[T],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = 10.0,
    desc: str = "runs",
    progress: bool | None = None,
) -> Iterator[tuple[int, Any]]:
    """Yield ``(i, fn(items[i]))`` for every item, in the order they finish.

    Args:
        fn: a picklable (module-level) function.
        items: picklable arguments, one run each.
        workers: local processes (``None``: all cores; 1 runs in this process).
        scheduler: a Dask scheduler address (``tcp://host:8786``) instead of local processes.
        scheduler_timeout: seconds to wait for the scheduler before giving up.
        desc: the label of the progress output.
        progress: ``None``: a bar on a terminal, log lines otherwise; ``False``: silent.

    Raises:
        Interrupted: SIGINT or SIGTERM; the results yielded so far stand.
        FtcPinError: the scheduler cannot be reached (the message names it).
    """
    n = check_workers(workers)
    t = scheduler_timeout
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not (0 < t < math.inf):
        raise ArgumentError("scheduler_timeout", t, "a finite number of seconds > 0")
    bar = Progress(len(items), desc, enabled=progress)
    try:
        with _SignalGuard() as guard:
            if not items:
                return
            if scheduler is not None:
                yield from _dask(fn, items, scheduler, scheduler_timeout, bar, guard)
            elif n == 1 or len(items) == 1:
                for i, item in enumerate(items):
                    out = fn(item)
                    guard.check()  # a run that caught Interrupted gives no result
                    bar.update()
                    yield i, out
            else:
                yield from _pool(fn, items, min(n, len(items)), bar, guard)
    finally:
        bar.close()


def _pool(fn, items, n, bar, guard) -> Iterator[tuple[int, Any]]:
    pool = ProcessPoolExecutor(
        n, mp_context=get_context("spawn"), initializer=_worker_init, initargs=(os.getpid(),)
    )
    futures = {}
    try:
        futures = {pool.submit(fn, item): i for i, item in enumerate(items)}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                out = fut.result()
                bar.update()
                yield futures[fut], out
    except BaseException:
        guard.shielded = True
        procs = list((getattr(pool, "_processes", None) or {}).values())
        manager = getattr(pool, "_executor_manager_thread", None)
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # end the workers still computing
            p.terminate()
        for p in procs:
            p.join(timeout=5)
            if p.is_alive():  # pragma: no cover - SIGTERM is not caught by the workers
                p.kill()
                p.join(timeout=5)
        if manager is not None:  # it sees the workers gone and frees the pool's queues
            manager.join(timeout=5)
        raise
    else:
        pool.shutdown(wait=True)


def _dask(fn, items, scheduler, timeout, bar, guard) -> Iterator[tuple[int, Any]]:
    try:
        from dask.distributed import as_completed as dask_as_completed
    except ImportError:  # pragma: no cover - an extra
        raise FtcPinError(
            "--scheduler needs dask.distributed: pip install 'ftc_pin[dask]'"
        ) from None
    client = _connect(scheduler, timeout)
    with client:
        futures = [client.submit(fn, item, pure=False) for item in items]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in dask_as_completed(futures):
                out = fut.result()
                bar.update()
                yield index[fut.key], out
        except BaseException:
            guard.shielded = True
            client.cancel(futures)
            raise


#: seconds past ``scheduler_timeout`` that :func:`_connect` waits for the client itself
CONNECT_SLACK = 1.0


def _check_address(scheduler: object) -> str:
    """``scheduler`` if distributed can parse it as an address, else :class:`ArgumentError`."""
    from distributed.comm import get_address_host_port, parse_address
    from distributed.comm.registry import get_backend

    expected = "a Dask scheduler address such as tcp://host:8786"
    if not isinstance(scheduler, str) or "://" not in scheduler:
        raise ArgumentError("scheduler", scheduler, expected)
    try:
        scheme, _ = parse_address(scheduler)
        get_backend(scheme)
        if scheme in ("tcp", "tls", "ws", "wss"):
            get_address_host_port(scheduler)
    except ValueError as exc:  # "missing port number", "unknown address scheme"
        raise ArgumentError("scheduler", scheduler, f"{expected} ({exc})") from None
    return scheduler


def _connect(scheduler: str, timeout: float):
    """A ``distributed.Client`` of ``scheduler``, or an :class:`FtcPinError` within the timeout.

    The client is made in a thread and waited for at most ``timeout`` +
    :data:`CONNECT_SLACK` seconds of wall-clock time: a server that accepts the
    connection and never answers as a scheduler (an HTTP server) would hold
    distributed's handshake for much longer than its own ``timeout``. Anything
    that is not a scheduler's answer (distributed reads a garbage frame length,
    a protocol error) is reported as "not a Dask scheduler".
    """
    from dask.distributed import Client

    _check_address(scheduler)
    lock = threading.Lock()
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            client = Client(scheduler, timeout=timeout)
        except BaseException as exc:
            box["error"] = exc
            return
        with lock:
            if box.get("gave_up"):
                client.close()
            else:
                box["client"] = client

    th = threading.Thread(target=connect, name="ftc_pin dask connect", daemon=True)
    th.start()
    try:
        th.join(timeout + CONNECT_SLACK)
    finally:
        with lock:
            if "client" not in box:
                box["gave_up"] = True
    if "client" in box:
        return box["client"]
    exc = box.get("error")
    hint = "is it running, and is the address right?"
    if exc is None:
        raise FtcPinError(
            f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s: no scheduler "
            f"answered (something accepts connections there but does not speak Dask); {hint}"
        )
    if isinstance(exc, (OSError, TimeoutError)):  # distributed: "Timed out trying to connect"
        raise FtcPinError(
            f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s "
            f"({type(exc).__name__}: {exc}); {hint}"
        ) from None
    what = f"{type(exc).__name__}: {exc}"
    if len(what) > 200:
        what = what[:197] + "..."
    raise FtcPinError(
        f"{scheduler}: not a Dask scheduler ({what}); is the address that of a Dask scheduler?"
    ) from None
