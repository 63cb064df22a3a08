"""A locked joint (brake, jam): the plant holds it still; the torque on it has no effect."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...faults.actuator import ActuatorFault
from .base import ActuationStage

__all__ = ["JointLock"]


class JointLock(ActuationStage):
    """Tells the plant engine which joints ``fault.locks(t)`` holds; the torque passes through."""

    def __init__(self, n: int, lockers: Sequence[tuple[ActuatorFault, int]]) -> None:
        super().__init__()
        self.n = n
        self.lockers = tuple(lockers)

    def step(self, t: float, u: np.ndarray) -> np.ndarray:
        return u

    def locks(self, t: float) -> np.ndarray | None:
        mask = np.zeros(self.n, dtype=bool)
        for f, i in self.lockers:
            if f.locks(t):
                mask[i] = True
        return mask if mask.any() else None
