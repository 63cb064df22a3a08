"""Velocity from the measured positions, as robot drivers make it: a filtered finite difference.

v_k = v_{k-1} + alpha (d_k - v_{k-1}), d_k = (q_k - q_{k-1}) / dt, with
alpha = 1 - exp(-2 pi f_c dt) (1: unfiltered); the first period reads the true v.
"""

from __future__ import annotations

import numpy as np

from ..._jit import jit
from .base import MeasurementStage

__all__ = ["FiniteDifferenceVelocity", "difference"]


class FiniteDifferenceVelocity(MeasurementStage):
    """Replaces v by the filtered difference of the positions it receives."""

    def __init__(self, dt: float, alpha: float = 1.0) -> None:
        self.dt, self.alpha = float(dt), float(alpha)
        self.reset()

    def reset(self) -> None:
        self._prev_q: np.ndarray | None = None
        self._filt: np.ndarray | None = None

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._prev_q is None:
            vm = v.copy()  # the first period has no difference: start from the truth
        else:
            vm = np.empty_like(v)
            difference(q, self._prev_q, self._filt, self.dt, self.alpha, vm)
        self._prev_q = q.copy()
        self._filt = vm.copy()
        return q, vm


@jit
def difference(q, prev_q, filt, dt, alpha, out):
    """out = filt + alpha ((q - prev_q) / dt - filt)."""
    for i in range(q.shape[0]):
        d = (q[i] - prev_q[i]) / dt
        out[i] = filt[i] + alpha * (d - filt[i])
