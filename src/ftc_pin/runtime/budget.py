"""The memory a run's record needs, checked before anything is allocated.

A run records every signal at every period: the loop's (reference, command,
measurement, controller states, timing) and the simulated robot's (true state,
applied torque, the stages' flags). :func:`check_record_size` estimates the
bytes as periods x columns x 8 and refuses a run past :func:`record_limit`,
with an :class:`~ftc_pin.exceptions.ArgumentError` that gives the periods, the
estimate and the limit, instead of numpy's "Unable to allocate" after a long wait.
"""

from __future__ import annotations

__all__ = ["MAX_RECORD_BYTES", "check_record_size", "record_columns", "record_limit"]

#: the largest record a run may allocate [bytes], whatever the machine has
MAX_RECORD_BYTES = 8 * 1024**3


def record_columns(n: int, state_width: int = 0) -> int:
    """Float columns per period of a run on ``n`` joints (an upper estimate).

    The loop's 10 n (reference 3 n, command, sent, measured q and v, tau_J,
    robot torque) and the simulated robot's 3 n (q, v, applied torque), the
    controller's ``state_width``, and 4 for time, tick and cycle timing and the
    flags (one byte per joint each).
    """
    return 13 * int(n) + int(state_width) + 4


def record_limit() -> tuple[int, str]:
    """The record's byte limit and where it comes from.

    :data:`MAX_RECORD_BYTES`, or less when psutil (if installed) reports less
    memory available.
    """
    try:
        import psutil
    except ImportError:  # psutil comes with the [franka] and [dev] extras
        return MAX_RECORD_BYTES, "ftc_pin.runtime.budget.MAX_RECORD_BYTES"
    try:
        available = int(psutil.virtual_memory().available)
    except Exception:  # pragma: no cover - a platform psutil cannot read
        return MAX_RECORD_BYTES, "ftc_pin.runtime.budget.MAX_RECORD_BYTES"
    if available < MAX_RECORD_BYTES:
        return available, "the memory available now (psutil)"
    return MAX_RECORD_BYTES, "ftc_pin.runtime.budget.MAX_RECORD_BYTES"


def _size(nbytes: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if nbytes < 1024 or unit == "PiB":
            return f"{nbytes:.3g} {unit}"
        nbytes /= 1024
    return f"{nbytes:.3g} PiB"  # pragma: no cover


def check_record_size(
    steps: int, columns: int, *, name: str = "duration", value: object = None
) -> int:
    """Refuse a run of ``steps`` periods whose record would not fit; return its estimate [bytes].

    Raises:
        ArgumentError: naming ``name`` (``value``, default ``steps``), the periods,
            the estimate and the limit.
    """
    from ..exceptions import ArgumentError

    rows = int(steps) + 1
    estimate = rows * int(columns) * 8
    limit, source = record_limit()
    if estimate > limit:
        raise ArgumentError(
            name,
            steps if value is None else value,
            f"a run whose record fits in memory: {rows} periods x {columns} columns x 8 bytes "
            f"= {_size(estimate)}, over the limit of {_size(limit)} ({source}); "
            "shorten the run or lengthen dt",
        )
    return estimate
