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
- :class:`LockedJoint` (the joint is held in place by the plant),
- :class:`CommandDropout` (the drive holds its last command; a communication fault).

Sensor faults, on the way back from the plant, are in :mod:`ftc_pin.faults.sensor`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import FaultError
from .schedules import Schedule, Step, _finite

__all__ = [
    "ActuatorFault",
    "BiasActuator",
    "CommandDropout",
    "LockedJoint",
    "LossOfEffectiveness",
    "StuckActuator",
]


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

    def holds(self, t: float) -> bool:
        """Whether the drive holds its last command at time ``t`` (only CommandDropout)."""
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
        if isinstance(self.factor, (bool, np.bool_)):  # float(True) would be a healthy 1.0
            raise FaultError(
                f"loss-of-effectiveness factor = {self.factor!r} on joint {self.joint!r}: "
                "expected a number in (0, 1], not a boolean"
            )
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


@dataclass(frozen=True)
class CommandDropout(ActuatorFault):
    """The drive receives no new command while the fault acts and holds the last one it got.

    A communication fault (a lost bus frame, a stalled real-time loop) on the
    command path, before the drive's own dynamics: see
    :mod:`ftc_pin.plant.actuators` for where it sits. Give it a
    :class:`~ftc_pin.faults.schedules.Window` schedule for a dropout that ends.
    """

    def apply(self, t: float, index: int, tau: np.ndarray) -> None:
        return None

    def holds(self, t: float) -> bool:
        """Whether the drive holds its last command at time ``t``."""
        return self.schedule.activation(t) > 0.0
