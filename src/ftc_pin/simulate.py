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
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
import pinocchio as pin
from tqdm.auto import tqdm

from . import _kernels
from .disturbances import Disturbance
from .exceptions import DivergenceError, FaultError, FtcPinError, GainError
from .faults import ActuatorFault
from .references import Reference
from .robot import Robot

__all__ = ["Controller", "Scenario", "SimulationResult", "simulate"]

Integrator = Literal["rk4", "semi_implicit_euler"]


class Controller(Protocol):
    """What :func:`simulate` needs of a controller."""

    dt: float

    def reset(self) -> None: ...

    def update(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
    ) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Everything recorded by :func:`simulate`; arrays have one row per control sample.

    Sample k is taken at ``t[k] = k dt``; ``tau_cmd[k]`` and ``tau_applied[k]``
    are the torques held over [t[k], t[k] + dt) (the last row is computed but
    not applied).

    Attributes:
        robot: the simulated arm.
        t: sample times [s], shape (N+1,).
        q, v: joint positions and velocities, shape (N+1, nv).
        q_ref, v_ref, a_ref: the reference at each sample.
        tau_cmd: torque commanded by the controller [N m].
        tau_applied: torque applied after the faults [N m].
        fault_active: whether a fault acts on each joint at each sample (bool).
        faults: the faults, as given.
        controller_states: the controller's own states over time (for
            AdaptiveDSMC ``"chi"`` (N+1, nv), ``"K_hat"`` and ``"xi_hat"`` (N+1,)).
        dt: control period [s]; substeps, integrator: the plant's settings.
        reference: the reference trajectory (its ``period`` feeds the torque metric).
    """

    robot: Robot
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    tau_cmd: np.ndarray
    tau_applied: np.ndarray
    fault_active: np.ndarray
    faults: tuple[ActuatorFault, ...]
    controller_states: dict[str, np.ndarray]
    dt: float
    substeps: int
    integrator: str
    reference: Reference

    # ------------------------------------------------------------ conveniences
    @property
    def z(self) -> np.ndarray:
        """Position tracking error q - q_ref [rad]."""
        return self.q - self.q_ref

    @property
    def z_dot(self) -> np.ndarray:
        """Velocity tracking error v - v_ref [rad/s]."""
        return self.v - self.v_ref

    @property
    def fault_onset(self) -> float | None:
        """Earliest fault onset [s], or None without faults."""
        return min((f.onset for f in self.faults), default=None)

    def faulted_joints(self) -> tuple[int, ...]:
        """Indices of the joints that are faulted at some time."""
        return tuple(int(i) for i in np.flatnonzero(self.fault_active.any(axis=0)))

    def joint(self, joint: int | str) -> int:
        """Index of a joint given by name or index."""
        return self.robot.joint_index(joint)

    # ---------------------------------------------------------------- metrics
    def fault_tolerance_time(self, joint: int | str, **kw: float) -> float:
        """See :func:`ftc_pin.metrics.fault_tolerance_time`."""
        from .metrics import fault_tolerance_time

        return fault_tolerance_time(self, joint, **kw)

    def torque_reconvergence_time(self, joint: int | str, **kw: float) -> float:
        """See :func:`ftc_pin.metrics.torque_reconvergence_time`."""
        from .metrics import torque_reconvergence_time

        return torque_reconvergence_time(self, joint, **kw)

    def rms_error(self, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
        """RMS position error per joint over [t0, t1] [rad]."""
        from .metrics import rms_error

        return rms_error(self, t0, t1)

    def max_error(self, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
        """Largest |q - q_ref| per joint over [t0, t1] [rad]."""
        from .metrics import max_error

        return max_error(self, t0, t1)

    def chattering_index(self, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
        """Total variation of tau_cmd per second, per joint [N m / s]."""
        from .metrics import chattering_index

        return chattering_index(self, t0, t1)

    def control_energy(self, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
        """Integral of tau_cmd^2 dt per joint [N^2 m^2 s]."""
        from .metrics import control_energy

        return control_energy(self, t0, t1)

    def plot(self, **kw: object):  # pragma: no cover - thin wrapper
        """Tracking, torque and estimates figure; see :func:`ftc_pin.plotting.plot_result`."""
        from .plotting import plot_result

        return plot_result(self, **kw)


def _check_state(robot: Robot, name: str, x: np.ndarray | None) -> np.ndarray:
    if x is None:
        return np.zeros(robot.nv)
    return robot.check_vector(name, x).copy()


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
        controller: e.g. :class:`~ftc_pin.AdaptiveDSMC`, built with the same ``dt``;
            it is reset first.
        reference: gives q_d, q_d', q_d'' (e.g. ``Sinusoid.paper()``).
        duration: simulated time [s].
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
        A :class:`SimulationResult`.

    Raises:
        DivergenceError: a non-finite or runaway state or torque (time, step, joint).
        FaultError: a fault names a joint that does not exist, or the sizes disagree.
    """
    n = robot.nv
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise GainError("dt", dt, "a control period > 0 s")
    if not math.isclose(getattr(controller, "dt", dt), dt, rel_tol=1e-12):
        raise GainError(
            "dt", dt, f"the controller's own period {controller.dt} s (build it with dt={dt})"
        )
    if not (math.isfinite(duration) and duration > 0):
        raise GainError("duration", duration, "a duration > 0 s")
    steps = int(round(duration / dt))
    if not math.isclose(steps * dt, duration, rel_tol=1e-9, abs_tol=1e-12):
        raise GainError("duration", duration, f"a whole number of control periods dt = {dt} s")
    if integrator not in ("rk4", "semi_implicit_euler"):
        raise GainError("integrator", integrator, "'rk4' or 'semi_implicit_euler'")
    if not isinstance(substeps, int) or substeps < 1:
        raise GainError("substeps", substeps, "an integer >= 1")
    if getattr(reference, "n", n) != n:
        raise FaultError(
            f"the reference has {reference.n} joints; the robot {robot.name!r} has {n}"
        )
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
    vmax = float(max_velocity)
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

    def accel(t: float, qq: np.ndarray, vv: np.ndarray, u: np.ndarray, lock) -> np.ndarray:
        tau = u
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
    rk4 = integrator == "rk4"
    # the RK4 stage arithmetic in compiled loops when numba is there (same results)
    fast = _kernels.HAVE_NUMBA
    stage, combine = _kernels.rk4_stage, _kernels.rk4_combine
    h2, h6 = 0.5 * h, h / 6.0
    q2, v2, q3, v3, q4, v4 = (np.empty(n) for _ in range(6))
    chunk = max(1, steps // 200)
    bar = tqdm(
        total=steps,
        disable=(not progress) if progress is not None else None,
        unit="step",
        desc=f"simulate {robot.name}",
        leave=False,
    )
    names = robot.joint_names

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
                if rk4 and fast:
                    q = q.copy()  # the recorded rows must not change
                    v = v.copy()
                    a1 = accel(ts, q, v, tau_a, lock)
                    stage(q, v, v, a1, h2, q2, v2)
                    a2 = accel(ts + h2, q2, v2, tau_a, lock)
                    stage(q, v, v2, a2, h2, q3, v3)
                    a3 = accel(ts + h2, q3, v3, tau_a, lock)
                    stage(q, v, v3, a3, h, q4, v4)
                    a4 = accel(ts + h, q4, v4, tau_a, lock)
                    combine(q, v, v2, v3, v4, a1, a2, a3, a4, h6)
                elif rk4:
                    a1 = accel(ts, q, v, tau_a, lock)
                    q2 = q + 0.5 * h * v
                    v2 = v + 0.5 * h * a1
                    a2 = accel(ts + 0.5 * h, q2, v2, tau_a, lock)
                    q3 = q + 0.5 * h * v2
                    v3 = v + 0.5 * h * a2
                    a3 = accel(ts + 0.5 * h, q3, v3, tau_a, lock)
                    q4 = q + h * v3
                    v4 = v + h * a3
                    a4 = accel(ts + h, q4, v4, tau_a, lock)
                    q = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
                    v = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
                else:
                    a1 = accel(ts, q, v, tau_a, lock)
                    v = v + h * a1
                    q = q + h * v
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


@dataclass(frozen=True)
class Scenario:
    """A complete closed-loop experiment: everything :func:`simulate` needs.

    ``Scenario.run()`` simulates it; the paper's cases and the Panda example
    are built as scenarios (:func:`ftc_pin.paper.paper_scenario`,
    :func:`ftc_pin.scenarios.panda_fault_scenario`).
    """

    robot: Robot
    controller: Controller
    reference: Reference
    duration: float
    dt: float
    faults: tuple[ActuatorFault, ...] = ()
    disturbance: Disturbance | None = None
    q0: np.ndarray | None = None
    v0: np.ndarray | None = None
    integrator: Integrator = "rk4"
    substeps: int = 1
    name: str = ""

    def run(self, *, progress: bool | None = None) -> SimulationResult:
        """Simulate the scenario (the controller is reset first)."""
        return simulate(
            self.robot,
            self.controller,
            self.reference,
            duration=self.duration,
            dt=self.dt,
            faults=self.faults,
            disturbance=self.disturbance,
            q0=self.q0,
            v0=self.v0,
            integrator=self.integrator,
            substeps=self.substeps,
            progress=progress,
        )
