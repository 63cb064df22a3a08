"""Saturation at the effort limit [N m]; flags ``saturated``."""

from __future__ import annotations

import numpy as np

from ..._jit import jit
from .base import ActuationStage, per_joint

__all__ = ["Saturation", "saturate"]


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
        over = np.empty(u.shape, dtype=bool)
        out = np.empty_like(u)
        self.limit = limit = per_joint(self.limit, u)
        if saturate(u, limit, out, over):
            u = out
        self.flags = {"saturated": over}
        return u


@jit
def saturate(u, limit, out, over):
    """out = clip(u, -limit, limit); over: |u| > limit; returns whether any joint is over."""
    found = False
    for i in range(u.shape[0]):
        x = u[i]
        lim = limit[i]
        if x > lim:
            out[i] = lim
            over[i] = True
            found = True
        elif x < -lim:
            out[i] = -lim
            over[i] = True
            found = True
        else:
            out[i] = x
            over[i] = False
    return found
