"""The closed loop in simulation: the control loop driven by a simulated robot.

Per control period [t_k, t_k + dt) (:mod:`ftc_pin.runtime.loop` and
:mod:`ftc_pin.backends.simulated`):

1. the sensors read the true state (noise, quantisation, velocity estimate,
   sensor faults, delay; :mod:`ftc_pin.plant.sensors`);
2. the reference gives q_d, q_d', q_d'' at t_k;
3. the controller computes tau_cmd from the *measured* state, with its own
   model of the arm (zero-order hold);
4. command-path faults and the safety layer (in record mode by default: they
   only record what they would have done);
5. the actuators turn it into the applied torque (delay, command dropout, rate
   limit, lag, saturation, then the actuator faults; :mod:`ftc_pin.plant.actuators`);
6. the plant engine integrates the *true* arm under the applied torque, the
   disturbance and the friction over the period (:mod:`ftc_pin.plant.engine`).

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

from .. import _jit
from ..backends.simulated import SimulatedRobot, positive_number
from ..control.base import Controller
from ..disturbances import Disturbance
from ..exceptions import ArgumentError, FaultError, GainError
from ..faults.actuator import ActuatorFault
from ..faults.sensor import SensorFault
from ..plant.actuators import Actuators
from ..plant.engine import Engine
from ..plant.integrators import Integrator
from ..plant.sensors import Sensors
from ..references import Reference
from ..robot.model import Robot, model_difference
from ..runtime.budget import check_record_size, record_columns
from ..runtime.loop import ControlLoop, Record, drive
from ..runtime.safety import SafetyLimits
from .result import SimulationResult

__all__ = ["check_loop", "fault_tuple", "result_from_record", "simulate", "warn_late_faults"]


def check_loop(
    robot: Robot, controller: Controller, reference: Reference, dt: float, duration: float
) -> tuple[float, int]:
    """The loop's own inputs, checked once at the edge: (dt, steps)."""
    if not isinstance(robot, Robot):
        raise GainError("robot", robot, "a Robot from ftc_pin.load_robot")
    dt = positive_number("dt", dt, "a control period > 0 s")
    duration = positive_number("duration", duration, "a duration > 0 s")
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
    if not isinstance(reference, Reference):
        raise FaultError(f"reference = {reference!r}: expected a Reference (e.g. Sinusoid)")
    if getattr(reference, "n", robot.nv) != robot.nv:
        raise FaultError(
            f"the reference has {reference.n} joints; the robot {robot.name!r} has {robot.nv}"
        )
    model = getattr(controller, "robot", None)
    if isinstance(model, Robot) and model is not robot:
        why = model_difference(model, robot)
        if why:
            raise ArgumentError(
                "controller",
                controller,
                f"a controller built for the simulated model {robot.name!r}, but it was built "
                f"for {model.name!r} ({why}); build it for this robot, and give a different "
                "true arm as plant=",
            )
    layout = controller.state_layout() if hasattr(controller, "state_layout") else ()
    width = sum(int(np.prod(shape)) for _, shape in layout)
    check_record_size(steps, record_columns(robot.nv, width), name="duration", value=duration)
    return dt, steps


def fault_tuple(name: str, faults: object) -> tuple:
    """``faults`` as a tuple: one fault is a list of one."""
    if isinstance(faults, (ActuatorFault, SensorFault)):
        return (faults,)
    if isinstance(faults, (str, bytes)):
        raise ArgumentError(name, faults, "a fault or a list of faults (e.g. [LockedJoint(...)])")
    try:
        return tuple(faults)  # type: ignore[arg-type]
    except TypeError:
        raise ArgumentError(
            name, faults, "a fault or a list of faults (e.g. [LockedJoint(...)])"
        ) from None


def warn_late_faults(faults: tuple, duration: float, *, stacklevel: int = 3) -> None:
    """Warn (``UserWarning``) about each fault whose schedule starts at or after ``duration``.

    Such a fault never acts, and the run is as healthy as one without it. A warning,
    not an error: a sweep over onsets may pass the end on purpose; the warning makes
    sure it is not by mistake (``duration`` in place of ``onset``, seconds for periods).
    """
    for f in faults:
        onset = getattr(f, "onset", None)
        if isinstance(onset, (int, float)) and onset >= duration:
            warnings.warn(
                f"fault {f!r} starts at {onset:g} s, at or after the end of the run "
                f"(duration = {duration:g} s): it never acts and the run is healthy; give "
                "an onset before the end or a longer duration",
                UserWarning,
                stacklevel=stacklevel,
            )


def result_from_record(
    rec: Record,
    robot: Robot,
    controller: Controller,
    reference: Reference,
    dt: float,
    faults: tuple,
    *,
    substeps: int = 1,
    integrator: str = "",
    engine: str = "",
    plant: Robot | None = None,
    actuators: Actuators | None = None,
    sensors: Sensors | None = None,
    meta: dict | None = None,
) -> SimulationResult:
    """The :class:`SimulationResult` of a driven loop (simulated or real)."""
    rows = rec.rows
    a, b = rec.arrays, rec.backend
    t = np.arange(rows) * dt
    q, v = b.get("q", a.get("q_meas")), b.get("v", a.get("v_meas"))
    qm, vm = a.get("q_meas", q), a.get("v_meas", v)
    tau_cmd = a["tau_cmd"]
    fa = a["command_fault"]
    if "fault_active" in b:
        fa = fa | b["fault_active"] if fa.any() else b["fault_active"]
    applied = b.get("tau_applied")
    if applied is None:  # a robot: what it was asked to apply, its own gravity included
        applied = a.get("tau_sent", tau_cmd)
        if "tau_robot" in a:
            applied = applied + a["tau_robot"]
    QR, VR, AR = a["q_ref"], a["v_ref"], a["a_ref"]
    extras = {k: a[k] for k in ("tau_sent", "tau_robot", "tau_J", "robot_time") if k in a}
    extras.update({k: val for k, val in b.items() if k not in _BACKEND_FIELDS})
    arrays = [t, q, v, qm, vm, QR, VR, AR, tau_cmd, applied, fa, *extras.values()]
    sat, rate = b.get("saturated"), b.get("rate_limited")
    for arr in (*arrays, sat, rate, *rec.states.values()):
        if arr is not None:
            arr.setflags(write=False)
    return SimulationResult(
        robot=robot,
        t=t,
        q=q,
        v=v,
        q_ref=QR,
        v_ref=VR,
        a_ref=AR,
        tau_cmd=tau_cmd,
        tau_applied=applied,
        fault_active=fa,
        faults=faults,
        controller_states=rec.states,
        dt=dt,
        substeps=substeps,
        integrator=integrator,
        reference=reference,
        controller=repr(controller),
        backend={
            "controller": str(getattr(controller, "backend", "python")),
            "integrator": _jit.BACKEND,
            "engine": engine,
        },
        q_meas=qm,
        v_meas=vm,
        saturated=sat if sat is not None else np.zeros(q.shape, dtype=bool),
        rate_limited=rate if rate is not None else np.zeros(q.shape, dtype=bool),
        plant=plant if plant is not None else robot,
        actuators=actuators or Actuators(),
        sensors=sensors or Sensors(),
        safety=rec.safety,
        timing=rec.timing,
        extras=extras,
        meta=meta or {},
    )


_BACKEND_FIELDS = ("q", "v", "tau_applied", "fault_active", "saturated", "rate_limited")


def simulate(
    robot: Robot,
    controller: Controller,
    reference: Reference,
    *,
    duration: float,
    dt: float,
    faults: Sequence[ActuatorFault | SensorFault] | ActuatorFault | SensorFault = (),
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
    command_faults: Sequence[ActuatorFault] | ActuatorFault = (),
    safety: SafetyLimits | None = None,
    robot_gravity: bool = False,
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
        faults: physical faults of the plant: actuator faults (applied in order
            after the actuators' own stages), command dropouts, locked joints,
            and sensor faults (applied in order after the sensors' noise); one
            fault alone counts as a list of one.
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
            'ftc_pin[mujoco]'``) or an :class:`~ftc_pin.plant.engine.Engine`.
        command_faults: actuator faults injected on the command path, before the
            safety layer and the drive, as :func:`ftc_pin.run` injects them on a
            robot (:mod:`ftc_pin.runtime.injection`).
        safety: the safety layer (:class:`~ftc_pin.runtime.safety.SafetyLimits`);
            default ``SafetyLimits.record_only()``: the run is untouched and
            ``result.safety`` says what the layer would have done on a robot.
            ``SafetyLimits.franka()``: a Franka's command filter and reflexes, which
            stop the run (``result.stopped``, the trip in ``result.safety``).
        robot_gravity: the simulated robot adds ``robot``'s gravity itself, as a
            Franka does, so the wire command (what the safety layer filters and
            checks) is the controller's torque minus it.

    Returns:
        A :class:`~ftc_pin.SimulationResult`; its metrics use the true state.

    Raises:
        DivergenceError: a non-finite or runaway state or torque (time, step, joint).
        DimensionError: the controller returned a torque of the wrong size.

    Warns:
        UserWarning: a fault starts at or after ``duration`` (it would never act).
        FaultError: a fault names a joint that does not exist, the sizes
            disagree, or the plant's joints differ from the model's.
        GainError: a bad period, duration, integrator, substeps, max_velocity,
            actuator or sensor setting (a delay that is not whole periods names
            the nearest valid one; a delay longer than the run is refused).
        ArgumentError: a controller built for another robot than ``robot``, or a
            run whose record would not fit in memory
            (:func:`ftc_pin.runtime.budget.check_record_size`), before allocating.
    """
    dt, steps = check_loop(robot, controller, reference, dt, duration)
    faults = fault_tuple("faults", faults)
    command_faults = fault_tuple("command_faults", command_faults)
    warn_late_faults(faults + command_faults, steps * dt)
    sim = SimulatedRobot(
        robot,
        dt,
        steps,
        plant=plant,
        faults=faults,
        disturbance=disturbance,
        q0=q0,
        v0=v0,
        integrator=integrator,
        substeps=substeps,
        engine=engine,
        actuators=actuators,
        sensors=sensors,
        max_velocity=max_velocity,
        robot_gravity=robot_gravity,
    )
    loop = ControlLoop(
        controller,
        reference,
        steps,
        robot=robot,
        faults=command_faults,
        safety=SafetyLimits.record_only() if safety is None else safety,
        record_measured=not sim.measures_truth,
    )
    rec = drive(sim, loop, progress=progress, desc=f"simulate {robot.name}")
    return result_from_record(
        rec,
        robot,
        controller,
        reference,
        dt,
        faults + command_faults,
        substeps=substeps,
        integrator=integrator,
        engine=sim.engine.name,
        plant=sim.plant,
        actuators=actuators,
        sensors=sensors,
        meta={"source": "simulate", "backend": sim.describe()},
    )
