"""Controllers: the interface, the adaptive DSMC law and its gains, the baselines, the registry."""

from .base import Controller
from .baselines import ComputedTorquePD, CTCGains, SlidingModeControl, SMCGains
from .dsmc import AdaptiveDSMC, DSMCOptions, FixedDSMC
from .gains import DSMCGains
from .pid import ComputedTorquePID, PIDGains
from .registry import CONTROLLER_KINDS, build_controller, build_gains
from .supertwisting import STAGains, SuperTwistingSMC

__all__ = [
    "CONTROLLER_KINDS",
    "CTCGains",
    "ComputedTorquePD",
    "ComputedTorquePID",
    "PIDGains",
    "STAGains",
    "SuperTwistingSMC",
    "Controller",
    "DSMCGains",
    "DSMCOptions",
    "AdaptiveDSMC",
    "FixedDSMC",
    "SMCGains",
    "SlidingModeControl",
    "build_controller",
    "build_gains",
]
