"""Transport delay of the command: the drive acts on the command sent ``steps`` periods ago."""

from __future__ import annotations

import numpy as np

from .base import ActuationStage

__all__ = ["CommandDelay"]


class CommandDelay(ActuationStage):
    """A delay line of ``steps`` periods, filled with the first command at the first period."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = int(steps)
        self.reset()

    def reset(self) -> None:
        self._line: list[np.ndarray] = []

    def step(self, t: float, u: np.ndarray) -> np.ndarray:
        if not self._line:
            self._line = [u.copy() for _ in range(self.steps)]
        self._line.append(u.copy())
        return self._line.pop(0)
