"""The plant simulator: a controller at a fixed period, faults on the actuation
path, disturbance and friction, forward dynamics by Pinocchio's ABA.

Per control period [t_k, t_k + dt):

1. the reference gives q_d, q_d', q_d'' at t_k;
2. the controller computes tau_cmd from the measured q, v (zero-order hold);
3. the faults map tau_cmd to tau_applied (held over the period);
4. the plant integrates H q'' = tau_applied + tau_d(t, q, v) - F(v) - C v - G
   (ABA) over the period with RK4 or semi-implicit Euler, ``substeps`` times.

The run stops with :class:`~ftc_pin.exceptions.DivergenceError` (time, step,
joint) as soon as a state or torque is non-finite or runs away; it never
returns NaN arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from tqdm.auto import tqdm

from .. import _jit
from ..control.base import Controller
from ..disturbances import Disturbance
from ..exceptions import DimensionError, DivergenceError, FaultError, FtcPinError, GainError
from ..faults.actuator import ActuatorFault
from ..references import Reference
from ..robot.model import Robot
from .integrators import INTEGRATORS, Integrator, Stepper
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


def simulate(
    robot: Robot,
    controller: Controller,
    reference: Reference,
    *,
    duration: float,
    dt: float,
    faults: Sequence[ActuatorFault] = (),
    disturbance: Disturbance | None = None,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    integrator: Integrator = "rk4",
    substeps: int = 1,
    progress: bool | None = None,
    max_velocity: float | None = None,
) -> SimulationResult:
    """Simulate the closed loop for ``duration`` seconds at control period ``dt``.

    Args:
        robot: the plant.
        controller: a :class:`~ftc_pin.Controller` (e.g. :class:`~ftc_pin.AdaptiveDSMC`)
            built with the same ``dt``; it is reset first.
        reference: gives q_d, q_d', q_d'' (e.g. ``Sinusoid.paper()``).
        duration: simulated time [s], a whole number of periods.
        dt: control period [s]; the plant step is ``dt / substeps``.
        faults: actuator faults, applied in order to the commanded torque.
        disturbance: tau_d(t, q, v), added to the applied torque.
        q0, v0: initial state (zeros by default, as in the paper).
        integrator: ``"rk4"`` or ``"semi_implicit_euler"``.
        substeps: plant integration steps per control period.
        progress: show a progress bar (None: only on a terminal).
        max_velocity: |v| above which the run counts as diverged [rad/s];
            default max(1000, 100 x the largest URDF velocity limit).

    Returns:
        A :class:`~ftc_pin.SimulationResult`.

    Raises:
        DivergenceError: a non-finite or runaway state or torque (time, step, joint).
        DimensionError: the controller returned a torque of the wrong size.
        FaultError: a fault names a joint that does not exist, or the sizes disagree.
        GainError: a bad period, duration, integrator, substeps or max_velocity.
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
    faults = tuple(faults)
    bound: list[tuple[ActuatorFault, int]] = []
    for f in faults:
        if not isinstance(f, ActuatorFault):
            raise FaultError(f"faults must be ActuatorFault objects, got {f!r}")
        try:
            bound.append((f, robot.joint_index(f.joint)))
        except FtcPinError as exc:
            raise FaultError(f"fault {f!r}: {exc}") from None
    lockers = [(f, i) for f, i in bound if type(f).locks is not ActuatorFault.locks]
    if max_velocity is None:
        finite = robot.velocity_limit[np.isfinite(robot.velocity_limit)]
        max_velocity = max(1000.0, 100.0 * float(finite.max())) if finite.size else 1000.0
    vmax = _positive_number("max_velocity", max_velocity, "a speed > 0 rad/s")
    qmax = 1e6
    vmax2, qmax2 = vmax * vmax, qmax * qmax

    q = _check_state(robot, "q0", q0)
    v = _check_state(robot, "v0", v0)

    model = robot.model
    data = model.createData()
    config = robot.configuration
    aba = pin.aba
    friction = robot.friction if robot.has_friction else None
    dist = disturbance
    tau_a = np.zeros(n)
    lock: np.ndarray | None = None

    def accel(t: float, qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
        tau = tau_a
        if dist is not None:
            tau = tau + dist(t, qq, vv)
        if friction is not None:
            tau = tau - friction(vv)
        if lock is None:
            return aba(model, data, config(qq), vv, tau)
        return _locked_accel(model, data, config(qq), vv, tau, lock)

    N1 = steps + 1
    t_arr = np.arange(N1) * dt
    Q = np.empty((N1, n))
    V = np.empty((N1, n))
    QR, VR, AR = (
        np.ascontiguousarray(np.broadcast_to(x, (N1, n))) for x in reference.sample(t_arr)
    )
    if not (np.isfinite(QR).all() and np.isfinite(VR).all() and np.isfinite(AR).all()):
        raise FaultError("the reference is not finite over the run")
    TC = np.empty((N1, n))
    TA = np.empty((N1, n))
    FA = np.zeros((N1, n), dtype=bool)
    layout = controller.state_layout() if hasattr(controller, "state_layout") else ()
    width = sum(int(np.prod(shape)) for _, shape in layout)
    CS = np.empty((N1, width))

    controller.reset()
    h = dt / substeps
    stepper = Stepper(integrator, n)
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
        bad = ~np.isfinite(x) | (np.abs(x) >= limit)
        i = int(np.flatnonzero(bad)[0])
        reason = "not finite" if not np.isfinite(x[i]) else f"|{what}| >= {limit:g}"
        bar.close()
        raise DivergenceError(tk, k, names[i], what, float(x[i]), reason)

    try:
        for k in range(N1):
            tk = t_arr[k]
            Q[k] = q
            V[k] = v
            if width:
                controller.state_vector(CS[k])
            tau_c = controller.update(q, v, QR[k], VR[k], AR[k])
            if not (isinstance(tau_c, np.ndarray) and tau_c.shape == (n,)):
                shape = np.shape(tau_c)
                raise DimensionError(f"the torque returned by {label}.update", shape, (n,))
            if not tau_c @ tau_c < 1e24:  # also False for NaN
                diverged(k, tk, "tau_cmd", tau_c, 1e12)
            TC[k] = tau_c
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
            ts = tk
            for _ in range(substeps):
                q, v = stepper.step(accel, ts, q, v, h)
                ts += h
            if not (v @ v < vmax2 and q @ q < qmax2):  # also False for NaN
                if not np.all(np.abs(v) < vmax):
                    diverged(k + 1, tk + dt, "v", v, vmax)
                if not np.all(np.abs(q) < qmax):
                    diverged(k + 1, tk + dt, "q", q, qmax)
            if k % chunk == 0:
                bar.update(min(chunk, steps - bar.n))
    finally:
        bar.close()

    states: dict[str, np.ndarray] = {}
    col = 0
    for name, shape in layout:
        size = int(np.prod(shape))
        arr = np.ascontiguousarray(CS[:, col : col + size].reshape((N1, *shape)))
        arr.setflags(write=False)
        states[name] = arr
        col += size
    for arr in (t_arr, Q, V, QR, VR, AR, TC, TA, FA):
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
        },
    )


def _locked_accel(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    lock: np.ndarray,
) -> np.ndarray:
    """Accelerations with the joints in ``lock`` held (zero acceleration)."""
    H = pin.crba(model, data, q)
    b = pin.nonLinearEffects(model, data, q, v)
    free = ~lock
    a = np.zeros_like(v)
    if free.any():
        a[free] = np.linalg.solve(H[np.ix_(free, free)], (tau - b)[free])
    return a
