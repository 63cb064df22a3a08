"""ftc_pin: fault-tolerant control of robot manipulators, on Pinocchio.

The package follows the data flow, one home per stage:

- :mod:`ftc_pin.robot`: a URDF becomes a :class:`Robot` (pre-check, Pinocchio model, loading);
- :mod:`ftc_pin.control`: controllers (:class:`Controller` is the base to extend), the
  adaptive DSMC law (:mod:`ftc_pin.control.law`, its only implementation), gains, baselines;
- :mod:`ftc_pin.references`, :mod:`ftc_pin.disturbances`: what the arm tracks and what
  pushes it;
- :mod:`ftc_pin.faults`: stages on the actuation path between controller and plant, and
  sensor faults on the way back;
- :mod:`ftc_pin.plant`: the true arm (payloads, perturbations), actuators, sensors, presets,
  MuJoCo;
- :mod:`ftc_pin.backends`: what a loop drives: :class:`SimulatedRobot` (the plant) or
  :class:`FrankaRobot` (a Franka through pylibfranka), behind :class:`RobotBackend`;
- :mod:`ftc_pin.runtime`: the control loop's tick (reference, controller, command faults,
  the safety layer, the recorder) and its timing;
- :mod:`ftc_pin.sim`: :func:`simulate` (the loop on a simulated robot), the
  :class:`SimulationResult`, its log on disk, and :class:`Scenario`, the one description
  of a run; :func:`run` (:mod:`ftc_pin.experiment`) drives any backend;
- :mod:`ftc_pin.active`: any controller with the momentum observer fed forward;
- :mod:`ftc_pin.analysis`: metrics (pure functions of arrays), feasibility, statistics;
  :mod:`ftc_pin.plots`: figures;
- :mod:`ftc_pin.diagnosis`: the momentum observer, detection, isolation, estimation
  (:func:`diagnose` turns a result into a :class:`Diagnosis`);
- :mod:`ftc_pin.viewer`: MeshCat replays;
- :mod:`ftc_pin.studies`: the paper's reproduction, the Panda example, campaigns, the
  runner; :mod:`ftc_pin.cli` on top.

The names below are the public surface; the extension points are the base
classes :class:`Controller`, :class:`ActuatorFault`, :class:`Schedule`,
:class:`Reference` and :class:`Disturbance`.
"""

from .active import ObserverCompensated
from .backends.base import Measurement, RobotBackend
from .backends.franka import FrankaRobot
from .backends.simulated import SimulatedRobot
from .control.base import Controller
from .control.baselines import ComputedTorquePD, CTCGains, SlidingModeControl, SMCGains
from .control.dsmc import AdaptiveDSMC, DSMCOptions, FixedDSMC
from .control.gains import DSMCGains
from .control.pid import ComputedTorquePID, PIDGains
from .control.supertwisting import STAGains, SuperTwistingSMC
from .diagnosis.detect import Diagnosis, diagnose
from .diagnosis.observer import MomentumObserver
from .disturbances import (
    Disturbance,
    DisturbanceSum,
    FunctionDisturbance,
    SigmoidFriction,
    SinusoidalVelocityDisturbance,
)
from .exceptions import (
    CampaignError,
    DimensionError,
    DivergenceError,
    FaultError,
    FtcPinError,
    GainError,
    JointNotFoundError,
    NonFiniteError,
    ReflexError,
    RobotError,
    UnsupportedJointError,
    UrdfError,
)
from .experiment import run
from .faults.actuator import (
    ActuatorFault,
    BiasActuator,
    LockedJoint,
    LossOfEffectiveness,
    StuckActuator,
)
from .faults.schedules import Intermittent, Ramp, Schedule, Step
from .faults.spec import make_fault
from .references import MinimumJerk, MinimumJerkPath, Reference, Sinusoid
from .robot.loading import load_robot
from .robot.model import Robot
from .runtime.safety import SafetyLimits
from .sim.log import load_result, save_result
from .sim.loop import simulate
from .sim.result import SimulationResult
from .sim.scenario import Scenario

__version__ = "0.3.0.dev0"

__all__ = [
    "ActuatorFault",
    "AdaptiveDSMC",
    "BiasActuator",
    "CTCGains",
    "CampaignError",
    "Diagnosis",
    "MomentumObserver",
    "ObserverCompensated",
    "ComputedTorquePD",
    "ComputedTorquePID",
    "Controller",
    "DSMCGains",
    "DSMCOptions",
    "DimensionError",
    "Disturbance",
    "DisturbanceSum",
    "DivergenceError",
    "FaultError",
    "FixedDSMC",
    "FtcPinError",
    "FunctionDisturbance",
    "GainError",
    "Intermittent",
    "JointNotFoundError",
    "LockedJoint",
    "LossOfEffectiveness",
    "MinimumJerk",
    "MinimumJerkPath",
    "NonFiniteError",
    "PIDGains",
    "Ramp",
    "Reference",
    "Robot",
    "SMCGains",
    "STAGains",
    "Scenario",
    "Schedule",
    "SimulationResult",
    "Sinusoid",
    "SigmoidFriction",
    "SinusoidalVelocityDisturbance",
    "SlidingModeControl",
    "Step",
    "StuckActuator",
    "SuperTwistingSMC",
    "UnsupportedJointError",
    "UrdfError",
    "FrankaRobot",
    "Measurement",
    "ReflexError",
    "RobotBackend",
    "RobotError",
    "SafetyLimits",
    "SimulatedRobot",
    "__version__",
    "load_robot",
    "load_result",
    "diagnose",
    "make_fault",
    "run",
    "save_result",
    "simulate",
]
