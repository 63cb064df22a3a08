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
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import closing
from multiprocessing import get_context
from typing import Any, TypeVar

from tqdm.auto import tqdm

from ..exceptions import ArgumentError, FtcPinError
from .dask_client import connect as _connect

__all__ = [
    "PROGRESS_EVERY",
    "Interrupted",
    "Progress",
    "Runner",
    "check_costs",
    "check_workers",
    "run_all",
]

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

    def __init__(self) -> None:
        self._old: dict[int, Any] = {}
        self.signum: int | None = None
        self.shielded = False

    def __enter__(self) -> _SignalGuard:
        self._old = {}
        self.signum = None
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


def check_costs(cost: Sequence[float] | Callable[[Any], float] | None, items: Sequence) -> list:
    """The order to submit ``items`` in: the largest ``cost`` first (the given order if None).

    Longest runs first (LPT) keep every worker busy to the end: the last minutes of a
    study are not spent on one core while the others wait.
    """
    if cost is None:
        return list(range(len(items)))
    values = [cost(x) for x in items] if callable(cost) else list(cost)
    if len(values) != len(items):
        raise ArgumentError("cost", f"{len(values)} values", f"one cost per item ({len(items)})")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ArgumentError("cost", v, "finite numbers (an estimate of each run's time)")
    return sorted(range(len(items)), key=lambda i: -values[i])


class Runner:
    """One pool for many batches of independent runs: local processes, Dask, or this process.

    The pool is started at the first batch that needs it and kept until the ``with``
    block ends, so that a study made of many batches (a tuning's rounds of trials)
    pays for the workers' start once. SIGINT and SIGTERM raise :class:`Interrupted`
    in the block (module docstring); on any exception the workers are ended.

    Args:
        workers: local processes (``None``: all cores; 1 runs in this process).
        scheduler: a Dask scheduler address (``tcp://host:8786``) instead of local processes.
        scheduler_timeout: seconds to wait for the scheduler before giving up.

    Raises:
        ArgumentError: a bad ``workers`` or ``scheduler_timeout``.
    """

    def __init__(
        self,
        *,
        workers: int | None = None,
        scheduler: str | None = None,
        scheduler_timeout: float = 10.0,
    ) -> None:
        self.workers = check_workers(workers)
        t = scheduler_timeout
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (0 < t < math.inf):
            raise ArgumentError("scheduler_timeout", t, "a finite number of seconds > 0")
        self.scheduler, self.scheduler_timeout = scheduler, float(t)
        self._pool: ProcessPoolExecutor | None = None
        self._client: Any = None
        self._futures: dict[str, Any] = {}  # the Dask runs submitted and not yet received
        self._guard = _SignalGuard()

    def __enter__(self) -> Runner:
        self._guard.__enter__()
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        try:
            if exc_type is not None:
                self._abort()
            else:
                self._close(abort=False)
        finally:
            self._guard.__exit__()

    def _abort(self) -> None:
        """End the workers, shielded from further signals (they would cut the clean-up short)."""
        guard = self._guard
        guard.shielded = True
        try:
            self._close(abort=True)
        finally:
            guard.shielded = False

    def map(
        self,
        fn: Callable[[T], Any],
        items: Sequence[T],
        *,
        cost: Sequence[float] | Callable[[T], float] | None = None,
        desc: str = "runs",
        progress: bool | None = None,
    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(i, fn(items[i]))`` for every item, in the order they finish.

        Args:
            fn: a picklable (module-level) function.
            items: picklable arguments, one run each.
            cost: an estimate of each run's time (a sequence, or a function of the
                item): the pool starts the costliest first (:func:`check_costs`).
            desc: the label of the progress output.
            progress: ``None``: a bar on a terminal, log lines otherwise; ``False``: silent.
        """
        order = check_costs(cost, items)
        here = self.workers == 1 or (len(items) == 1 and self._pool is None)
        if self.scheduler is None and here:
            order = list(range(len(items)))  # in this process: the given order
        bar = Progress(len(items), desc, enabled=progress)
        try:
            with closing(self.stream(fn, [(i, items[i]) for i in order])) as runs:
                for i, out in runs:
                    bar.update()
                    yield i, out
        finally:
            bar.close()

    def stream(
        self,
        fn: Callable[[T], Any],
        items: Sequence[tuple[Any, T]],
        more: Callable[[Any, Any], Sequence[tuple[Any, T]]] | None = None,
    ) -> Iterator[tuple[Any, Any]]:
        """Yield ``(key, fn(item))`` for ``(key, item)`` pairs as they finish; more may follow.

        After each result, ``more(key, result)`` may return further ``(key, item)``
        pairs, submitted at once (a tuning's next trial when its last run is in), so
        that the pool never waits for a whole round. Items start in the given order.
        """
        guard = self._guard
        try:
            if self.scheduler is not None:
                yield from self._dask(fn, items, more)
            elif self.workers == 1 or (len(items) == 1 and more is None and self._pool is None):
                queue = deque(items)
                while queue:
                    key, item = queue.popleft()
                    out = fn(item)
                    guard.check()  # a run that caught Interrupted gives no result
                    yield key, out
                    if more is not None:
                        queue.extend(more(key, out))
            else:
                yield from self._local(fn, items, more)
        except BaseException:
            self._abort()
            raise

    def _local(self, fn, items, more) -> Iterator[tuple[Any, Any]]:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers,
                mp_context=get_context("spawn"),
                initializer=_worker_init,
                initargs=(os.getpid(),),
            )
        pool = self._pool
        keys = {pool.submit(fn, item): key for key, item in items}
        pending = set(keys)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                key = keys.pop(fut)
                out = fut.result()
                yield key, out
                for k, item in more(key, out) if more is not None else ():
                    f = pool.submit(fn, item)
                    keys[f] = k
                    pending.add(f)

    def _dask(self, fn, items, more) -> Iterator[tuple[Any, Any]]:
        try:
            from dask.distributed import as_completed as dask_as_completed
        except ImportError:  # pragma: no cover - an extra
            raise FtcPinError(
                "--scheduler needs dask.distributed: pip install 'ftc_pin[dask]'"
            ) from None
        if self._client is None:
            self._client = _connect(self.scheduler, self.scheduler_timeout)
        client = self._client
        keys: dict[str, Any] = {}

        def submit(key: Any, item: Any, priority: int) -> Any:
            f = client.submit(fn, item, pure=False, priority=priority)
            keys[f.key] = key
            self._futures[f.key] = f  # cancelled if the run is stopped
            return f

        ahead = dask_as_completed([submit(k, x, -n) for n, (k, x) in enumerate(items)])
        for fut in ahead:
            out = fut.result()
            key = keys.pop(fut.key)
            self._futures.pop(fut.key, None)  # done: not held in the cluster's memory
            yield key, out
            for k, item in more(key, out) if more is not None else ():
                ahead.add(submit(k, item, 0))

    def _close(self, *, abort: bool) -> None:
        """End the pool: wait for it, or (``abort``) cancel what is pending and end the workers."""
        pool, self._pool = self._pool, None
        client, self._client = self._client, None
        futures, self._futures = list(self._futures.values()), {}
        if client is not None:
            if abort:
                client.cancel(futures)
            client.close()
        if pool is None:
            return
        if not abort:
            pool.shutdown(wait=True)
            return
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


def run_all(
    fn: Callable[[T], Any],
    items: Sequence[T],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = 10.0,
    desc: str = "runs",
    progress: bool | None = None,
    cost: Sequence[float] | Callable[[T], float] | None = None,
) -> Iterator[tuple[int, Any]]:
    """Yield ``(i, fn(items[i]))`` for every item, in the order they finish (one batch).

    :class:`Runner` for one batch: ``workers``, ``scheduler`` and
    ``scheduler_timeout`` are its arguments; ``fn``, ``items``, ``cost``, ``desc``
    and ``progress`` those of :meth:`Runner.map`.

    Raises:
        Interrupted: SIGINT or SIGTERM; the results yielded so far stand.
        FtcPinError: the scheduler cannot be reached (the message names it).
    """
    n = min(check_workers(workers), max(1, len(items)))  # no idle workers for a small batch
    with Runner(workers=n, scheduler=scheduler, scheduler_timeout=scheduler_timeout) as runner:
        yield from runner.map(fn, items, cost=cost, desc=desc, progress=progress)
