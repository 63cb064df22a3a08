"""The actuator faults (loss of effectiveness, stuck, bias, ...), in the order given.

Each fault's ``apply`` changes its joint's torque (:mod:`ftc_pin.faults.actuator`);
a new fault of that kind is a new class there and nothing else. Flags
``fault_active`` where a fault acts (a dropout and a lock included: their
own stages do what they do).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...faults.actuator import ActuatorFault
from .base import ActuationStage

__all__ = ["ActuatorFaults"]


class ActuatorFaults(ActuationStage):
    """Applies ``(fault, joint index)`` pairs in order to a copy of the torque."""

    records = ("fault_active",)

    def __init__(self, n: int, bound: Sequence[tuple[ActuatorFault, int]]) -> None:
        super().__init__()
        self.n = n
        self.bound = tuple(bound)
        self.reset()

    def reset(self) -> None:
        self._active = np.zeros(self.n, dtype=bool)  # rewritten each period: copy to keep
        self._any = False
        self.flags = {"fault_active": self._active}

    def step(self, t: float, u: np.ndarray) -> np.ndarray:
        out = u.copy()
        active = self._active
        if self._any:
            active[:] = False
            self._any = False
        for f, i in self.bound:
            f.apply(t, i, out)
            if f.active(t):
                active[i] = True
                self._any = True
        return out
