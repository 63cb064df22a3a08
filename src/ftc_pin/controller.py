"""The adaptive dynamic sliding mode controller (DSMC) of the paper, for n joints.

Theorem 4 with the dead-zone adaptive laws (39)-(40), evaluated once per
control period as on a robot: the torque is held over the period (zero-order
hold) and the controller's own states chi, K_hat and xi_hat advance by explicit
Euler. With z = q - q_d:

    S      = z' + l z                                                  (5)
    J      = S + chi                                                   (7)
    chi'   = rho1 |S|^0.5 sgn(S) - rho2 |J|^0.5 sgn(J)    (element-wise)
    f      = -q_d'' + l (q' - q_d') + chi'
    w      = g + H f + C J,   g = -C q' - G - F                        (3)
    delta  = ||w||_inf + K_hat + eps
    gamma  = (xi_hat - 1) delta
    tau    = -w - (gamma + K_hat) sgn(J)                               (15)
    K_hat' = mu sum|J_i|            while ||J|| >= lambda1, else 0     (39)
    xi_hat'= beta delta sum|J_i|    while ||J|| >= lambda2, else 0     (40)

Fixes of the paper's typos (NOTES.md): f uses -q_d'' (the paper prints -q_d');
|S|^0.5 sgn(S) is element-wise; K_hat and xi_hat in (10)/(20) are estimation
errors, not the estimates. H, C, G come from Pinocchio (CRBA,
``computeCoriolisMatrix``, ``computeGeneralizedGravity``) and F from the URDF's
``<dynamics>``; nothing is hand-written for a particular arm.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import pinocchio as pin

from .exceptions import DimensionError, FtcPinError, GainError, NonFiniteError
from .gains import DSMCGains
from .robot import Robot

__all__ = ["AdaptiveDSMC", "DeadZoneNorm"]

DeadZoneNorm = Literal["inf", "1", "all"]
_DEAD_ZONES = ("inf", "1", "all")


class AdaptiveDSMC:
    """Adaptive dynamic sliding mode fault-tolerant controller (the paper's Theorem 4).

    Args:
        robot: the arm, from :func:`ftc_pin.load_robot`.
        gains: a :class:`DSMCGains`; e.g. ``DSMCGains.paper()``.
        dt: control period [s]; the states advance by explicit Euler over it.
        boundary_layer: ``None`` (the paper: sgn(J)) or a width phi > 0 [rad/s]
            to use sat(J / phi) in place of sgn(J), which reduces chattering.
        clip_to_effort: clip the torque to the URDF effort limits (off in the paper).
        dead_zone: how the dead-zone condition "|J_i| >= lambda" of (39)-(40) is
            read: ``"inf"`` adapt while max_i |J_i| >= lambda (default), ``"1"``
            while sum_i |J_i| >= lambda, ``"all"`` while every |J_i| >= lambda.

    Attributes:
        chi: the dynamic sliding variable chi [rad/s], shape (nv,).
        K_hat: estimate of the disturbance bound K [N m].
        xi_hat: estimate of xi = 1 / (1 - ||I - E||) (1 = no fault).
        time: controller time [s] (number of updates times dt).
    """

    def __init__(
        self,
        robot: Robot,
        gains: DSMCGains,
        dt: float,
        *,
        boundary_layer: float | None = None,
        clip_to_effort: bool = False,
        dead_zone: DeadZoneNorm = "inf",
    ) -> None:
        if not isinstance(gains, DSMCGains):
            raise GainError("gains", gains, "a DSMCGains instance")
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0.0:
            raise GainError("dt", dt, "a control period > 0 s")
        if boundary_layer is not None:
            phi = float(boundary_layer)
            if not np.isfinite(phi) or phi <= 0.0:
                raise GainError("boundary_layer", boundary_layer, "None or a width > 0 rad/s")
            boundary_layer = phi
        if dead_zone not in _DEAD_ZONES:
            raise GainError("dead_zone", dead_zone, f"one of {_DEAD_ZONES}")
        if clip_to_effort and not np.all(np.isfinite(robot.effort_limit)):
            bad = [n for n, e in zip(robot.joint_names, robot.effort_limit) if not np.isfinite(e)]
            raise GainError(
                "clip_to_effort", True, f"a robot with effort limits; joints {bad} have none"
            )
        self.robot = robot
        self.gains = gains
        self.dt = dt
        self.boundary_layer = boundary_layer
        self.clip_to_effort = bool(clip_to_effort)
        self.dead_zone: DeadZoneNorm = dead_zone
        self._n = robot.nv
        self._shape = (robot.nv,)
        self._l = gains.l_vector(self._n)
        self._model = robot.model
        self._data = robot.model.createData()
        self._friction = robot.has_friction
        self._config = robot.configuration
        self.reset()

    def __repr__(self) -> str:
        return (
            f"AdaptiveDSMC(robot={self.robot.name!r}, gains={self.gains!r}, dt={self.dt}, "
            f"boundary_layer={self.boundary_layer}, clip_to_effort={self.clip_to_effort}, "
            f"dead_zone={self.dead_zone!r})"
        )

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the initial state: chi = 0, K_hat = K0, xi_hat = xi0, time = 0."""
        self.chi = np.zeros(self._n)
        self.K_hat = self.gains.K0
        self.xi_hat = self.gains.xi0
        self.time = 0.0
        self._steps = 0

    def states(self) -> dict[str, np.ndarray | float]:
        """The controller's own states, copied: ``chi``, ``K_hat``, ``xi_hat``."""
        return {"chi": self.chi.copy(), "K_hat": self.K_hat, "xi_hat": self.xi_hat}

    def state_layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        """Names and shapes of the entries of :meth:`state_vector`, for recorders."""
        return (("chi", (self._n,)), ("K_hat", ()), ("xi_hat", ()))

    def state_vector(self, out: np.ndarray) -> None:
        """Write chi, K_hat, xi_hat into ``out`` (size nv + 2)."""
        n = self._n
        out[:n] = self.chi
        out[n] = self.K_hat
        out[n + 1] = self.xi_hat

    # ----------------------------------------------------------------- update
    def update(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
    ) -> np.ndarray:
        """One control period: the torque to hold over [t, t + dt), then advance the states.

        Args:
            q, v: measured joint positions [rad or m] and velocities, size nv.
            q_ref, v_ref, a_ref: reference position, velocity, acceleration.

        Returns:
            The commanded torque tau [N m], size nv (a new array).

        Raises:
            DimensionError: a vector of the wrong size.
            NonFiniteError: NaN or infinity in an input (the states are unchanged).
        """
        shp = self._shape
        try:
            ok = (
                q.shape == shp
                and v.shape == shp
                and q_ref.shape == shp
                and v_ref.shape == shp
                and a_ref.shape == shp
            )
        except AttributeError:
            ok = False
        if not ok:
            q, v, q_ref, v_ref, a_ref = self._coerce(q, v, q_ref, v_ref, a_ref)
        g = self.gains
        l = self._l
        ez = v - v_ref
        S = l * (q - q_ref)
        S += ez
        J = S + self.chi
        # rho1 |S|^0.5 sgn S - rho2 |J|^0.5 sgn J, element-wise
        chi_dot = np.copysign(np.sqrt(np.abs(S)), S)
        chi_dot *= g.rho1
        chi_dot -= g.rho2 * np.copysign(np.sqrt(np.abs(J)), J)
        f = l * ez
        f += chi_dot
        f -= a_ref

        model, data = self._model, self._data
        qp = self._config(q)
        H = pin.crba(model, data, qp)
        C = pin.computeCoriolisMatrix(model, data, qp, v)
        G = pin.computeGeneralizedGravity(model, data, qp)
        # w = g + H f + C J with g = -C q' - G - F
        w = H @ f
        w += C @ (J - v)
        w -= G
        if self._friction:
            w -= self.robot.friction(v)
        K_hat = self.K_hat
        delta = max(map(abs, w.tolist())) + K_hat + g.eps
        gain = (self.xi_hat - 1.0) * delta + K_hat  # gamma + K_hat
        if self.boundary_layer is None:
            tau = np.sign(J)
        else:
            tau = J / self.boundary_layer
            np.clip(tau, -1.0, 1.0, out=tau)
        tau *= gain
        tau += w
        np.negative(tau, out=tau)  # tau = -w - (gamma + K_hat) sgn(J)
        if self.clip_to_effort:
            lim = self.robot.effort_limit
            np.clip(tau, -lim, lim, out=tau)

        if not tau @ tau < math.inf:  # NaN or inf anywhere (NaN compares False)
            self._diagnose(q, v, q_ref, v_ref, a_ref)
            raise FtcPinError(
                f"AdaptiveDSMC produced a non-finite torque at t = {self.time:.6g} s from finite "
                f"inputs (K_hat = {self.K_hat!r}, xi_hat = {self.xi_hat!r})"
            )

        # dead zones (39)-(40) and explicit Euler
        absJ = np.abs(J).tolist()
        sumJ = sum(absJ)
        dz = self.dead_zone
        size = max(absJ) if dz == "inf" else (sumJ if dz == "1" else min(absJ))
        dt = self.dt
        if size >= g.lambda1:
            self.K_hat = K_hat + dt * g.mu * sumJ
        if size >= g.lambda2:
            self.xi_hat += dt * g.beta * delta * sumJ
        self.chi += dt * chi_dot
        self._steps += 1
        self.time = self._steps * dt
        return tau

    def _coerce(self, *vectors: object) -> tuple[np.ndarray, ...]:
        names = ("q", "v", "q_ref", "v_ref", "a_ref")
        out = []
        for name, x in zip(names, vectors):
            arr = np.asarray(x, dtype=float)
            if arr.shape != self._shape:
                raise DimensionError(name, arr.shape, self._shape)
            out.append(arr)
        return tuple(out)

    def _diagnose(self, *vectors: np.ndarray) -> None:
        names = ("q", "v", "q_ref", "v_ref", "a_ref")
        for name, x in zip(names, vectors):
            x = np.asarray(x, dtype=float)
            bad = np.flatnonzero(~np.isfinite(x))
            if bad.size:
                i = int(bad[0])
                raise NonFiniteError(name, i, float(x[i]), self.robot.joint_names[i])
