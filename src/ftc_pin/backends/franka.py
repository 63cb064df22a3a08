"""A Franka (Panda or FR3) through its official client, ``pylibfranka``, in torque control.

``pylibfranka`` (``pip install 'ftc_pin[franka]'``) is libfranka's own Python
binding: ``Robot(address)``, ``start_torque_control()``, then ``readOnce()`` and
``writeOnce(Torques)`` once per millisecond. The same class drives a robot and
a simulated one that speaks the protocol (:mod:`ftc_pin.backends.franky_sim`).

- **Gravity.** The robot adds gravity to the command itself, so the backend
  sends the controller's torque minus gravity. ``gravity="model"`` (default)
  takes it from the controller's Pinocchio model at the measured q;
  ``gravity="robot"`` from the robot's own model (``Robot.load_model()``,
  ``Model.gravity(state)``), which is what the robot adds. The result's
  ``meta["gravity"]`` says which.
- **Joints.** The robot reports joints 1..7 in its order; ``joint_names``
  names the controller model's joint for each (default: the model's own
  order). The backend maps both ways, so a model whose URDF orders or names
  its joints differently works unchanged.
- **Measured state.** q, dq and tau_J each period; the robot's clock (its
  ``Duration`` since the last read) gives the time, so missed periods show.
- **Reflexes.** When the robot ends the motion with a reflex, pylibfranka
  raises ``ControlException``; :func:`ftc_pin.run` turns it into a
  :class:`~ftc_pin.exceptions.ReflexError` that names the reflexes, after
  saving the run so far.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import FaultError, GainError, RobotError
from ..robot.model import Robot
from .base import Measurement, RobotBackend

__all__ = ["FrankaRobot", "is_loopback", "reflex_names"]

_NJ = 7


def is_loopback(address: str) -> bool:
    """Whether ``address`` is a loopback address (a simulated robot on this machine)."""
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return address == "localhost"


def _client():
    try:
        import pylibfranka
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise RobotError(
            "-", f"pylibfranka is not installed ({exc}): pip install 'ftc_pin[franka]'"
        ) from None
    return pylibfranka


def reflex_names(errors: Any) -> tuple[str, ...]:
    """The names of the flags that are set in a pylibfranka ``Errors`` object."""
    if errors is None:
        return ()
    names = []
    for name in dir(errors):
        if name.startswith("_"):
            continue
        try:
            value = getattr(errors, name)
        except Exception:  # pragma: no cover - a binding quirk
            continue
        if isinstance(value, bool) and value:
            names.append(name)
    return tuple(names)


class FrankaRobot(RobotBackend):
    """A Franka in torque control at 1 kHz (module docstring).

    Args:
        address: the robot's address (``"172.16.0.2"``, or a simulated robot's 127.x.y.z).
        model: the controller's model, 7 joints (e.g. ``load_robot("panda")``,
            or the URDF the robot serves).
        joint_names: the model's joint for each of the robot's joints 1..7.
        gravity: ``"model"`` or ``"robot"``: whose gravity the wire command excludes.
        realtime: ask for real-time scheduling (libfranka's ``kEnforce``; needs a
            real-time kernel); False ignores it (``kIgnore``), for a simulated
            robot or a first trial.
        collision_thresholds: (lower, upper) joint torque thresholds [N m] for the
            robot's collision reflex (None: the robot's own setting).
    """

    kind = "hardware"
    accepts_locks = False
    dt = 1e-3

    def __init__(
        self,
        address: str,
        model: Robot,
        *,
        joint_names: Sequence[str] | None = None,
        gravity: str = "model",
        realtime: bool = False,
        collision_thresholds: tuple[Sequence[float], Sequence[float]] | None = None,
    ) -> None:
        if not isinstance(address, str) or not address:
            raise GainError("address", address, "the robot's IP address or host name")
        if not isinstance(model, Robot):
            raise GainError("model", model, "a Robot from ftc_pin.load_robot (7 joints)")
        if model.nv != _NJ:
            raise FaultError(
                f"a Franka has 7 joints; the model {model.name!r} has {model.nv}: "
                f"{', '.join(model.joint_names)} (lock the fingers with load_robot(..., "
                "locked_joints=...))"
            )
        names = tuple(model.joint_names if joint_names is None else joint_names)
        if len(names) != _NJ or len(set(names)) != _NJ:
            raise FaultError(
                f"joint_names must name 7 different joints of {model.name!r} for the robot's "
                f"joints 1..7, got {names}"
            )
        self._idx = np.array([model.joint_index(j) for j in names])
        self._identity = bool(np.all(self._idx == np.arange(_NJ)))
        if gravity not in ("model", "robot"):
            raise GainError("gravity", gravity, "'model' (the controller's) or 'robot' (its own)")
        self.address = address
        self.model = model
        self.robot_joints = names
        self.joint_names = model.joint_names
        self.gravity = gravity
        self.realtime = bool(realtime)
        self.collision_thresholds = collision_thresholds
        self.name = f"franka@{address}"
        self._data = model.model.createData()
        self._robot = None
        self._ctl = None
        self._franka_model = None
        self._finished = True
        self._last_sent: np.ndarray | None = None
        self.initial_command = np.zeros(_NJ)

    # ------------------------------------------------------------- mapping
    def _to_model(self, x: Sequence[float]) -> np.ndarray:
        a = np.asarray(x, dtype=float)
        if self._identity:
            return a.copy()
        out = np.empty(_NJ)
        out[self._idx] = a
        return out

    def _to_robot(self, x: np.ndarray) -> np.ndarray:
        return x if self._identity else x[self._idx]

    # ------------------------------------------------------------ the seam
    def connect(self):
        """Connect (without starting a motion) and return the client's Robot."""
        if self._robot is None:
            fr = _client()
            rt = fr.RealtimeConfig.kEnforce if self.realtime else fr.RealtimeConfig.kIgnore
            try:
                self._robot = fr.Robot(self.address, rt)
            except Exception as exc:
                raise RobotError(self.address, f"cannot connect: {exc}") from None
            if self.collision_thresholds is not None:
                lo, hi = (list(map(float, x)) for x in self.collision_thresholds)
                self._robot.set_collision_behavior(lo, hi, [20.0] * 6, [20.0] * 6)
            if self.gravity == "robot":
                self._franka_model = self._robot.load_model()
        return self._robot

    def current_position(self) -> np.ndarray:
        """The robot's joint positions now, in the model's order [rad] (connects if needed)."""
        state = self.connect().read_once()
        return self._to_model(state.q)

    def start(self) -> None:
        robot = self.connect()
        try:
            self._ctl = robot.start_torque_control()
        except Exception as exc:
            raise RobotError(self.address, f"cannot start torque control: {exc}") from None
        self._finished = False
        self._last_sent: np.ndarray | None = None
        self._k = 0
        self._t = 0.0

    def read(self) -> Measurement:
        state, duration = self._ctl.readOnce()
        if self._k:
            self._t += duration.to_sec()
        q = self._to_model(state.q)
        v = self._to_model(state.dq)
        tau_J = self._to_model(state.tau_J)
        if self._franka_model is not None:
            g = self._to_model(self._franka_model.gravity(state))
        else:
            g = pin.computeGeneralizedGravity(self.model.model, self._data, q).copy()
        m = Measurement(self._k, self._t, q, v, tau_J, g)
        self._k += 1
        return m

    def write(self, tau: np.ndarray, *, last: bool = False) -> None:
        fr = _client()
        cmd = fr.Torques(self._to_robot(tau).tolist())
        if last:
            cmd.motion_finished = True
        self._ctl.writeOnce(cmd)
        self._last_sent = np.array(tau, dtype=float)
        if last:
            self._finished = True

    def stop(self) -> np.ndarray | None:
        """End the motion: hold the last command sent, motion finished (the robot holds).

        Holding keeps the torque rate at zero (a jump to zero torque would be the
        very discontinuity the robot's reflex stops); gravity stays the robot's.
        """
        if self._ctl is None or self._finished:
            return None
        self._finished = True
        held = self._last_sent.copy() if self._last_sent is not None else np.zeros(_NJ)
        try:
            fr = _client()
            cmd = fr.Torques(self._to_robot(held).tolist())
            cmd.motion_finished = True
            self._ctl.writeOnce(cmd)
        except Exception:  # the robot already ended the motion (a reflex)
            return None
        return held

    def reflexes(self, exc: BaseException) -> tuple[str, ...] | None:
        """The robot's reflexes if ``exc`` is pylibfranka's ControlException, else None."""
        fr = _client()
        if not isinstance(exc, fr.ControlException):
            return None
        return self.last_errors() or ("unknown",)

    def close(self) -> None:
        self.stop()
        self._ctl = None

    def disconnect(self) -> None:
        """Drop the connection (a later :meth:`start` reconnects)."""
        self.close()
        self._robot = None
        self._franka_model = None

    def last_errors(self) -> tuple[str, ...]:
        """The robot's last motion errors (reflexes), by name."""
        if self._robot is None:
            return ()
        try:
            state = self._robot.read_once()
        except Exception:
            return ()
        return reflex_names(state.last_motion_errors) or reflex_names(state.current_errors)

    def recover(self) -> None:
        """Clear a reflex (libfranka's automatic error recovery)."""
        self.connect().automatic_error_recovery()

    def gravity_source(self) -> str:
        """Whose gravity the wire command excludes, in words."""
        if self.gravity == "robot":
            return "robot (Robot.load_model(), Model.gravity(state))"
        return f"model ({self.model.name}, Pinocchio at the measured q)"

    def describe(self) -> dict[str, Any]:
        import importlib.metadata as md

        try:
            client = md.version("pylibfranka")
        except md.PackageNotFoundError:  # pragma: no cover
            client = "unknown"
        return {
            **super().describe(),
            "address": self.address,
            "robot_joints": list(self.robot_joints),
            "gravity": self.gravity_source(),
            "pylibfranka": client,
            "realtime": self.realtime,
        }
