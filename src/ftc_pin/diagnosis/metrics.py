"""Diagnosis metrics: pure functions of times, joint sets and estimates.

- :func:`detection_delay`: detection time minus onset [s] (inf when undetected);
- :func:`isolation_correct`, :func:`isolation_accuracy`: the named joints are
  exactly the faulted ones;
- :func:`false_alarms`, :func:`false_alarms_per_hour`,
  :func:`false_alarm_rate_bound`: alarms in healthy operation, their rate, and
  what zero (or few) alarms in a given time support;
- :func:`estimation_error`: e^ - e;
- :func:`realised_effectiveness`: the effectiveness a run actually applied,
  from its own signals (the truth to compare e^ with).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from ..exceptions import GainError

__all__ = [
    "detection_delay",
    "estimation_error",
    "false_alarm_rate_bound",
    "false_alarms",
    "false_alarms_per_hour",
    "isolation_accuracy",
    "isolation_correct",
    "realised_effectiveness",
]


def detection_delay(detection_time: float | None, onset: float) -> float:
    """Detection time minus the fault onset [s]; ``inf`` when there was no detection.

    A detection before the onset gives a negative delay (it was a false alarm).
    """
    if detection_time is None or not math.isfinite(detection_time):
        return math.inf
    return float(detection_time) - float(onset)


def isolation_correct(named: Iterable[int | str], faulted: Iterable[int | str]) -> bool:
    """Whether the joints named by a detection are exactly the faulted ones."""
    return set(named) == set(faulted)


def isolation_accuracy(
    named: Sequence[Iterable[int | str] | None], faulted: Sequence[Iterable[int | str]]
) -> float:
    """Share of runs whose detection named exactly the faulted joints [-].

    Args:
        named: per run, the joints of its (first) detection, or None when undetected
            (counted as wrong).
        faulted: per run, the faulted joints.

    Returns:
        A fraction in [0, 1]; NaN for no runs.
    """
    if len(named) != len(faulted):
        raise GainError("named", len(named), f"one joint set per run ({len(faulted)})")
    if not named:
        return math.nan
    ok = [n is not None and isolation_correct(n, f) for n, f in zip(named, faulted)]
    return sum(ok) / len(ok)


def false_alarms(event_times: Iterable[float], onset: float | None = None) -> int:
    """Number of detections before the fault onset (all of them in a healthy run)."""
    end = math.inf if onset is None else float(onset)
    return sum(1 for t in event_times if t < end)


def false_alarms_per_hour(n_alarms: int, healthy_time: float) -> float:
    """Alarms per hour of healthy operation [1/h] from a count and the healthy time [s]."""
    if not healthy_time > 0:
        raise GainError("healthy_time", healthy_time, "a time > 0 s")
    return 3600.0 * n_alarms / float(healthy_time)


def _poisson_cdf(n: int, mu: float) -> float:
    term = math.exp(-mu)
    total = term
    for k in range(1, n + 1):
        term *= mu / k
        total += term
    return total


def false_alarm_rate_bound(n_alarms: int, hours: float, confidence: float = 0.95) -> float:
    """One-sided upper confidence bound of a Poisson alarm rate [1/h].

    The rate lambda such that seeing at most ``n_alarms`` alarms in ``hours``
    has probability 1 - ``confidence``; for zero alarms, -ln(1 - confidence) /
    hours (the "rule of three": 3.0 / hours at 95 %).
    """
    if not hours > 0:
        raise GainError("hours", hours, "a time > 0 h")
    if not 0.0 < confidence < 1.0:
        raise GainError("confidence", confidence, "a probability in (0, 1)")
    n = int(n_alarms)
    alpha = 1.0 - confidence
    if n == 0:
        return -math.log(alpha) / hours
    lo, hi = 0.0, max(10.0, 10.0 * (n + 1))
    while _poisson_cdf(n, hi) > alpha:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _poisson_cdf(n, mid) > alpha:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi) / hours


def estimation_error(estimate: float | np.ndarray, truth: float | np.ndarray) -> np.ndarray:
    """e^ - e (signed) [-]; NaN estimates stay NaN."""
    return np.asarray(estimate, dtype=float) - np.asarray(truth, dtype=float)


def realised_effectiveness(applied: np.ndarray, nominal: np.ndarray) -> float:
    """The effectiveness a joint's drive actually applied: sum a n / sum n^2 [-].

    Args:
        applied: the torque the arm received over a window [N m].
        nominal: the torque a healthy drive would have applied to the same
            commands over that window [N m].

    Returns:
        The least-squares ratio; NaN when ``nominal`` is all zero.
    """
    a = np.asarray(applied, dtype=float).ravel()
    n = np.asarray(nominal, dtype=float).ravel()
    den = float(n @ n)
    return float(a @ n) / den if den > 0 else math.nan
