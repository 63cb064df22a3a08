"""Confidence intervals for the benchmark's rates and medians: the seeded percentile bootstrap."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..exceptions import GainError

__all__ = ["Estimate", "Paired", "bootstrap", "paired"]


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


@dataclass(frozen=True)
class Paired:
    """Two controllers on the same runs: the exact McNemar test and the Wilcoxon signed-rank test.

    Attributes:
        n: the paired runs.
        only_a, only_b: runs that only ``a`` (only ``b``) recovered (the discordant pairs).
        p_mcnemar: the exact McNemar test's two-sided p-value (a binomial test of
            ``only_a`` among the discordant pairs at 1/2; 1 without discordant pairs).
        median_diff: the median of ``x_a - x_b`` (negative: ``a``'s errors are lower).
        p_wilcoxon: the Wilcoxon signed-rank test's two-sided p-value on ``x_a - x_b``
            (1 when every difference is zero).
    """

    n: int
    only_a: int
    only_b: int
    p_mcnemar: float
    median_diff: float
    p_wilcoxon: float


def paired(rec_a: np.ndarray, rec_b: np.ndarray, err_a: np.ndarray, err_b: np.ndarray) -> Paired:
    """The paired tests of two controllers on the same runs (recovered flags and errors)."""
    from scipy import stats

    ra, rb = np.asarray(rec_a, dtype=bool), np.asarray(rec_b, dtype=bool)
    ea, eb = np.asarray(err_a, dtype=float), np.asarray(err_b, dtype=float)
    if not (ra.shape == rb.shape == ea.shape == eb.shape) or ra.ndim != 1:
        raise GainError("paired samples", (ra.shape, rb.shape, ea.shape, eb.shape), "equal 1-D")
    only_a, only_b = int((ra & ~rb).sum()), int((rb & ~ra).sum())
    k = only_a + only_b
    p_m = float(stats.binomtest(only_a, k, 0.5).pvalue) if k else 1.0
    d = ea - eb
    if not d.size or not np.any(d != 0):
        p_w = 1.0
    else:
        p_w = float(stats.wilcoxon(ea, eb).pvalue)
    return Paired(int(ra.size), only_a, only_b, p_m, float(np.median(d)) if d.size else 0.0, p_w)
