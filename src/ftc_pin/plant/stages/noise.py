"""Encoder and velocity noise: white Gaussian, from one seeded generator (same seed, same noise)."""

from __future__ import annotations

import numpy as np

from .base import MeasurementStage

__all__ = ["SensorNoise"]


class SensorNoise(MeasurementStage):
    """q + N(0, position_noise^2), v + N(0, velocity_noise^2), drawn in that order.

    Args:
        position_noise, velocity_noise: standard deviations per joint [rad], [rad/s]
            (a zero vector draws nothing).
        seed: the generator's seed.
    """

    def __init__(self, position_noise: np.ndarray, velocity_noise: np.ndarray, seed: int) -> None:
        self.qn, self.vn, self.seed = position_noise, velocity_noise, seed
        self._noisy_q = bool(np.any(position_noise))
        self._noisy_v = bool(np.any(velocity_noise))
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._noisy_q:
            q = q + self._rng.normal(0.0, 1.0, q.shape) * self.qn
        if self._noisy_v:
            v = v + self._rng.normal(0.0, 1.0, v.shape) * self.vn
        return q, v
