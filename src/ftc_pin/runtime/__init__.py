"""The control loop's tick and what runs inside it, the same for a simulation and a robot.

- :mod:`.loop`: :class:`ControlLoop` (reference, controller, observer, fault
  injection, safety, recorder) and :func:`drive`;
- :mod:`.injection`: faults on the command path;
- :mod:`.safety`: the safety layer, by libfranka's rules and the URDF's limits (and
  :mod:`.audit`, the same rules over a whole recorded run);
- :mod:`.timing`: the tick's per-period timing;
- :mod:`.budget`: the memory a run's record needs, refused past a limit before allocating.
"""

from .audit import audit
from .injection import CommandFaults
from .loop import ControlLoop, Record, drive
from .safety import KMAX_TORQUE_RATE, SafetyLayer, SafetyLimits, SafetyReport, Trip
from .timing import TickTiming

__all__ = [
    "KMAX_TORQUE_RATE",
    "CommandFaults",
    "ControlLoop",
    "Record",
    "SafetyLayer",
    "SafetyLimits",
    "SafetyReport",
    "TickTiming",
    "Trip",
    "audit",
    "drive",
]
