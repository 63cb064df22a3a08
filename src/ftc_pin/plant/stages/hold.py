"""Command dropout: while it acts, the drive keeps the last command it received."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...faults.actuator import ActuatorFault
from .base import ActuationStage

__all__ = ["CommandHold"]


class CommandHold(ActuationStage):
    """Holds the joints whose dropout acts (``fault.holds(t)``), on ``n`` joints.

    Args:
        n: number of joints.
        holders: ``(fault, joint index)`` pairs of faults with a ``holds`` method.
    """

    records = ("fault_active",)

    def __init__(self, n: int, holders: Sequence[tuple[ActuatorFault, int]] = ()) -> None:
        super().__init__()
        self.n = n
        self.holders = tuple(holders)
        self.reset()

    def reset(self) -> None:
        self._last: np.ndarray | None = None
        self.flags = {"fault_active": np.zeros(self.n, dtype=bool)}

    def mask(self, t: float) -> np.ndarray | None:
        """The joints held at ``t`` (None when there are no holders)."""
        if not self.holders:
            return None
        hold = np.zeros(self.n, dtype=bool)
        for f, i in self.holders:
            if f.holds(t):
                hold[i] = True
        return hold

    def apply(self, u: np.ndarray, hold: np.ndarray | None) -> np.ndarray:
        """``u`` with the ``hold`` joints at the last command received."""
        if hold is not None and self._last is not None:
            u = np.where(hold, self._last, u)
        self._last = u
        return u

    def step(self, t: float, u: np.ndarray) -> np.ndarray:
        hold = self.mask(t)
        self.flags = {"fault_active": hold if hold is not None else np.zeros(self.n, dtype=bool)}
        return self.apply(u, hold)
