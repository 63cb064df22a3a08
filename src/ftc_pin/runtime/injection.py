"""Software fault injection on the command path: a known fault, on a real robot too.

The faults act on the controller's command after the controller (and its
observer) and before the safety layer, so an FTC experiment on a robot
receives exactly the fault it declares:

- :class:`~ftc_pin.LossOfEffectiveness`, :class:`~ftc_pin.StuckActuator` and
  :class:`~ftc_pin.BiasActuator` change the joint's command as they do in the plant;
- :class:`~ftc_pin.faults.actuator.CommandDropout` holds the joint's last
  injected command while it acts.

A :class:`~ftc_pin.LockedJoint` is physical (a brake, a jam), not a command: it
is refused here with a :class:`~ftc_pin.FaultError`; give it to the simulated
robot's faults instead (``simulate(faults=...)``). On the ideal plant, a fault
on the command path and the same fault in the plant give the same run; behind
a drive with lag or delay they differ by the drive's dynamics.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..exceptions import FaultError, FtcPinError
from ..faults.actuator import ActuatorFault, CommandDropout
from ..robot.model import Robot

__all__ = ["CommandFaults"]


class CommandFaults:
    """The command-path faults of one run, bound to their joints.

    Args:
        robot: the controller's model (joint names).
        faults: actuator faults (no locks).
        target: where the command goes, for the error message ("a robot", "...").
    """

    def __init__(
        self, robot: Robot, faults: Sequence[ActuatorFault], target: str = "the command path"
    ) -> None:
        self.faults = tuple(faults)
        self._bound: list[tuple[ActuatorFault, int]] = []
        self._holders: list[tuple[ActuatorFault, int]] = []
        for f in self.faults:
            if not isinstance(f, ActuatorFault):
                raise FaultError(
                    f"command faults must be actuator faults (loss of effectiveness, stuck, "
                    f"bias, dropout), got {f!r}; sensor faults belong to the simulated robot"
                )
            if type(f).locks is not ActuatorFault.locks:
                raise FaultError(
                    f"{f!r} locks a joint, which is not a command: {target} must not receive "
                    "it. Simulate a lock with simulate(faults=[LockedJoint(...)])"
                )
            try:
                i = robot.joint_index(f.joint)
            except FtcPinError as exc:
                raise FaultError(f"fault {f!r}: {exc}") from None
            (self._holders if isinstance(f, CommandDropout) else self._bound).append((f, i))
        self.n = robot.nv
        self.reset()

    def __bool__(self) -> bool:
        return bool(self.faults)

    def reset(self) -> None:
        self._held: np.ndarray | None = None

    def apply(self, t: float, tau: np.ndarray, active: np.ndarray) -> np.ndarray:
        """The faulted command at time ``t`` (a new array); marks ``active`` joints."""
        out = tau.copy()
        for f, i in self._bound:
            f.apply(t, i, out)
            if f.active(t):
                active[i] = True
        if self._holders:
            held = self._held
            for f, i in self._holders:
                if f.holds(t) and held is not None:
                    out[i] = held[i]
                    active[i] = True
            self._held = out
        return out
