"""Confidence intervals for the benchmark's rates and medians: the seeded percentile bootstrap."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..exceptions import GainError

__all__ = ["Estimate", "bootstrap"]


@dataclass(frozen=True)
class Estimate:
    """A statistic with its bootstrap confidence interval.

    Attributes:
        value: the statistic on the sample.
        low, high: the interval's ends.
        n: sample size.
        level: the interval's confidence level (e.g. 0.95).
    """

    value: float
    low: float
    high: float
    n: int
    level: float

    def __str__(self) -> str:
        return f"{self.value:.3g} [{self.low:.3g}, {self.high:.3g}]"


def bootstrap(
    x: np.ndarray,
    statistic: Callable[[np.ndarray], float] = np.mean,
    *,
    level: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> Estimate:
    """The percentile bootstrap interval of ``statistic`` over the sample ``x`` (seeded).

    For a 0/1 sample and the mean this is the interval of a rate. A sample of
    size 0 gives NaN; all-equal samples give a zero-width interval (the
    bootstrap cannot see variation the sample does not have: read it with n).
    """
    if not 0.0 < level < 1.0:
        raise GainError("level", level, "a confidence level in (0, 1)")
    x = np.asarray(x, dtype=float)
    n = int(x.size)
    if n == 0:
        return Estimate(float("nan"), float("nan"), float("nan"), 0, level)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(int(resamples), n))
    stats = np.array([statistic(x[row]) for row in idx])
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(stats, [a, 1.0 - a])
    return Estimate(float(statistic(x)), float(lo), float(hi), n, level)
