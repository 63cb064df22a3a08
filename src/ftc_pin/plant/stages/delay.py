"""Transport delay of the command: the drive acts on the command sent ``steps`` periods ago."""

from __future__ import annotations

from collections import deque

import numpy as np

from ...exceptions import GainError
from .base import ActuationStage

__all__ = ["MAX_DELAY_STEPS", "CommandDelay", "delay_steps"]

#: the longest delay line a stage holds [periods] (10 s at 100 kHz)
MAX_DELAY_STEPS = 1_000_000


def delay_steps(name: str, steps: object) -> int:
    """``steps`` as a delay line's length, refused past :data:`MAX_DELAY_STEPS` by ``name``."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise GainError(name, steps, "a whole number of periods >= 0")
    if steps > MAX_DELAY_STEPS:
        raise GainError(
            name, steps, f"a delay of at most {MAX_DELAY_STEPS} periods (MAX_DELAY_STEPS)"
        )
    return int(steps)


class CommandDelay(ActuationStage):
    """A delay line of ``steps`` periods, filled with the first command at the first period.

    Raises:
        GainError: ``steps`` is not a whole number >= 0 or exceeds :data:`MAX_DELAY_STEPS`.
    """

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = delay_steps("delay", steps)
        self.reset()

    def reset(self) -> None:
        self._line: deque[np.ndarray] = deque()

    def step(self, t: float, u: np.ndarray) -> np.ndarray:
        if not self._line:
            self._line.extend(u.copy() for _ in range(self.steps))
        self._line.append(u.copy())
        return self._line.popleft()
