"""Rate limit: the command changes by at most ``rate dt`` per period (a drive's own limit)."""

from __future__ import annotations

import numpy as np

from ..._jit import jit
from .base import ActuationStage, per_joint

__all__ = ["RateLimit", "clip", "rate_limit"]


class RateLimit(ActuationStage):
    """Clamps the change per period to ``step`` [N m] per joint; flags ``rate_limited``."""

    records = ("rate_limited",)

    def __init__(self, step: np.ndarray) -> None:
        super().__init__()
        self.rate = np.asarray(step, dtype=float)
        self.reset()

    def reset(self) -> None:
        self._prev: np.ndarray | None = None
        self.flags = {"rate_limited": np.zeros(self.rate.shape, dtype=bool)}

    def step(self, t: float, u: np.ndarray) -> np.ndarray:
        prev = u if self._prev is None else self._prev
        out = np.empty_like(u)
        flag = np.empty(u.shape, dtype=bool)
        rate = per_joint(self.rate, u)
        rate_limit(u, prev, rate, out, flag)
        self.flags = {"rate_limited": flag}
        self._prev = out
        return out


@jit
def rate_limit(u, prev, rate, out, flag):
    """out = np.clip(u, prev - rate, prev + rate); flag: (u < lo) | (u > hi)."""
    for i in range(u.shape[0]):
        lo = prev[i] - rate[i]
        hi = prev[i] + rate[i]
        x = u[i]
        out[i] = clip(x, lo, hi)
        flag[i] = x < lo or x > hi


@jit
def clip(x, lo, hi):
    """numpy's clip of one float: min(max(x, lo), hi), a NaN operand first (signed zeros too).

    numpy's float max(a, b) is a if a is NaN, else (a if a > b else b); its min alike.
    """
    m = x if (x != x or x > lo) else lo
    return m if (m != m or m < hi) else hi
