"""Faults on the actuation path: schedules, actuator faults, and building one from a spec."""

from .actuator import (
    ActuatorFault,
    BiasActuator,
    CommandDropout,
    LockedJoint,
    LossOfEffectiveness,
    StuckActuator,
)
from .schedules import Intermittent, Ramp, Schedule, Step, Window
from .sensor import SensorBias, SensorDrift, SensorDropout, SensorFault, SensorFreeze
from .spec import FAULT_KINDS, make_fault

__all__ = [
    "FAULT_KINDS",
    "ActuatorFault",
    "BiasActuator",
    "CommandDropout",
    "Intermittent",
    "LockedJoint",
    "LossOfEffectiveness",
    "Ramp",
    "Schedule",
    "SensorBias",
    "SensorDrift",
    "SensorDropout",
    "SensorFault",
    "SensorFreeze",
    "Step",
    "StuckActuator",
    "Window",
    "make_fault",
]
