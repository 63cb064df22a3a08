"""Saturation at the effort limit [N m]; flags ``saturated``."""

from __future__ import annotations

import numpy as np

from ..._jit import jit
from .base import ActuationStage, per_joint
from .rate_limit import clip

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
        limit = per_joint(self.limit, u)
        if saturate(u, limit, out, over):
            u = out
        self.flags = {"saturated": over}
        return u


@jit
def saturate(u, limit, out, over):
    """over = |u| > limit; if any, out = np.clip(u, -limit, limit); returns whether any is over.

    ``out`` may be ``u`` (in place): each joint is read before it is written.
    """
    found = False
    for i in range(u.shape[0]):
        o = abs(u[i]) > limit[i]
        over[i] = o
        found = found or o
    if found:
        for i in range(u.shape[0]):
            out[i] = clip(u[i], -limit[i], limit[i])
    return found
