"""Fault schedules: how strongly a fault acts over time, activation(t) in [0, 1]."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..exceptions import FaultError

__all__ = ["Intermittent", "Ramp", "Schedule", "Step", "Window"]


def _finite(name: str, value: float, *, minimum: float | None = None) -> float:
    if isinstance(value, (bool, np.bool_)):  # float(True) is 1.0: a flag is not a number
        raise FaultError(f"{name} = {value!r}: expected a number, not a boolean")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise FaultError(f"{name} = {value!r}: expected a number") from None
    if not math.isfinite(v):
        raise FaultError(f"{name} = {value!r}: expected a finite number")
    if minimum is not None and v < minimum:
        raise FaultError(f"{name} = {value!r}: expected a value >= {minimum}")
    return v


class Schedule(ABC):
    """How strongly a fault acts over time: ``activation(t)`` in [0, 1]."""

    @abstractmethod
    def activation(self, t: float) -> float:
        """0 = healthy, 1 = fully faulted, at time ``t`` [s]."""

    @property
    @abstractmethod
    def onset(self) -> float:
        """First time [s] at which the activation is non-zero."""


@dataclass(frozen=True)
class Step(Schedule):
    """Fault from ``at`` [s] on (the paper: at = 10 s)."""

    at: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "at", _finite("Step.at", self.at, minimum=0.0))

    def activation(self, t: float) -> float:
        return 1.0 if t >= self.at else 0.0

    @property
    def onset(self) -> float:
        return self.at


@dataclass(frozen=True)
class Ramp(Schedule):
    """Fault growing linearly from 0 at ``start`` [s] to full over ``duration`` [s]."""

    start: float
    duration: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _finite("Ramp.start", self.start, minimum=0.0))
        d = _finite("Ramp.duration", self.duration)
        if d <= 0.0:
            raise FaultError(f"Ramp.duration = {self.duration!r}: expected a duration > 0 s")
        object.__setattr__(self, "duration", d)

    def activation(self, t: float) -> float:
        if t <= self.start:
            return 0.0
        return min(1.0, (t - self.start) / self.duration)

    @property
    def onset(self) -> float:
        return self.start


@dataclass(frozen=True)
class Intermittent(Schedule):
    """On/off fault: on for ``on`` [s], off for ``off`` [s], from ``start`` until ``stop``."""

    start: float
    on: float
    off: float
    stop: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _finite("Intermittent.start", self.start, minimum=0.0))
        for n in ("on", "off"):
            v = _finite(f"Intermittent.{n}", getattr(self, n))
            if v <= 0.0:
                raise FaultError(f"Intermittent.{n} = {v!r}: expected a duration > 0 s")
            object.__setattr__(self, n, v)
        stop = self.stop
        if isinstance(stop, bool) or not isinstance(stop, (int, float, np.integer, np.floating)):
            raise FaultError(f"Intermittent.stop = {stop!r}: expected a time > start [s] or inf")
        stop = float(stop)
        if not stop > self.start:
            raise FaultError(f"Intermittent.stop = {self.stop!r}: expected stop > start")
        object.__setattr__(self, "stop", stop)

    def activation(self, t: float) -> float:
        if t < self.start or t >= self.stop:
            return 0.0
        phase = (t - self.start) % (self.on + self.off)
        return 1.0 if phase < self.on else 0.0

    @property
    def onset(self) -> float:
        return self.start


@dataclass(frozen=True)
class Window(Schedule):
    """Fault on from ``start`` [s] for ``duration`` [s], then recovered (inf: for good)."""

    start: float
    duration: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _finite("Window.start", self.start, minimum=0.0))
        if isinstance(self.duration, (bool, np.bool_)):
            raise FaultError(
                f"Window.duration = {self.duration!r}: expected a number, not a boolean"
            )
        try:
            d = float(self.duration)
        except (TypeError, ValueError):
            raise FaultError(f"Window.duration = {self.duration!r}: expected a number") from None
        if not d > 0.0:  # also refuses NaN
            raise FaultError(f"Window.duration = {self.duration!r}: expected a duration > 0 s")
        object.__setattr__(self, "duration", d)

    def activation(self, t: float) -> float:
        return 1.0 if self.start <= t < self.start + self.duration else 0.0

    @property
    def onset(self) -> float:
        return self.start

    @property
    def end(self) -> float:
        """When the fault is over [s] (inf if it never is)."""
        return self.start + self.duration
