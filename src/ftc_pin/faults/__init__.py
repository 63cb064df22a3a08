"""Faults on the actuation path: schedules, actuator faults, and building one from a spec."""

from .actuator import ActuatorFault, BiasActuator, LockedJoint, LossOfEffectiveness, StuckActuator
from .schedules import Intermittent, Ramp, Schedule, Step
from .spec import FAULT_KINDS, make_fault

__all__ = [
    "FAULT_KINDS",
    "ActuatorFault",
    "BiasActuator",
    "Intermittent",
    "LockedJoint",
    "LossOfEffectiveness",
    "Ramp",
    "Schedule",
    "Step",
    "StuckActuator",
    "make_fault",
]
