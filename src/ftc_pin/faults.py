"""Actuator faults: maps from commanded torque to applied torque.

A fault sits on the actuation path between the controller and the plant. It
knows its joint and its schedule, and nothing of the controller (compare
dm_control's action-noise wrapper). Faults compose: ``simulate`` applies them in
the order given.

Within the paper's guarantee (Theorem 4, E = diag(e_i), e_i in (0, 1]):

- :class:`LossOfEffectiveness` with a :class:`Step`, :class:`Ramp` or
  :class:`Intermittent` schedule.

Outside it (provided to study what the law does when its assumptions fail):

- :class:`StuckActuator` (applied torque frozen at a value),
- :class:`BiasActuator` (an additive torque offset),
- :class:`LockedJoint` (the joint is held in place by the plant).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from .exceptions import FaultError

__all__ = [
    "ActuatorFault",
    "BiasActuator",
    "Intermittent",
    "LockedJoint",
    "LossOfEffectiveness",
    "Ramp",
    "Schedule",
    "Step",
    "StuckActuator",
]


def _finite(name: str, value: float, *, minimum: float | None = None) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise FaultError(f"{name} = {value!r}: expected a number") from None
    if not math.isfinite(v):
        raise FaultError(f"{name} = {value!r}: expected a finite number")
    if minimum is not None and v < minimum:
        raise FaultError(f"{name} = {value!r}: expected a value >= {minimum}")
    return v


# ---------------------------------------------------------------- schedules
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
        stop = float(self.stop)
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


# ------------------------------------------------------------------- faults
@dataclass(frozen=True)
class ActuatorFault(ABC):
    """Base class: a fault on one joint, given by name or index, with a schedule."""

    joint: int | str
    schedule: Schedule = field(default_factory=Step)

    #: True where the paper's Theorem 4 covers the fault
    within_paper_guarantee: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.joint, (int, str)) or isinstance(self.joint, bool):
            raise FaultError(f"joint = {self.joint!r}: expected a joint name or index")
        if not isinstance(self.schedule, Schedule):
            raise FaultError(
                f"schedule = {self.schedule!r}: expected a Step, Ramp or Intermittent schedule"
            )

    @abstractmethod
    def apply(self, t: float, index: int, tau: np.ndarray) -> None:
        """Change the applied torque ``tau`` (in place) at time ``t`` on joint ``index``."""

    def active(self, t: float) -> bool:
        """Whether the fault acts at time ``t``."""
        return self.schedule.activation(t) > 0.0

    def locks(self, t: float) -> bool:
        """Whether the plant must hold the joint still at time ``t`` (only LockedJoint)."""
        return False

    @property
    def onset(self) -> float:
        return self.schedule.onset


@dataclass(frozen=True)
class LossOfEffectiveness(ActuatorFault):
    """Applied torque e(t) tau on the joint; e = factor when the fault is fully on.

    ``factor`` is the paper's e_i in (0, 1]; 1 changes nothing (bit for bit).
    With a ramp, e(t) = 1 - a(t) (1 - factor).
    """

    factor: float = 1.0
    within_paper_guarantee: bool = field(default=True, init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        try:
            f = float(self.factor)
        except (TypeError, ValueError):
            raise FaultError(f"factor = {self.factor!r}: expected a number in (0, 1]") from None
        if not (0.0 < f <= 1.0):
            raise FaultError(
                f"loss-of-effectiveness factor = {self.factor!r} on joint {self.joint!r}: "
                "expected a value in (0, 1] (1 = healthy; the paper's e_i)"
            )
        object.__setattr__(self, "factor", f)

    def effectiveness(self, t: float) -> float:
        """e(t) in [factor, 1]."""
        a = self.schedule.activation(t)
        if a == 0.0:
            return 1.0
        return 1.0 - a * (1.0 - self.factor)

    def apply(self, t: float, index: int, tau: np.ndarray) -> None:
        if self.factor == 1.0:
            return
        e = self.effectiveness(t)
        if e != 1.0:
            tau[index] *= e


@dataclass(frozen=True)
class StuckActuator(ActuatorFault):
    """The actuator outputs ``value`` [N m] whatever is commanded (outside the paper)."""

    value: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "value", _finite("StuckActuator.value", self.value))

    def apply(self, t: float, index: int, tau: np.ndarray) -> None:
        a = self.schedule.activation(t)
        if a:
            tau[index] = (1.0 - a) * tau[index] + a * self.value


@dataclass(frozen=True)
class BiasActuator(ActuatorFault):
    """An additive torque offset ``bias`` [N m] (outside the paper's multiplicative model)."""

    bias: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "bias", _finite("BiasActuator.bias", self.bias))

    def apply(self, t: float, index: int, tau: np.ndarray) -> None:
        a = self.schedule.activation(t)
        if a:
            tau[index] += a * self.bias


@dataclass(frozen=True)
class LockedJoint(ActuatorFault):
    """The joint is locked in place (brake, jam): its velocity is held at zero.

    The paper's e_i = 0 "lock in place" case, which its theorem excludes. The
    plant holds the joint; the applied torque on it has no effect while locked.
    """

    def apply(self, t: float, index: int, tau: np.ndarray) -> None:
        return None

    def locks(self, t: float) -> bool:
        return self.schedule.activation(t) > 0.0
