"""Encoder resolution: positions rounded to the nearest multiple of ``resolution`` [rad]."""

from __future__ import annotations

import numpy as np

from .base import MeasurementStage

__all__ = ["Quantisation"]


class Quantisation(MeasurementStage):
    """Rounds q per joint (resolution 0: that joint untouched)."""

    def __init__(self, resolution: np.ndarray) -> None:
        self.res = np.asarray(resolution, dtype=float)

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        res = self.res
        q = np.where(res > 0, np.round(q / np.where(res > 0, res, 1.0)) * res, q)
        return q, v
