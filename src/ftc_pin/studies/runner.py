"""The one runner for many independent runs: in-process, a local process pool, or Dask.

``reproduce`` and ``campaign`` (and the scripts) hand it a picklable function
and a list of picklable items; it yields ``(index, result)`` as each run
finishes. Progress is a bar on a terminal and periodic log lines otherwise
(logger ``"ftc_pin"``; ``ftc-pin --log FILE`` also writes them to a file).
On SIGINT or SIGTERM it stops cleanly: pending runs are cancelled, worker
processes are ended, and :class:`Interrupted` is raised in the caller, which
keeps every result it already received.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from typing import Any, TypeVar

from tqdm.auto import tqdm

from ..exceptions import FtcPinError, GainError

__all__ = ["Interrupted", "Progress", "check_workers", "run_all"]

log = logging.getLogger("ftc_pin")

T = TypeVar("T")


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
        raise GainError("workers", workers, "an integer >= 1 (or omit it for all cores)")
    return workers


class Progress:
    """Done/total, rate and ETA: a tqdm bar on a terminal, log lines every ``every`` s otherwise."""

    def __init__(self, total: int, desc: str, *, enabled: bool | None = None, every: float = 10.0):
        self.total = int(total)
        self.desc = desc
        self.done = 0
        self._t0 = time.perf_counter()
        self._last = self._t0
        self._every = every
        tty = sys.stderr.isatty()
        self._bar = None
        self._log = enabled is not False and not tty
        if enabled is not False and tty:
            self._bar = tqdm(total=total, desc=desc, unit="run")
        if self._log:
            log.info("%s: %d runs to do", desc, self.total)

    def line(self) -> str:
        """The progress as one line of text."""
        el = time.perf_counter() - self._t0
        rate = self.done / el if el > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        eta = f"{left:.0f} s" if math.isfinite(left) else "?"
        pct = 100.0 * self.done / self.total if self.total else 100.0
        return (
            f"{self.desc}: {self.done}/{self.total} done ({pct:.0f} %), "
            f"{rate:.2f} runs/s, elapsed {el:.0f} s, ETA {eta}"
        )

    def update(self, n: int = 1) -> None:
        self.done += n
        if self._bar is not None:
            self._bar.update(n)
        now = time.perf_counter()
        if self._log and (now - self._last >= self._every or self.done == self.total):
            self._last = now
            log.info("%s", self.line())

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


class _SignalGuard:
    """Turn SIGINT and SIGTERM into :class:`Interrupted` in the main thread while active."""

    def __enter__(self) -> _SignalGuard:
        self._old: dict[int, Any] = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._raise)
        except ValueError:  # not the main thread: leave the handlers alone
            self._old = {}
        return self

    @staticmethod
    def _raise(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def _ignore_sigint() -> None:  # pragma: no cover - runs in the workers
    # workers leave signals to the parent, which ends them; a Ctrl-C in the
    # terminal reaches the whole process group and must not kill a worker mid-write
    signal.signal(signal.SIGINT, signal.SIG_IGN)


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
    bar = Progress(len(items), desc, enabled=progress)
    try:
        with _SignalGuard():
            if not items:
                return
            if scheduler is not None:
                yield from _dask(fn, items, scheduler, scheduler_timeout, bar)
            elif n == 1 or len(items) == 1:
                for i, item in enumerate(items):
                    out = fn(item)
                    bar.update()
                    yield i, out
            else:
                yield from _pool(fn, items, min(n, len(items)), bar)
    finally:
        bar.close()


def _pool(fn, items, n, bar) -> Iterator[tuple[int, Any]]:
    pool = ProcessPoolExecutor(n, mp_context=get_context("spawn"), initializer=_ignore_sigint)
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
        for fut in futures:
            fut.cancel()
        procs = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # end the workers still computing
            p.terminate()
        for p in procs:
            p.join(timeout=5)
        raise
    else:
        pool.shutdown(wait=True)


def _dask(fn, items, scheduler, timeout, bar) -> Iterator[tuple[int, Any]]:
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_as_completed
    except ImportError:  # pragma: no cover - an extra
        raise FtcPinError(
            "--scheduler needs dask.distributed: pip install 'ftc_pin[dask]'"
        ) from None
    if not isinstance(scheduler, str) or "://" not in scheduler:
        raise GainError("scheduler", scheduler, "a Dask scheduler address such as tcp://host:8786")
    try:
        client = Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise FtcPinError(
            f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s: {exc}"
        ) from None
    with client:
        futures = [client.submit(fn, item, pure=False) for item in items]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in dask_as_completed(futures):
                out = fut.result()
                bar.update()
                yield index[fut.key], out
        except BaseException:
            client.cancel(futures)
            raise
