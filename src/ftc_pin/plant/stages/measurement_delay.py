"""Measurement delay: the controller reads the measurement taken ``steps`` periods ago."""

from __future__ import annotations

from collections import deque

import numpy as np

from .base import MeasurementStage
from .delay import delay_steps

__all__ = ["MeasurementDelay"]


class MeasurementDelay(MeasurementStage):
    """A delay line of ``steps`` periods, filled with the first reading at the first period.

    Raises:
        GainError: ``steps`` is not a whole number >= 0 or exceeds
            :data:`~ftc_pin.plant.stages.delay.MAX_DELAY_STEPS`.
    """

    def __init__(self, steps: int) -> None:
        self.steps = delay_steps("delay", steps)
        self.reset()

    def reset(self) -> None:
        self._line: deque[tuple[np.ndarray, np.ndarray]] = deque()

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self._line:
            self._line.extend((q.copy(), v.copy()) for _ in range(self.steps))
        self._line.append((q, v))
        return self._line.popleft()
