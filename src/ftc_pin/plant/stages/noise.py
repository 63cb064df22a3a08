"""Encoder and velocity noise: white Gaussian, from one seeded generator (same seed, same noise)."""

from __future__ import annotations

import numpy as np

from ..._jit import jit
from .base import MeasurementStage, per_joint

#: rows of draws made at once (the same stream as one draw per period)
BLOCK = 256

__all__ = ["SensorNoise", "add_noise"]


class SensorNoise(MeasurementStage):
    """q + N(0, position_noise^2), v + N(0, velocity_noise^2), drawn in that order.

    Args:
        position_noise, velocity_noise: standard deviations per joint [rad], [rad/s]
            (a zero vector draws nothing).
        seed: the generator's seed.
    """

    def __init__(self, position_noise: np.ndarray, velocity_noise: np.ndarray, seed: int) -> None:
        self.qn = np.asarray(position_noise, dtype=float)
        self.vn = np.asarray(velocity_noise, dtype=float)
        self.seed = seed
        self._noisy_q = bool(np.any(position_noise))
        self._noisy_v = bool(np.any(velocity_noise))
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._block = np.empty((0, 0))
        self._row = 0

    def _draws(self, n: int) -> np.ndarray:
        """This period's standard normal draws: q's then v's, as one draw each would give.

        Drawn :data:`BLOCK` periods at a time: numpy's generator fills an array in
        order, so the numbers are those of one draw per signal and period.
        """
        width = n * (int(self._noisy_q) + int(self._noisy_v))
        if self._row == self._block.shape[0] or self._block.shape[1] != width:
            self._block = self._rng.normal(0.0, 1.0, (BLOCK, width))
            self._row = 0
        row = self._block[self._row]
        self._row += 1
        return row

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not (self._noisy_q or self._noisy_v):
            return q, v
        n = q.shape[0]
        z = self._draws(n)
        if self._noisy_q:
            out = np.empty_like(q)
            add_noise(q, z[:n], per_joint(self.qn, q), out)
            q, z = out, z[n:]
        if self._noisy_v:
            out = np.empty_like(v)
            add_noise(v, z, per_joint(self.vn, v), out)
            v = out
        return q, v


@jit
def add_noise(x, z, sigma, out):
    """out = x + z sigma."""
    for i in range(x.shape[0]):
        out[i] = x[i] + z[i] * sigma[i]
