"""Saturation at the effort limit [N m]; flags ``saturated``."""

from __future__ import annotations

import numpy as np

from .base import ActuationStage

__all__ = ["Saturation"]


class Saturation(ActuationStage):
    """Clips to +-``limit`` per joint."""

    records = ("saturated",)

    def __init__(self, limit: np.ndarray) -> None:
        super().__init__()
        self.limit = np.asarray(limit, dtype=float)
        self.reset()

    def reset(self) -> None:
        self.flags = {"saturated": np.zeros(self.limit.shape, dtype=bool)}

    def step(self, t: float, u: np.ndarray) -> np.ndarray:
        over = np.abs(u) > self.limit
        self.flags = {"saturated": over}
        if over.any():
            u = np.clip(u, -self.limit, self.limit)
        return u
