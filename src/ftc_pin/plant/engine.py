"""Plant engines: what integrates the true arm over one control period.

An engine owns the plant's dynamics. It is given the torque the actuators
apply, held over the period (zero-order hold), and advances the true state.
:class:`PinocchioEngine` integrates Pinocchio's ABA with RK4 or semi-implicit
Euler (:mod:`ftc_pin.plant.integrators`); :mod:`ftc_pin.plant.mujoco` provides
an independent engine on MuJoCo. Both add the disturbance tau_d(t, q, v) and
subtract the URDF friction F(v) = damping v + coulomb sgn(v) of the plant's
:class:`~ftc_pin.Robot`, and both hold locked joints still.
"""

from __future__ import annotations

import numbers
from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin

from ..disturbances import (
    Disturbance,
    DisturbanceSum,
    SigmoidFriction,
    SinusoidalVelocityDisturbance,
)
from ..exceptions import DimensionError, FaultError, GainError
from ..robot.model import Robot
from . import native
from .integrators import (
    INTEGRATORS,
    Integrator,
    Stepper,
    _combine,
    _euler,
    joint_input,
    stage_input,
)

__all__ = [
    "ENGINES",
    "MAX_PLANT_STEPS",
    "MAX_SUBSTEPS",
    "Engine",
    "PinocchioEngine",
    "check_substeps",
]

_F8 = np.dtype(np.float64)

#: engine names that :func:`ftc_pin.simulate` accepts
ENGINES = ("pinocchio", "mujoco")

#: most plant steps per control period: a step of dt / 10 000 resolves any arm's
#: dynamics (a stiff damped joint needs tens, :meth:`PinocchioEngine.check_step`)
MAX_SUBSTEPS = 10_000

#: most plant steps in one run (periods x substeps): about an hour of integration at
#: tens of microseconds a step; a larger run is refused before it starts
MAX_PLANT_STEPS = 10**8


def check_substeps(substeps: object, steps: int | None = None) -> int:
    """``substeps`` as an int in 1..:data:`MAX_SUBSTEPS`, within :data:`MAX_PLANT_STEPS`.

    Args:
        substeps: plant steps per control period.
        steps: the run's control periods, when known (the work budget is checked).

    Raises:
        GainError: naming ``substeps``, its value, the limit and, for the budget,
            the run's plant steps.
    """
    if isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral) or substeps < 1:
        raise GainError("substeps", substeps, "an integer >= 1")
    if substeps > MAX_SUBSTEPS:
        raise GainError(
            "substeps",
            substeps,
            f"at most {MAX_SUBSTEPS} plant steps per control period "
            "(ftc_pin.plant.engine.MAX_SUBSTEPS)",
        )
    if steps is not None and int(steps) * int(substeps) > MAX_PLANT_STEPS:
        total = int(steps) * int(substeps)
        raise GainError(
            "substeps",
            substeps,
            f"a run within {MAX_PLANT_STEPS:.0e} plant steps "
            f"(ftc_pin.plant.engine.MAX_PLANT_STEPS): {steps} periods x {substeps} substeps "
            f"= {total:.3g} plant steps, hours of integration; use fewer substeps or a "
            "shorter run",
        )
    return int(substeps)


class Engine(ABC):
    """Base class of the plant engines.

    Args:
        robot: the true arm (the plant), which may differ from the controller's model.
        disturbance: tau_d(t, q, v) [N m] added to the applied torque, or None.
        substeps: integration steps per control period.
    """

    name: str = ""

    def __init__(self, robot: Robot, disturbance: Disturbance | None, substeps: int) -> None:
        self.robot = robot
        self.disturbance = disturbance
        self.substeps = check_substeps(substeps)

    @abstractmethod
    def advance(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt: float,
        lock: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The state at t + dt from (q, v) at t under the held torque ``tau`` (new arrays).

        ``lock``: a boolean mask of the joints held still (their velocity is 0
        on entry and stays 0), or None.
        """

    def close(self) -> None:
        """Release what the engine holds (nothing for Pinocchio)."""
        return None


class PinocchioEngine(Engine):
    """The plant on Pinocchio: H(q) q'' = tau + tau_d - F(v) - C(q, v) v - G(q) by ABA."""

    name = "pinocchio"

    def __init__(
        self,
        robot: Robot,
        disturbance: Disturbance | None = None,
        substeps: int = 1,
        integrator: Integrator = "rk4",
    ) -> None:
        super().__init__(robot, disturbance, substeps)
        if integrator not in INTEGRATORS:
            raise GainError("integrator", integrator, "'rk4' or 'semi_implicit_euler'")
        self.integrator = integrator
        self._stepper = Stepper(integrator, robot.nv)
        self._model = robot.model
        self._data = robot.model.createData()
        # the fused path: no continuous joint, and no disturbance, the paper's A sin(v), a
        # sigmoid friction, or the sum of the two in that order
        dist = disturbance
        parts = dist.parts if type(dist) is DisturbanceSum else (dist,)
        kinds = tuple(type(p) for p in parts)
        sine = next((p for p in parts if type(p) is SinusoidalVelocityDisturbance), None)
        fric = next((p for p in parts if type(p) is SigmoidFriction), None)
        self._fused = not robot._continuous and kinds in (
            (type(None),),
            (SinusoidalVelocityDisturbance,),
            (SigmoidFriction,),
            (SigmoidFriction, SinusoidalVelocityDisturbance),
        )
        if fric is not None and len(fric.phi1) != robot.nv:
            self._fused = False  # the general path says what is wrong
        # the sine's amplitude per joint; -1: no sine
        self._amp = np.full(robot.nv, -1.0)
        if sine is not None:
            try:
                self._amp = np.ascontiguousarray(sine.amplitudes(robot.nv))
            except FaultError:
                self._fused = False  # the general path says what is wrong
        self._has_sig = fric is not None
        self._sig = np.zeros((4, robot.nv))
        if fric is not None and self._fused:
            p1, p2, p3, c = fric._p  # type: ignore[attr-defined]
            self._sig = np.ascontiguousarray(np.array([p1, p2, p3, c]))
        self._fused_for = dist  # another disturbance set later takes the general path
        self._friction = bool(robot.has_friction)
        self._damping = np.ascontiguousarray(robot.damping, dtype=float)
        self._coulomb = np.ascontiguousarray(robot.coulomb_friction, dtype=float)
        self._buf = [np.empty(robot.nv) for _ in range(7)]
        #: whether the compiled step (:mod:`ftc_pin.plant.native`) may run the fused path
        #: (False: the Python path, the reference)
        self.native = bool(native.AVAILABLE and self._fused and robot.model.nq == robot.nv)
        self._native = None
        # what the compiled step was made for: another substeps or integrator set later
        # takes the Python path, which reads them at every call
        self._native_for = (self.substeps, integrator)
        if self.native:
            self._native = native.FusedStep(
                robot.nv, self.substeps, integrator == "rk4", self._amp,
                np.ascontiguousarray(self._sig.ravel()), self._has_sig, self._damping,
                self._coulomb, self._friction,
            )  # fmt: skip

    def check_step(self, q: np.ndarray, dt: float) -> None:
        """Refuse a plant step at which explicit integration of the friction is unstable.

        Viscous damping d_i on a joint of inverse inertia (H^-1)_ii at ``q`` is a
        decay rate lambda_i = d_i (H^-1)_ii; RK4 is stable for lambda h < 2.78,
        semi-implicit Euler for lambda h < 2. A light link with a damped joint
        (xArm7's last joint: lambda = 1.5e4 /s) needs substeps.

        Raises:
            GainError: naming the joint and the substeps that would do.
        """
        if not np.any(self.robot.damping):
            return
        minv = pin.computeMinverse(self._model, self._data, self.robot.configuration(q))
        rate = self.robot.damping * np.diag(minv)
        h = dt / self.substeps
        bound = 2.78 if self.integrator == "rk4" else 2.0
        worst = int(np.argmax(rate))
        if rate[worst] * h >= bound:
            need = int(np.ceil(rate[worst] * dt / (0.5 * bound)))
            raise GainError(
                "substeps",
                self.substeps,
                f"enough plant steps for joint {self.robot.joint_names[worst]!r}: its damping "
                f"{self.robot.damping[worst]:g} N m s/rad over its inertia gives a decay rate of "
                f"{rate[worst]:.4g} 1/s, unstable for {self.integrator} at a step of {h:g} s; "
                f"use substeps >= {need}",
            )

    def advance(self, t, q, v, tau, dt, lock):
        if lock is None and self._fused and self.disturbance is self._fused_for:
            n = self._buf[0].shape
            if not (getattr(tau, "shape", None) == getattr(v, "shape", None) == q.shape == n):
                raise DimensionError("tau, q, v", (np.shape(tau), np.shape(q), np.shape(v)), n)
            return self._advance_fused(q, v, tau, dt)
        model, data = self._model, self._data
        config = self.robot.configuration
        friction = self.robot.friction if self.robot.has_friction else None
        dist = self.disturbance

        def accel(ts: float, qq: np.ndarray, vv: np.ndarray) -> np.ndarray:
            u = tau
            if dist is not None:
                u = u + dist(ts, qq, vv)
            if friction is not None:
                u = u - friction(vv)
            if lock is None:
                return pin.aba(model, data, config(qq), vv, u)
            return _locked_accel(model, data, config(qq), vv, u, lock)

        h = dt / self.substeps
        ts = t
        for _ in range(self.substeps):
            q, v = self._stepper.step(accel, ts, q, v, h)
            ts += h
        return q, v

    def _advance_fused(self, q, v, tau, dt):
        """:meth:`advance` without locks, for a disturbance-free or A sin(v) plant.

        The same operations in the same order as the general path (tests hold them
        equal bit for bit), in four kernel calls and four ABA calls per RK4 step, or
        in one call of the compiled step where it is built (:mod:`ftc_pin.plant.native`).
        """
        model, data = self._model, self._data
        amp, d, c, fr = self._amp, self._damping, self._coulomb, self._friction
        sig, hs = self._sig, self._has_sig
        step = self._native
        if (
            self.native
            and step is not None
            and q.dtype == v.dtype == tau.dtype == _F8  # what the compiled step takes
            and (self.substeps, self.integrator) == self._native_for
        ):
            n = q.shape[0]
            q_out, v_out = np.empty(n), np.empty(n)
            step.advance(model, data, q, v, tau, dt, q_out, v_out)
            return q_out, v_out
        u, q2, v2, q3, v3, q4, v4 = self._buf
        aba = pin.aba
        h = dt / self.substeps
        for _ in range(self.substeps):
            q_out = np.empty_like(q)
            v_out = np.empty_like(v)
            joint_input(tau, v, amp, sig, hs, d, c, fr, u)
            a1 = aba(model, data, q, v, u)
            if self.integrator != "rk4":
                _euler(q, v, a1, h, q_out, v_out)
            else:
                h2 = 0.5 * h
                stage_input(q, v, v, a1, h2, q2, v2, tau, amp, sig, hs, d, c, fr, u)
                a2 = aba(model, data, q2, v2, u)
                stage_input(q, v, v2, a2, h2, q3, v3, tau, amp, sig, hs, d, c, fr, u)
                a3 = aba(model, data, q3, v3, u)
                stage_input(q, v, v3, a3, h, q4, v4, tau, amp, sig, hs, d, c, fr, u)
                a4 = aba(model, data, q4, v4, u)
                _combine(q, v, v2, v3, v4, a1, a2, a3, a4, h / 6.0, q_out, v_out)
            q, v = q_out, v_out
        return q, v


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
