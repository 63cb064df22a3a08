"""Sensor faults: maps from the true reading of a joint to what the controller receives.

They sit on the way back from the plant, after the sensor's noise and
quantization (:mod:`ftc_pin.plant.sensors`), and change only the measured
signals: the plant and every metric keep the true state. Give them a
:class:`~ftc_pin.faults.schedules.Window` schedule for a fault that ends
(onset, duration, recovery).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from ..exceptions import FaultError
from .schedules import Schedule, Step, _finite

__all__ = ["SensorBias", "SensorDrift", "SensorDropout", "SensorFault", "SensorFreeze"]

Signal = Literal["position", "velocity"]
_SIGNALS = ("position", "velocity")


@dataclass(frozen=True)
class SensorFault:
    """Base class: a fault on one joint's ``signal`` (``"position"`` or ``"velocity"``)."""

    joint: int | str
    schedule: Schedule = field(default_factory=Step)
    signal: Signal = "position"

    def __post_init__(self) -> None:
        if not isinstance(self.joint, (int, str)) or isinstance(self.joint, bool):
            raise FaultError(f"joint = {self.joint!r}: expected a joint name or index")
        if not isinstance(self.schedule, Schedule):
            raise FaultError(f"schedule = {self.schedule!r}: expected a Schedule (e.g. Window)")
        if self.signal not in _SIGNALS:
            raise FaultError(f"signal = {self.signal!r}: expected 'position' or 'velocity'")

    @property
    def onset(self) -> float:
        return self.schedule.onset

    def active(self, t: float) -> bool:
        """Whether the fault acts at time ``t`` [s]."""
        return self.schedule.activation(t) > 0.0

    def reading(self, t: float, value: float, held: float) -> float:
        """What the sensor reports at ``t`` for the true-plus-noise ``value``.

        ``held`` is the last value the sensor reported. Subclasses override it;
        the base reports ``value``.
        """
        return value


@dataclass(frozen=True)
class SensorBias(SensorFault):
    """A constant offset ``bias`` [rad or rad/s] on the reading while active."""

    bias: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "bias", _finite("SensorBias.bias", self.bias))

    def reading(self, t: float, value: float, held: float) -> float:
        return value + self.bias if self.active(t) else value


@dataclass(frozen=True)
class SensorDrift(SensorFault):
    """An offset growing at ``rate`` [rad/s or rad/s^2] from the onset while active."""

    rate: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "rate", _finite("SensorDrift.rate", self.rate))

    def reading(self, t: float, value: float, held: float) -> float:
        return value + self.rate * (t - self.onset) if self.active(t) else value


@dataclass(frozen=True)
class SensorFreeze(SensorFault):
    """A stuck reading: the sensor repeats the value it had at the onset while active."""

    def reading(self, t: float, value: float, held: float) -> float:
        return held if self.active(t) else value


@dataclass(frozen=True)
class SensorDropout(SensorFault):
    """No new sample of the joint (position and velocity) while active: the last is held.

    ``signal`` is ignored: a dropped sample loses both readings of the joint.
    """

    def reading(self, t: float, value: float, held: float) -> float:
        return held if self.active(t) else value
