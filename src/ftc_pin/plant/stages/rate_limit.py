"""Rate limit: the command changes by at most ``rate dt`` per period (a drive's own limit)."""

from __future__ import annotations

import numpy as np

from .base import ActuationStage

__all__ = ["RateLimit"]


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
        lo, hi = prev - self.rate, prev + self.rate
        self.flags = {"rate_limited": (u < lo) | (u > hi)}
        u = np.clip(u, lo, hi)
        self._prev = u
        return u
