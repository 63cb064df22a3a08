"""The simulated robot: the plant, its engine, actuators, sensors and physical faults.

Per period [t_k, t_k + dt), :meth:`SimulatedRobot.read` records the true state
and returns what the sensors report (noise, quantisation, velocity estimate,
sensor faults, delay; :mod:`ftc_pin.plant.sensors`), and
:meth:`SimulatedRobot.write` turns the wire command into the applied torque
(delay, command dropout, rate limit, lag, saturation, then the actuator faults;
:mod:`ftc_pin.plant.actuators`) and integrates the *true* arm under it, the
disturbance and the friction over the period (:mod:`ftc_pin.plant.engine`).

A state that is not finite or runs away stops the run with
:class:`~ftc_pin.exceptions.DivergenceError` (time, step, joint).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from .._guards import below, both_below
from ..disturbances import Disturbance
from ..exceptions import DivergenceError, FaultError, FtcPinError, GainError
from ..faults.actuator import ActuatorFault
from ..faults.sensor import SensorFault
from ..plant.actuators import Actuators, drive_stages
from ..plant.engine import ENGINES, Engine, PinocchioEngine, check_substeps
from ..plant.integrators import INTEGRATORS, Integrator
from ..plant.sensors import Sensors, sensor_stages
from ..plant.stages import ActuationStage, ActuatorFaults, JointLock, MeasurementStage
from ..robot.model import Robot
from .base import Measurement, RobotBackend

__all__ = ["SimulatedRobot", "positive_number"]


def _check_plant(robot: Robot, plant: Robot) -> None:
    if not isinstance(plant, Robot):
        raise GainError(
            "plant", plant, "a Robot (the true arm), e.g. from ftc_pin.plant.make_plant"
        )
    if plant.joint_names != robot.joint_names:
        only_model = [j for j in robot.joint_names if j not in plant.joint_names]
        only_plant = [j for j in plant.joint_names if j not in robot.joint_names]
        detail = (
            f"only in the model: {only_model}; only in the plant: {only_plant}"
            if only_model or only_plant
            else "the same joints in another order"
        )
        raise FaultError(
            f"the plant {plant.name!r} and the controller's model {robot.name!r} must have the "
            f"same joints in the same order: {detail}"
        )


def _make_engine(
    engine: str | Engine,
    plant: Robot,
    disturbance: Disturbance | None,
    substeps: int,
    integrator: Integrator,
) -> Engine:
    if isinstance(engine, Engine):
        return engine
    if engine == "pinocchio":
        return PinocchioEngine(plant, disturbance, substeps, integrator)
    if engine == "mujoco":
        from ..plant.mujoco import MujocoEngine

        return MujocoEngine(plant, disturbance, substeps, integrator)
    raise GainError("engine", engine, f"one of {', '.join(ENGINES)} or an Engine")


def positive_number(name: str, value: object, expected: str) -> float:
    """``value`` as a finite float > 0, or a :class:`GainError` naming it."""
    if isinstance(value, bool):
        raise GainError(name, value, expected)
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GainError(name, value, expected) from None
    if not (math.isfinite(x) and x > 0):
        raise GainError(name, value, expected)
    return x


class SimulatedRobot(RobotBackend):
    """The true arm in simulation, behind the same seam as a robot.

    Args:
        robot: the arm as the controller knows it (joint names and order).
        dt: control period [s]; steps: periods in the run (the last write is not integrated).
        plant: the true arm (default ``robot``); same joints in the same order.
        faults: physical faults: actuator faults (after the actuators' own
            stages), command dropouts (before them), locked joints, sensor faults.
        disturbance: tau_d(t, q, v), added to the applied torque.
        q0, v0: initial true state (zeros by default).
        integrator, substeps, engine: the plant engine's settings.
        actuators, sensors: the drive and sensor stages (default: ideal).
        max_velocity: ||v|| above which the run counts as diverged [rad/s].
        robot_gravity: the robot adds gravity to the wire command itself, as a
            Franka does: g(q) of ``robot`` (its own model, not the plant's) at
            the measured position, so that the loop sends the controller's
            torque minus it (:attr:`Measurement.tau_robot`) and the command
            filter and the reflexes see the wire torque, as on the robot.
        actuation_stages, measurement_stages: stages of your own
            (:mod:`ftc_pin.plant.stages`), run after the built-in ones of each path;
            the flags a stage records reach the result (``extras`` for a new name).
    """

    kind = "simulated"
    accepts_locks = True

    def __init__(
        self,
        robot: Robot,
        dt: float,
        steps: int,
        *,
        plant: Robot | None = None,
        faults: Sequence[ActuatorFault | SensorFault] = (),
        disturbance: Disturbance | None = None,
        q0: np.ndarray | None = None,
        v0: np.ndarray | None = None,
        integrator: Integrator = "rk4",
        substeps: int = 1,
        engine: str | Engine = "pinocchio",
        actuators: Actuators | None = None,
        sensors: Sensors | None = None,
        max_velocity: float | None = None,
        robot_gravity: bool = False,
        actuation_stages: Sequence[ActuationStage] = (),
        measurement_stages: Sequence[MeasurementStage] = (),
    ) -> None:
        if not isinstance(robot, Robot):
            raise GainError("robot", robot, "a Robot from ftc_pin.load_robot")
        n = robot.nv
        if integrator not in INTEGRATORS:
            raise GainError("integrator", integrator, "'rk4' or 'semi_implicit_euler'")
        substeps = check_substeps(substeps, steps)
        if disturbance is not None and not callable(disturbance):
            raise FaultError(f"disturbance = {disturbance!r}: expected a Disturbance")
        plant = robot if plant is None else plant
        if plant is not robot:
            _check_plant(robot, plant)
        if actuators is not None and not isinstance(actuators, Actuators):
            raise GainError("actuators", actuators, "an ftc_pin.plant.Actuators")
        if sensors is not None and not isinstance(sensors, Sensors):
            raise GainError("sensors", sensors, "an ftc_pin.plant.Sensors")
        bound: list[tuple[ActuatorFault, int]] = []
        sensed: list[tuple[SensorFault, int]] = []
        for f in faults:
            if not isinstance(f, (ActuatorFault, SensorFault)):
                raise FaultError(f"faults must be ActuatorFault or SensorFault objects, got {f!r}")
            try:
                i = robot.joint_index(f.joint)
            except FtcPinError as exc:
                raise FaultError(f"fault {f!r}: {exc}") from None
            (bound if isinstance(f, ActuatorFault) else sensed).append((f, i))  # type: ignore[arg-type]
        lockers = [(f, i) for f, i in bound if type(f).locks is not ActuatorFault.locks]
        holders = [(f, i) for f, i in bound if type(f).holds is not ActuatorFault.holds]
        if max_velocity is None:
            finite = robot.velocity_limit[np.isfinite(robot.velocity_limit)]
            max_velocity = max(1000.0, 100.0 * float(finite.max())) if finite.size else 1000.0
        vmax = positive_number("max_velocity", max_velocity, "a speed > 0 rad/s")
        self._vmax2, self._qmax2 = vmax * vmax, 1e12
        self._vmax = vmax

        self._q0 = np.zeros(n) if q0 is None else robot.check_vector("q0", q0).copy()
        self._v0 = np.zeros(n) if v0 is None else robot.check_vector("v0", v0).copy()
        outside = plant.check_within_limits("q0", self._q0)
        if outside:
            warnings.warn(
                "; ".join(outside) + ". The plant does not enforce joint position limits: "
                "SimulationResult.limit_violation() reports how far a run goes past them",
                UserWarning,
                stacklevel=3,
            )
        # the actuation path: the drive's stages (with the dropouts), the faults, the locks
        drive = actuators or Actuators()
        stages: list[ActuationStage] = []
        if not drive.ideal or holders:
            stages += drive_stages(drive, n, dt, plant.effort_limit, holders or None, steps=steps)
        if bound:
            stages.append(ActuatorFaults(n, bound))
        if lockers:
            stages.append(JointLock(n, lockers))
        for st in actuation_stages:
            if not isinstance(st, ActuationStage):
                raise GainError("actuation_stages", st, "ActuationStage objects")
            stages.append(st)
        #: the stages on the actuation path, in order (:mod:`ftc_pin.plant.stages`)
        self.actuation = tuple(stages)
        self._lock_stages = tuple(s for s in stages if isinstance(s, JointLock))
        # the measurement path
        reads = (sensors is not None and not sensors.ideal) or bool(sensed)
        #: the stages on the measurement path, in order
        measured = (
            list(sensor_stages(sensors or Sensors(), sensed, n, dt, steps=steps)) if reads else []
        )
        for st in measurement_stages:
            if not isinstance(st, MeasurementStage):
                raise GainError("measurement_stages", st, "MeasurementStage objects")
            measured.append(st)
        self.measurement = tuple(measured)
        #: whether read() returns the true state itself (ideal sensors, no sensor fault)
        self.measures_truth = not self.measurement
        if not isinstance(robot_gravity, bool):
            raise GainError("robot_gravity", robot_gravity, "True or False")
        #: whether the robot adds its own model's gravity to the wire command
        self.robot_gravity = robot_gravity
        self._G = np.zeros((steps + 1, n)) if robot_gravity else None
        self._gdata = robot.model.createData()  # the robot's own model, its own data
        self.engine = _make_engine(engine, plant, disturbance, substeps, integrator)
        if isinstance(self.engine, PinocchioEngine):
            self.engine.check_step(self._q0, dt)
        self.robot, self.plant, self.dt, self.steps = robot, plant, float(dt), int(steps)
        self.actuators = actuators or Actuators()
        self.sensors = sensors or Sensors()
        self.faults = tuple(faults)
        self.substeps, self.integrator = substeps, integrator
        self.joint_names = robot.joint_names
        self.name = f"simulated {plant.name}"
        N1 = self.steps + 1
        self._Q = np.empty((N1, n))
        self._V = np.empty((N1, n))
        self._TA = np.empty((N1, n))
        # what the stages record, by name: the result's fields or extras
        names = {"fault_active", "saturated", "rate_limited"}
        for st in self.actuation:
            names.update(st.records)
        self._flags = {name: np.zeros((N1, n), dtype=bool) for name in sorted(names)}
        count = {name: sum(name in st.records for st in self.actuation) for name in names}
        #: (stage, flag, where it is recorded, whether another stage records it too)
        self._plan = tuple(
            (st, name, self._flags[name], count[name] > 1)
            for st in self.actuation
            for name in st.records
        )

    def current_position(self) -> np.ndarray:
        return self._q0.copy()

    def start(self) -> None:
        """Back to q0, v0 and fresh drive and sensor states."""
        self._q, self._v, self._k = self._q0, self._v0, 0
        for st in (*self.actuation, *self.measurement):
            st.reset()
        for arr in self._flags.values():
            arr[:] = False

    def read(self) -> Measurement:
        k, q, v = self._k, self._q, self._v
        tk = k * self.dt
        self._Q[k] = q
        self._V[k] = v
        if self.measurement:
            q, v = q.copy(), v.copy()
            for st in self.measurement:
                q, v = st.step(tk, q, v)
        if self._G is not None:
            g = pin.computeGeneralizedGravity(
                self.robot.model, self._gdata, self.robot.configuration(q)
            ).copy()
            self._G[k] = g
            return Measurement(k, tk, q, v, tau_robot=g)
        return Measurement(k, tk, q, v)

    def write(self, tau: np.ndarray, *, last: bool = False) -> None:
        k = self._k
        tk = k * self.dt
        if self._G is not None:
            tau = tau + self._G[k]  # the robot adds its gravity to what arrived
        tau_a = tau
        for st in self.actuation:
            tau_a = st.step(tk, tau_a)
        if tau_a is tau:
            tau_a = tau.copy()
        for st, name, record, shared in self._plan:
            if shared:
                row = record[k]
                row |= st.flags[name]
            else:
                record[k] = st.flags[name]
        self._TA[k] = tau_a
        if last:
            return
        v = self._v
        lock = None
        for st in self._lock_stages:
            mask = st.locks(tk)
            if mask is not None:
                lock = mask if lock is None else lock | mask
        if lock is not None:
            v = v.copy()
            v[lock] = 0.0  # the joint is caught and held
        q, v = self.engine.advance(tk, self._q, v, tau_a, self.dt, lock)
        if not both_below(q, self._qmax2, v, self._vmax2):  # also False for NaN
            names = self.joint_names
            if not below(v, self._vmax2):  # the guard's own test: the same verdict
                raise DivergenceError.first(names, k + 1, tk + self.dt, "v", v, self._vmax)
            raise DivergenceError.first(names, k + 1, tk + self.dt, "q", q, 1e6)
        self._q, self._v, self._k = q, v, k + 1

    def stop(self) -> np.ndarray | None:
        """The drive holds what it applied last over the period that tripped (not integrated)."""
        k = self._k
        self._TA[k] = self._TA[k - 1] if k else 0.0
        return None

    def close(self) -> None:
        self.engine.close()

    def signals(self, rows: int) -> dict[str, np.ndarray]:
        out = {"q": self._Q, "v": self._V, "tau_applied": self._TA, **self._flags}
        if rows < self.steps + 1:
            out = {key: arr[:rows] for key, arr in out.items()}
        return out

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "plant": self.plant.name,
            "engine": self.engine.name,
            "actuators": repr(self.actuators),
            "sensors": repr(self.sensors),
            "faults": [repr(f) for f in self.faults],
        }
