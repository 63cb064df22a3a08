"""ftc_pin: fault-tolerant control of robot manipulators, on Pinocchio.

The data flow, one module each: a URDF becomes a :class:`Robot`
(:mod:`ftc_pin.robot`), which feeds a controller (:mod:`ftc_pin.controller`);
faults (:mod:`ftc_pin.faults`) sit between controller and plant; the simulator
(:mod:`ftc_pin.simulate`) integrates the plant; a result goes to
:mod:`ftc_pin.metrics` and :mod:`ftc_pin.plotting`.
"""

from .controller import AdaptiveDSMC
from .disturbances import FunctionDisturbance, SinusoidalVelocityDisturbance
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
from .faults import (
    BiasActuator,
    Intermittent,
    LockedJoint,
    LossOfEffectiveness,
    Ramp,
    Step,
    StuckActuator,
)
from .gains import DSMCGains
from .references import MinimumJerk, Sinusoid
from .robot import Robot, load_robot
from .simulate import SimulationResult, simulate

__version__ = "0.1.0"

__all__ = [
    "AdaptiveDSMC",
    "BiasActuator",
    "DSMCGains",
    "DimensionError",
    "DivergenceError",
    "FaultError",
    "FtcPinError",
    "FunctionDisturbance",
    "GainError",
    "Intermittent",
    "JointNotFoundError",
    "LockedJoint",
    "LossOfEffectiveness",
    "MinimumJerk",
    "NonFiniteError",
    "Ramp",
    "Robot",
    "SimulationResult",
    "Sinusoid",
    "SinusoidalVelocityDisturbance",
    "Step",
    "StuckActuator",
    "UnsupportedJointError",
    "UrdfError",
    "__version__",
    "load_robot",
    "simulate",
]
