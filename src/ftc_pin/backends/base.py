"""The robot seam: what a control loop needs from an arm, simulated or real.

A backend is started, then read and written once per control period:

    backend.start()
    for k in range(steps + 1):
        m = backend.read()                     # a Measurement of period k
        backend.write(loop.step(m), last=...)  # the wire torque for [t_k, t_k + dt)
    backend.close()

Two backends ship: :class:`~ftc_pin.backends.simulated.SimulatedRobot` (the
plant, its engines, actuators and sensors) and
:class:`~ftc_pin.backends.franka.FrankaRobot` (a Franka through pylibfranka).
Another arm is one file: subclass :class:`RobotBackend` and implement
:meth:`~RobotBackend.start`, :meth:`~RobotBackend.read`, :meth:`~RobotBackend.write`
and :meth:`~RobotBackend.stop` (``docs/robot.md``, "Adding a backend").
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Measurement", "RobotBackend"]


@dataclass(slots=True, eq=False)
class Measurement:
    """What the robot reports at one control period, in the controller's joint order.

    Attributes:
        k: the period's index since the start.
        t: the robot's clock [s] since the start (k dt in simulation; on a
            robot, its own time, which jumps when periods are missed).
        q, v: measured joint positions [rad] and velocities [rad/s].
        tau_J: measured joint torques [N m] (None where there is no torque sensor).
        tau_robot: the torque the robot adds to the wire command itself (a
            Franka's gravity), which the wire command excludes; None: nothing.
    """

    k: int
    t: float
    q: np.ndarray
    v: np.ndarray
    tau_J: np.ndarray | None = None
    tau_robot: np.ndarray | None = None


class RobotBackend(ABC):
    """An arm the control loop drives: a simulation or a robot.

    Attributes:
        name: a label for logs and results (``"simulated panda"``, ``"franka@172.16.0.2"``).
        kind: ``"simulated"`` or ``"hardware"``.
        joint_names: the joints in the controller's order.
        dt: the control period [s].
        accepts_locks: whether a :class:`~ftc_pin.LockedJoint` fault can be
            injected (only in simulation: a robot's brakes are not ours to drive).
        initial_command: the wire command the robot holds before the first period
            (the safety layer's rate limit starts from it; None: the first command).
    """

    name: str = "robot"
    kind: str = "hardware"
    accepts_locks: bool = False
    joint_names: tuple[str, ...] = ()
    dt: float = 1e-3
    initial_command: np.ndarray | None = None

    @abstractmethod
    def start(self) -> None:
        """Connect and enter torque control; the next :meth:`read` is period 0."""

    @abstractmethod
    def read(self) -> Measurement:
        """Block until the next period's measurement and return it."""

    @abstractmethod
    def write(self, tau: np.ndarray, *, last: bool = False) -> None:
        """Send the wire torque [N m] of the current period (``last``: end the motion with it)."""

    @abstractmethod
    def stop(self) -> np.ndarray | None:
        """End the motion safely now (after a trip or an error); idempotent.

        Hold the last command sent (a jump to zero would break the robot's own
        torque-rate rule) and end the motion. Returns the wire command it sent
        for the current period, or None if it sent none.
        """

    def reflexes(self, exc: BaseException) -> tuple[str, ...] | None:
        """The robot's reflex names if ``exc`` is the robot ending the motion, else None."""
        return None

    def current_position(self) -> np.ndarray | None:
        """The joint positions now, in the model's order [rad], before a run (None: unknown)."""
        return None

    def close(self) -> None:  # noqa: B027 (optional: most backends hold nothing to release)
        """Release the connection or the engine (the runner calls it in every case)."""

    def signals(self, rows: int) -> dict[str, np.ndarray]:
        """What the backend recorded over the first ``rows`` periods, by result field.

        A simulation knows the true state (``"q"``, ``"v"``), the applied
        torque and its stages' flags; a robot records its own extra signals.
        The runner puts every key into the result: a stage that records more
        reaches the result without edits to the loop.
        """
        return {}

    def describe(self) -> dict[str, Any]:
        """Plain data about the arm and its software, saved with a run's log."""
        return {"name": self.name, "kind": self.kind, "joints": list(self.joint_names)}
