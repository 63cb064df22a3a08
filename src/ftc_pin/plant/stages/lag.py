"""First-order lag (motor bandwidth), discretised exactly: y_k = y_{k-1} + alpha (u_k - y_{k-1})."""

from __future__ import annotations

import numpy as np

from .base import ActuationStage

__all__ = ["Lag"]


class Lag(ActuationStage):
    """alpha = 1 - exp(-dt / T) per joint (1: no lag); starts at the first command."""

    def __init__(self, alpha: np.ndarray) -> None:
        super().__init__()
        self.alpha = np.asarray(alpha, dtype=float)
        self.reset()

    def reset(self) -> None:
        self._prev: np.ndarray | None = None

    def step(self, t: float, u: np.ndarray) -> np.ndarray:
        prev = u if self._prev is None else self._prev
        u = prev + self.alpha * (u - prev)
        self._prev = u
        return u
