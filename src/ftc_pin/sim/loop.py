"""The closed loop: controller -> actuators -> plant -> sensors -> controller.

Per control period [t_k, t_k + dt):

1. the sensors read the true state (noise, quantisation, velocity estimate,
   sensor faults, delay; :mod:`ftc_pin.plant.sensors`);
2. the reference gives q_d, q_d', q_d'' at t_k;
3. the controller computes tau_cmd from the *measured* state, with its own
   model of the arm (zero-order hold);
4. the actuators turn it into the applied torque (delay, command dropout, rate
   limit, lag, saturation, then the actuator faults; :mod:`ftc_pin.plant.actuators`);
5. the plant engine integrates the *true* arm under the applied torque, the
   disturbance and the friction over the period (:mod:`ftc_pin.sim.engine`).

With the defaults (the plant is the controller's robot, ideal actuators and
sensors, the Pinocchio engine) this is the ideal loop of the paper, bit for bit.
The run stops with :class:`~ftc_pin.exceptions.DivergenceError` (time, step,
joint) as soon as a state or torque is non-finite or runs away; it never
returns NaN arrays.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
from tqdm.auto import tqdm

from .. import _jit
from ..control.base import Controller
from ..disturbances import Disturbance
from ..exceptions import DimensionError, DivergenceError, FaultError, FtcPinError, GainError
from ..faults.actuator import ActuatorFault
from ..faults.sensor import SensorFault
from ..plant.actuators import ActuatorChain, Actuators
from ..plant.sensors import SensorChain, Sensors
from ..references import Reference
from ..robot.model import Robot
from .engine import ENGINES, Engine, PinocchioEngine
from .integrators import INTEGRATORS, Integrator
from .result import SimulationResult

__all__ = ["simulate"]


def _check_state(robot: Robot, name: str, x: np.ndarray | None) -> np.ndarray:
    if x is None:
        return np.zeros(robot.nv)
    return robot.check_vector(name, x).copy()


def _positive_number(name: str, value: object, expected: str) -> float:
    if isinstance(value, bool):
        raise GainError(name, value, expected)
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GainError(name, value, expected) from None
    if not (math.isfinite(x) and x > 0):
        raise GainError(name, value, expected)
    return x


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


def simulate(
    robot: Robot,
    controller: Controller,
    reference: Reference,
    *,
    duration: float,
    dt: float,
    faults: Sequence[ActuatorFault | SensorFault] = (),
    disturbance: Disturbance | None = None,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    integrator: Integrator = "rk4",
    substeps: int = 1,
    progress: bool | None = None,
    max_velocity: float | None = None,
    plant: Robot | None = None,
    actuators: Actuators | None = None,
    sensors: Sensors | None = None,
    engine: str | Engine = "pinocchio",
) -> SimulationResult:
    """Simulate the closed loop for ``duration`` seconds at control period ``dt``.

    Args:
        robot: the arm as the controller knows it (joint names, limits); also the
            plant unless ``plant`` is given.
        controller: a :class:`~ftc_pin.Controller` (e.g. :class:`~ftc_pin.AdaptiveDSMC`)
            built with the same ``dt``; it is reset first.
        reference: gives q_d, q_d', q_d'' (e.g. ``Sinusoid.paper()``).
        duration: simulated time [s], a whole number of periods.
        dt: control period [s]; the plant step is ``dt / substeps``.
        faults: actuator faults (applied in order after the actuators' own
            stages), command dropouts, and sensor faults (applied in order after
            the sensors' noise).
        disturbance: tau_d(t, q, v), added to the applied torque.
        q0, v0: initial true state (zeros by default, as in the paper).
        integrator: ``"rk4"`` or ``"semi_implicit_euler"`` (Pinocchio engine).
        substeps: plant integration steps per control period.
        progress: show a progress bar (None: only on a terminal).
        max_velocity: speed above which the run counts as diverged [rad/s]: the
            Euclidean norm ||v|| over the joints is checked (so also every |v_i|);
            default max(1000, 100 x the largest URDF velocity limit).
        plant: the true arm, when it is not ``robot`` (a payload, other masses:
            :func:`ftc_pin.plant.make_plant`); same joints in the same order.
        actuators: :class:`~ftc_pin.plant.Actuators` (default: ideal).
        sensors: :class:`~ftc_pin.plant.Sensors` (default: ideal).
        engine: ``"pinocchio"`` (default), ``"mujoco"`` (``pip install
            'ftc_pin[mujoco]'``) or an :class:`~ftc_pin.sim.engine.Engine`.

    Returns:
        A :class:`~ftc_pin.SimulationResult`; its metrics use the true state.

    Raises:
        DivergenceError: a non-finite or runaway state or torque (time, step, joint).
        DimensionError: the controller returned a torque of the wrong size.
        FaultError: a fault names a joint that does not exist, the sizes
            disagree, or the plant's joints differ from the model's.
        GainError: a bad period, duration, integrator, substeps, max_velocity,
            actuator or sensor setting (a delay that is not whole periods names
            the nearest valid one).
    """
    if not isinstance(robot, Robot):
        raise GainError("robot", robot, "a Robot from ftc_pin.load_robot")
    n = robot.nv
    dt = _positive_number("dt", dt, "a control period > 0 s")
    duration = _positive_number("duration", duration, "a duration > 0 s")
    ctrl_dt = getattr(controller, "dt", None)
    if not callable(getattr(controller, "update", None)) or ctrl_dt is None:
        raise GainError("controller", controller, "a Controller (with dt, reset() and update())")
    if not math.isclose(ctrl_dt, dt, rel_tol=1e-12):
        raise GainError(
            "dt", dt, f"the controller's own period {controller.dt} s (build it with dt={dt})"
        )
    steps = int(round(duration / dt))
    if steps < 1 or not math.isclose(steps * dt, duration, rel_tol=1e-9, abs_tol=1e-12):
        raise GainError("duration", duration, f"a whole number of control periods dt = {dt} s")
    if integrator not in INTEGRATORS:
        raise GainError("integrator", integrator, "'rk4' or 'semi_implicit_euler'")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise GainError("substeps", substeps, "an integer >= 1")
    if not isinstance(reference, Reference):
        raise FaultError(f"reference = {reference!r}: expected a Reference (e.g. Sinusoid)")
    if getattr(reference, "n", n) != n:
        raise FaultError(
            f"the reference has {reference.n} joints; the robot {robot.name!r} has {n}"
        )
    if disturbance is not None and not callable(disturbance):
        raise FaultError(f"disturbance = {disturbance!r}: expected a Disturbance")
    plant = robot if plant is None else plant
    if plant is not robot:
        _check_plant(robot, plant)
    if actuators is not None and not isinstance(actuators, Actuators):
        raise GainError("actuators", actuators, "an ftc_pin.plant.Actuators")
    if sensors is not None and not isinstance(sensors, Sensors):
        raise GainError("sensors", sensors, "an ftc_pin.plant.Sensors")
    faults = tuple(faults)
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
    vmax = _positive_number("max_velocity", max_velocity, "a speed > 0 rad/s")
    qmax = 1e6
    vmax2, qmax2 = vmax * vmax, qmax * qmax

    q = _check_state(robot, "q0", q0)
    v = _check_state(robot, "v0", v0)
    outside = plant.check_within_limits("q0", q)
    if outside:
        warnings.warn(
            "; ".join(outside) + ". The plant does not enforce joint position limits: "
            "SimulationResult.limit_violation() reports how far a run goes past them",
            UserWarning,
            stacklevel=2,
        )

    chain = None
    if actuators is not None and (not actuators.ideal or holders):
        chain = ActuatorChain(actuators, n, dt, plant.effort_limit)
    elif holders:
        chain = ActuatorChain(Actuators(), n, dt, plant.effort_limit)
    reader = None
    if (sensors is not None and not sensors.ideal) or sensed:
        reader = SensorChain(sensors or Sensors(), sensed, n, dt)
    eng = _make_engine(engine, plant, disturbance, substeps, integrator)
    if isinstance(eng, PinocchioEngine):
        eng.check_step(q, dt)

    N1 = steps + 1
    t_arr = np.arange(N1) * dt
    Q = np.empty((N1, n))
    V = np.empty((N1, n))
    QM = np.empty((N1, n)) if reader is not None else Q
    VM = np.empty((N1, n)) if reader is not None else V
    QR, VR, AR = (
        np.ascontiguousarray(np.broadcast_to(x, (N1, n))) for x in reference.sample(t_arr)
    )
    if not (np.isfinite(QR).all() and np.isfinite(VR).all() and np.isfinite(AR).all()):
        raise FaultError("the reference is not finite over the run")
    TC = np.empty((N1, n))
    TA = np.empty((N1, n))
    FA = np.zeros((N1, n), dtype=bool)
    SAT = np.zeros((N1, n), dtype=bool)
    RATE = np.zeros((N1, n), dtype=bool)
    layout = controller.state_layout() if hasattr(controller, "state_layout") else ()
    width = sum(int(np.prod(shape)) for _, shape in layout)
    CS = np.empty((N1, width))

    controller.reset()
    chunk = max(1, steps // 200)
    bar = tqdm(
        total=steps,
        disable=(not progress) if progress is not None else None,
        unit="step",
        desc=f"simulate {robot.name}",
        leave=False,
    )
    names = robot.joint_names
    label = type(controller).__name__

    def diverged(k: int, tk: float, what: str, x: np.ndarray, limit: float) -> None:
        bad = np.flatnonzero(~np.isfinite(x) | (np.abs(x) >= limit))
        if bad.size:
            i = int(bad[0])
            reason = "not finite" if not np.isfinite(x[i]) else f"|{what}| >= {limit:g}"
        else:  # no single entry is past the limit, but the vector's norm is
            i = int(np.argmax(np.abs(x)))
            reason = f"||{what}|| = {float(np.linalg.norm(x)):.3g} >= {limit:g}"
        bar.close()
        raise DivergenceError(tk, k, names[i], what, float(x[i]), reason)

    try:
        for k in range(N1):
            tk = t_arr[k]
            Q[k] = q
            V[k] = v
            if reader is not None:
                qm, vm = reader.measure(tk, q, v)
                QM[k] = qm
                VM[k] = vm
            else:
                qm, vm = q, v
            if width:
                controller.state_vector(CS[k])
            tau_c = controller.update(qm, vm, QR[k], VR[k], AR[k])
            if not (isinstance(tau_c, np.ndarray) and tau_c.shape == (n,)):
                shape = np.shape(tau_c)
                raise DimensionError(f"the torque returned by {label}.update", shape, (n,))
            if not tau_c @ tau_c < 1e24:  # also False for NaN
                diverged(k, tk, "tau_cmd", tau_c, 1e12)
            TC[k] = tau_c
            if chain is not None:
                hold = None
                if holders:
                    hold = np.zeros(n, dtype=bool)
                    for f, i in holders:
                        if f.holds(tk):
                            hold[i] = True
                            FA[k, i] = True
                tau_a = chain.step(tau_c, hold)
                SAT[k] = chain.saturated
                RATE[k] = chain.rate_limited
            else:
                tau_a = tau_c.copy()
            for f, i in bound:
                f.apply(tk, i, tau_a)
                if f.active(tk):
                    FA[k, i] = True
            TA[k] = tau_a
            if k == steps:
                break
            lock = None
            if lockers:
                mask = np.zeros(n, dtype=bool)
                for f, i in lockers:
                    if f.locks(tk):
                        mask[i] = True
                if mask.any():
                    lock = mask
                    v = v.copy()
                    v[mask] = 0.0  # the joint is caught and held
            q, v = eng.advance(tk, q, v, tau_a, dt, lock)
            if not (v @ v < vmax2 and q @ q < qmax2):  # also False for NaN
                if not v @ v < vmax2:
                    diverged(k + 1, tk + dt, "v", v, vmax)
                diverged(k + 1, tk + dt, "q", q, qmax)
            if k % chunk == 0:
                bar.update(min(chunk, steps - bar.n))
    finally:
        bar.close()
        eng.close()

    states: dict[str, np.ndarray] = {}
    col = 0
    for name, shape in layout:
        size = int(np.prod(shape))
        arr = np.ascontiguousarray(CS[:, col : col + size].reshape((N1, *shape)))
        arr.setflags(write=False)
        states[name] = arr
        col += size
    for arr in (t_arr, Q, V, QM, VM, QR, VR, AR, TC, TA, FA, SAT, RATE):
        arr.setflags(write=False)
    return SimulationResult(
        robot=robot,
        t=t_arr,
        q=Q,
        v=V,
        q_ref=QR,
        v_ref=VR,
        a_ref=AR,
        tau_cmd=TC,
        tau_applied=TA,
        fault_active=FA,
        faults=faults,
        controller_states=states,
        dt=dt,
        substeps=substeps,
        integrator=integrator,
        reference=reference,
        controller=repr(controller),
        backend={
            "controller": str(getattr(controller, "backend", "python")),
            "integrator": _jit.BACKEND,
            "engine": eng.name,
        },
        q_meas=QM,
        v_meas=VM,
        saturated=SAT,
        rate_limited=RATE,
        plant=plant,
        actuators=actuators or Actuators(),
        sensors=sensors or Sensors(),
    )
