"""ftc_pin: fault-tolerant control of robot manipulators, on Pinocchio.

The data flow, one module each: a URDF becomes a :class:`Robot`
(:mod:`ftc_pin.robot`), which feeds a controller (:mod:`ftc_pin.controller`);
faults (:mod:`ftc_pin.faults`) sit between controller and plant; the simulator
(:mod:`ftc_pin.simulate`) integrates the plant; a result goes to
:mod:`ftc_pin.metrics` and :mod:`ftc_pin.plotting`.
"""

from .exceptions import (
    DimensionError,
    DivergenceError,
    FaultError,
    FtcPinError,
    GainError,
    JointNotFoundError,
    NonFiniteError,
    UnsupportedJointError,
    UrdfError,
)
from .robot import Robot, load_robot

__version__ = "0.1.0"

__all__ = [
    "DimensionError",
    "DivergenceError",
    "FaultError",
    "FtcPinError",
    "GainError",
    "JointNotFoundError",
    "NonFiniteError",
    "Robot",
    "UnsupportedJointError",
    "UrdfError",
    "__version__",
    "load_robot",
]
