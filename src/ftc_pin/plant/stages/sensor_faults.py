"""Sensor faults (bias, drift, freeze, dropout: :mod:`ftc_pin.faults.sensor`), in order."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...faults.sensor import SensorDropout, SensorFault
from .base import MeasurementStage

__all__ = ["SensorFaults"]


class SensorFaults(MeasurementStage):
    """Each fault's ``reading`` of its joint's position or velocity (a dropout: both).

    The last reported reading (after the faults) is what a freeze or a dropout holds.
    """

    def __init__(self, faults: Sequence[tuple[SensorFault, int]]) -> None:
        self.faults = tuple(faults)
        self.reset()

    def reset(self) -> None:
        self._prev_q: np.ndarray | None = None
        self._prev_v: np.ndarray | None = None

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        held_q = q if self._prev_q is None else self._prev_q
        held_v = v if self._prev_v is None else self._prev_v
        for f, i in self.faults:
            if isinstance(f, SensorDropout) or f.signal == "position":
                q[i] = f.reading(t, float(q[i]), float(held_q[i]))
            if isinstance(f, SensorDropout) or f.signal == "velocity":
                v[i] = f.reading(t, float(v[i]), float(held_v[i]))
        self._prev_q = q
        self._prev_v = v
        return q, v
