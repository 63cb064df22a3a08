"""Measurement delay: the controller reads the measurement taken ``steps`` periods ago."""

from __future__ import annotations

import numpy as np

from .base import MeasurementStage

__all__ = ["MeasurementDelay"]


class MeasurementDelay(MeasurementStage):
    """A delay line of ``steps`` periods, filled with the first reading at the first period."""

    def __init__(self, steps: int) -> None:
        self.steps = int(steps)
        self.reset()

    def reset(self) -> None:
        self._line: list[tuple[np.ndarray, np.ndarray]] = []

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self._line:
            self._line = [(q.copy(), v.copy()) for _ in range(self.steps)]
        self._line.append((q, v))
        return self._line.pop(0)
