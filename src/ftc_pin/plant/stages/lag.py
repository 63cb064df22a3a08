"""First-order lag (motor bandwidth), discretised exactly: y_k = y_{k-1} + alpha (u_k - y_{k-1})."""

from __future__ import annotations

import numpy as np

from ..._jit import jit
from .base import ActuationStage, per_joint

__all__ = ["Lag", "lag"]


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
        out = np.empty_like(u)
        alpha = per_joint(self.alpha, u)
        lag(u, prev, alpha, out)
        self._prev = out
        return out


@jit
def lag(u, prev, alpha, out):
    """out = prev + alpha (u - prev)."""
    for i in range(u.shape[0]):
        out[i] = prev[i] + alpha[i] * (u[i] - prev[i])
