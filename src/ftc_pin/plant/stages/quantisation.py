"""Encoder resolution: positions rounded to the nearest multiple of ``resolution`` [rad]."""

from __future__ import annotations

import numpy as np

from ..._jit import jit
from .base import MeasurementStage, per_joint

__all__ = ["Quantisation", "quantise"]


class Quantisation(MeasurementStage):
    """Rounds q per joint (resolution 0: that joint untouched)."""

    def __init__(self, resolution: np.ndarray) -> None:
        self.res = np.asarray(resolution, dtype=float)

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = np.empty_like(q)
        res = per_joint(self.res, q)
        quantise(q, res, out)
        return out, v


@jit
def quantise(q, res, out):
    """out = round(q / res) res (half to even) where res > 0, else q."""
    for i in range(q.shape[0]):
        r = res[i]
        out[i] = np.rint(q[i] / r) * r if r > 0.0 else q[i]
