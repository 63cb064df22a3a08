"""The record of a simulation: sampled signals, the faults, and the metrics on them.

:func:`ftc_pin.simulate` returns a :class:`SimulationResult`. Metrics are
methods here (pure array definitions in :mod:`ftc_pin.analysis.metrics`);
plots take a result (:mod:`ftc_pin.plots`). Every metric is computed
on the true state of the plant.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..analysis import metrics
from ..exceptions import FaultError
from ..faults.actuator import ActuatorFault
from ..plant.actuators import Actuators
from ..plant.sensors import Sensors
from ..references import Reference
from ..robot.model import Robot
from ..runtime.safety import SafetyReport
from ..runtime.timing import TickTiming

__all__ = ["SimulationResult"]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Everything recorded by :func:`simulate`; arrays have one row per control sample.

    Sample k is taken at ``t[k] = k dt``; ``tau_cmd[k]`` and ``tau_applied[k]``
    are the torques held over [t[k], t[k] + dt) (the last row is computed but
    not applied).

    Every array is the *true* state of the plant except ``q_meas`` and ``v_meas``.

    Attributes:
        robot: the arm as the controller knows it (joint names and limits).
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
        controller: a description of the controller (its ``repr``).
        backend: the path the controller's kernels ran on (``"numba"`` or
            ``"python"``), the integrator's, and the plant engine, e.g.
            ``{"controller": "numba", "integrator": "numba", "engine": "pinocchio"}``.
        q_meas, v_meas: what the controller read (the same arrays as ``q``, ``v``
            with ideal sensors). Metrics never use them.
        saturated, rate_limited: per sample and joint, whether the actuators'
            saturation or rate limit changed the command (bool).
        plant: the true arm (``robot`` unless a mismatched plant was given).
        actuators, sensors: the plant's actuator and sensor settings.
        safety: what the safety layer did, or in record mode would have done
            (:class:`~ftc_pin.runtime.safety.SafetyReport`).
        timing: the tick's per-period timing (:class:`~ftc_pin.runtime.timing.TickTiming`).
        extras: further signals by name, one row per sample: ``"tau_sent"``
            (the wire command, when it differs from ``tau_cmd``), ``"tau_robot"``
            (what a robot adds to it itself: a Franka's gravity), ``"tau_J"``
            (a robot's measured joint torques), ``"robot_time"`` (a robot's clock).
        meta: plain data about the run (source, controller, gains, faults,
            model, software versions); saved with a log.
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
    controller: str = ""
    backend: Mapping[str, str] = field(default_factory=dict)
    q_meas: np.ndarray | None = None
    v_meas: np.ndarray | None = None
    saturated: np.ndarray | None = None
    rate_limited: np.ndarray | None = None
    plant: Robot | None = None
    actuators: Actuators | None = None
    sensors: Sensors | None = None
    safety: SafetyReport | None = None
    timing: TickTiming | None = None
    extras: Mapping[str, np.ndarray] = field(default_factory=dict)
    meta: Mapping[str, object] = field(default_factory=dict)

    @property
    def stopped(self) -> bool:
        """Whether the run ended before its planned duration (a safety trip or a reflex)."""
        return bool(self.safety is not None and self.safety.stopped)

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

    @property
    def measurement_error(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_meas - q, v_meas - v): what the sensors got wrong [rad], [rad/s]."""
        qm = self.q if self.q_meas is None else self.q_meas
        vm = self.v if self.v_meas is None else self.v_meas
        return qm - self.q, vm - self.v

    def limit_violation(self) -> np.ndarray:
        """Per joint, the largest excursion of the true q beyond the position limits [rad]."""
        arm = self.robot if self.plant is None else self.plant
        return arm.limit_violation(self.q)

    def saturation_time(self) -> np.ndarray:
        """Time spent saturated, per joint [s]."""
        if self.saturated is None:
            return np.zeros(self.robot.nv)
        return self.saturated[:-1].sum(axis=0) * self.dt

    def faulted_joints(self) -> tuple[int, ...]:
        """Indices of the joints that are faulted at some time."""
        return tuple(int(i) for i in np.flatnonzero(self.fault_active.any(axis=0)))

    def joint(self, joint: int | str) -> int:
        """Index of a joint given by name or index."""
        return self.robot.joint_index(joint)

    # ---------------------------------------------------------------- metrics
    def window(self, t0: float = 0.0, t1: float = math.inf) -> slice:
        """The samples inside [t0, t1] [s] (see :func:`ftc_pin.analysis.metrics.window`)."""
        return metrics.window(self.t, t0, t1)

    def settling_time(
        self,
        joint: int | str,
        *,
        start: float = 0.0,
        position_band: float = metrics.DEFAULT_POSITION_BAND,
        speed_band: float = metrics.DEFAULT_SPEED_BAND,
        min_hold: float = 0.0,
    ) -> float:
        """Time after ``start`` [s] until the joint's errors enter the bands for good (or inf).

        ``min_hold`` [s]: the final stretch inside the bands must last at least
        this long before the end of the run to count.
        """
        i = self.joint(joint)
        w = self.window(start)
        ok = metrics.in_bands(self.z[w, i], self.z_dot[w, i], position_band, speed_band)
        return metrics.settling_time(self.t[w], ok, min_hold=min_hold)

    def fault_tolerance_time(
        self,
        joint: int | str,
        *,
        position_band: float = metrics.DEFAULT_POSITION_BAND,
        speed_band: float = metrics.DEFAULT_SPEED_BAND,
        min_hold: float = 0.0,
    ) -> float:
        """Settling time of a joint from the fault onset [s]; raises without a fault."""
        onset = self.fault_onset
        if onset is None:
            raise FaultError("the run has no fault: a fault-tolerance time is undefined")
        return self.settling_time(
            joint,
            start=onset,
            position_band=position_band,
            speed_band=speed_band,
            min_hold=min_hold,
        )

    def torque_reconvergence_time(
        self,
        joint: int | str,
        *,
        period: float | None = None,
        band_fraction: float = 0.1,
        smoothing: float = 0.1,
        start: float | None = None,
    ) -> float:
        """Torque-reconvergence time of a joint [s] (:mod:`ftc_pin.analysis.metrics`).

        Args:
            start: measure from this time [s] instead of the fault onset (a run
                without fault needs it: e.g. 0 for the convergence from the start).
            period: the reference period P [s]; the run's reference period when omitted.
            band_fraction: band as a fraction of the steady profile's peak |tau|.
            smoothing: moving-average width [s] applied before comparing.
        """
        onset = self.fault_onset if start is None else float(start)
        if onset is None:
            raise FaultError("the run has no fault: a torque-reconvergence time is undefined")
        period = self.reference.period if period is None else period
        if not period:
            raise FaultError("torque_reconvergence_time needs the period of a periodic reference")
        return metrics.torque_reconvergence_time(
            self.t,
            self.tau_cmd[:, self.joint(joint)],
            period=period,
            start=onset,
            band_fraction=band_fraction,
            smoothing=smoothing,
        )

    def rms_error(self, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
        """RMS position error per joint over [t0, t1] [rad]."""
        return metrics.rms(self.z[self.window(t0, t1)])

    def max_error(self, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
        """Largest |q - q_ref| per joint over [t0, t1] [rad]."""
        return metrics.max_abs(self.z[self.window(t0, t1)])

    def chattering_index(self, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
        """Total variation of tau_cmd per second, per joint, over [t0, t1] [N m / s]."""
        w = self.window(t0, t1)
        return metrics.chattering(self.t[w], self.tau_cmd[w])

    def control_energy(self, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
        """Integral of tau_cmd^2 dt per joint over [t0, t1] [N^2 m^2 s].

        Under the zero-order hold the torque of sample k acts over [t_k, t_k + dt):
        the samples with t0 <= t_k < t1 count, and the last sample of the run,
        computed but never applied, does not.
        """
        w = self.window(t0, t1)
        end = min(w.stop, len(self.t) - 1)
        if math.isfinite(t1):
            end = min(end, int(np.searchsorted(self.t, t1 - 1e-12, side="left")))
        return metrics.energy(self.tau_cmd[w.start : max(end, w.start)], self.dt)
