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

from . import _kernels
from .exceptions import DimensionError, FtcPinError, GainError, NonFiniteError
from .gains import DSMCGains
from .robot import Robot

__all__ = ["AdaptiveDSMC", "DeadZoneNorm", "Law"]

DeadZoneNorm = Literal["inf", "1", "all"]
_DEAD_ZONES = ("inf", "1", "all")
Law = Literal["paper", "per_joint"]
_LAWS = ("paper", "per_joint")


class AdaptiveDSMC:
    """Adaptive dynamic sliding mode fault-tolerant controller (the paper's Theorem 4).

    Args:
        robot: the arm, from :func:`ftc_pin.load_robot`.
        gains: a :class:`DSMCGains`; e.g. ``DSMCGains.paper()``.
        dt: control period [s]; the states advance by explicit Euler over it.
        law: ``"paper"`` (default): the paper's scalar law above. ``"per_joint"``:
            the generalisation of ``docs/per_joint_law.md``, with one delta_i,
            K_hat_i and xi_hat_i per joint (delta_i = |w_i| + K_hat_i + eps,
            K_hat_i' = mu |J_i|, xi_hat_i' = beta delta_i |J_i|, each with its
            own dead zone |J_i| >= lambda).
        boundary_layer: ``None`` (the paper: sgn(J)), a width phi > 0 [rad/s]
            to use sat(J / phi) in place of sgn(J), which reduces chattering,
            or ``"auto"``: a per-joint width sized to the control period,
            phi_i = layer_scale dt (H^-1)_ii (gamma_i + K_hat_i), so that one
            period of switching cannot carry J_i across the layer.
        layer_scale: the factor c of the ``"auto"`` layer (> 0.5; default 2).
        clip_to_effort: clip the torque to the URDF effort limits (off in the
            paper). With ``law="per_joint"`` a joint's estimates also stop
            adapting while its torque is clipped (anti-windup).
        dead_zone: how the dead-zone condition "|J_i| >= lambda" of (39)-(40) is
            read by the paper's law: ``"inf"`` adapt while max_i |J_i| >= lambda
            (default), ``"1"`` while sum_i |J_i| >= lambda, ``"all"`` while every
            |J_i| >= lambda. (The per-joint law reads it per joint.)
        adapt: ``False`` holds K_hat and xi_hat at K0 and xi0 (the ablation of
            :class:`~ftc_pin.baselines.FixedDSMC`).
        backend: ``"auto"`` (default) runs the vector algebra in a compiled
            numba kernel when numba is installed (``pip install 'ftc_pin[fast]'``),
            else in numpy; ``"numpy"`` or ``"numba"`` force one. Both give the same
            torques to round-off (tested to 1e-12).

    Attributes:
        chi: the dynamic sliding variable chi [rad/s], shape (nv,).
        K_hat: estimate of the disturbance bound K [N m] (shape (nv,) per joint).
        xi_hat: estimate of xi = 1 / (1 - ||I - E||), 1 = no fault (shape (nv,)
            per joint, where it estimates 1 / e_i).
        time: controller time [s] (number of updates times dt).
    """

    def __init__(
        self,
        robot: Robot,
        gains: DSMCGains,
        dt: float,
        *,
        law: Law = "paper",
        boundary_layer: float | Literal["auto"] | None = None,
        layer_scale: float = 2.0,
        clip_to_effort: bool = False,
        dead_zone: DeadZoneNorm = "inf",
        adapt: bool = True,
        backend: Literal["auto", "numpy", "numba"] = "auto",
    ) -> None:
        if not isinstance(gains, DSMCGains):
            raise GainError("gains", gains, "a DSMCGains instance")
        dt = float(dt)
        if not np.isfinite(dt) or dt <= 0.0:
            raise GainError("dt", dt, "a control period > 0 s")
        if law not in _LAWS:
            raise GainError("law", law, f"one of {_LAWS}")
        if boundary_layer is not None and boundary_layer != "auto":
            try:
                phi = float(boundary_layer)
            except (TypeError, ValueError):
                phi = math.nan
            if not np.isfinite(phi) or phi <= 0.0:
                raise GainError(
                    "boundary_layer", boundary_layer, "None, 'auto' or a width > 0 rad/s"
                )
            boundary_layer = phi
        layer_scale = float(layer_scale)
        if not (np.isfinite(layer_scale) and layer_scale > 0.5):
            raise GainError("layer_scale", layer_scale, "a number > 0.5")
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
        self.law: Law = law
        self.boundary_layer = boundary_layer
        self.layer_scale = layer_scale
        self.clip_to_effort = bool(clip_to_effort)
        self.dead_zone: DeadZoneNorm = dead_zone
        self.adapt = bool(adapt)
        self._n = robot.nv
        self._shape = (robot.nv,)
        self._l = gains.l_vector(self._n)
        self._model = robot.model
        self._data = robot.model.createData()
        self._friction = robot.has_friction
        self._config = robot.configuration
        if backend not in ("auto", "numpy", "numba"):
            raise GainError("backend", backend, "'auto', 'numpy' or 'numba'")
        if backend == "numba" and not _kernels.HAVE_NUMBA:
            raise GainError("backend", backend, "numba installed (pip install 'ftc_pin[fast]')")
        self.backend = "numba" if backend != "numpy" and _kernels.HAVE_NUMBA else "numpy"
        self._compiled = self.backend == "numba"
        self._auto_layer = boundary_layer == "auto"
        self._plain_q = robot.nq == robot.nv  # no continuous joint: q is Pinocchio's q
        if self.backend == "numba":
            n = self._n
            phi = self.boundary_layer if isinstance(self.boundary_layer, float) else 0.0
            switch = 0 if boundary_layer is None else (2 if boundary_layer == "auto" else 1)
            self._p = np.concatenate(
                (
                    self._l,
                    [
                        gains.rho1,
                        gains.rho2,
                        gains.eps,
                        gains.mu,
                        gains.beta,
                        gains.lambda1,
                        gains.lambda2,
                        dt,
                        phi,
                        layer_scale,
                    ],
                    [
                        law == "per_joint",
                        switch,
                        _DEAD_ZONES.index(dead_zone),
                        clip_to_effort,
                        self.adapt,
                    ],
                    np.asarray(robot.effort_limit, dtype=float),
                )
            ).astype(float)
            self._zeros = np.zeros(n)
            self._eye = np.eye(n)
        self.reset()

    def __repr__(self) -> str:
        return (
            f"AdaptiveDSMC(robot={self.robot.name!r}, gains={self.gains!r}, dt={self.dt}, "
            f"law={self.law!r}, boundary_layer={self.boundary_layer!r}, "
            f"clip_to_effort={self.clip_to_effort}, "
            f"dead_zone={self.dead_zone!r})"
        )

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the initial state: chi = 0, K_hat = K0, xi_hat = xi0, time = 0."""
        n = self._n
        est = n if self.law == "per_joint" else 1
        self._st = np.zeros(n + 2 * est)
        self._st[n : n + est] = self.gains.K0
        self._st[n + est :] = self.gains.xi0
        self._steps = 0

    # the states live in one array (the compiled kernel updates it in place)
    @property
    def chi(self) -> np.ndarray:
        """The dynamic sliding variable chi [rad/s] (a view of the controller's state)."""
        return self._st[: self._n]

    @chi.setter
    def chi(self, value: np.ndarray) -> None:
        self._st[: self._n] = value

    @property
    def K_hat(self) -> float | np.ndarray:
        """Estimate of the disturbance bound [N m]: a float, or per joint a view (nv,)."""
        n = self._n
        if self.law == "per_joint":
            return self._st[n : 2 * n]
        return float(self._st[n])

    @K_hat.setter
    def K_hat(self, value: float | np.ndarray) -> None:
        n = self._n
        if self.law == "per_joint":
            self._st[n : 2 * n] = value
        else:
            self._st[n] = value

    @property
    def xi_hat(self) -> float | np.ndarray:
        """Estimate of xi (1 = no fault): a float, or per joint a view (nv,)."""
        n = self._n
        if self.law == "per_joint":
            return self._st[2 * n :]
        return float(self._st[n + 1])

    @xi_hat.setter
    def xi_hat(self, value: float | np.ndarray) -> None:
        n = self._n
        if self.law == "per_joint":
            self._st[2 * n :] = value
        else:
            self._st[n + 1] = value

    def states(self) -> dict[str, np.ndarray | float]:
        """The controller's own states, copied: ``chi``, ``K_hat``, ``xi_hat``."""
        return {
            "chi": self.chi.copy(),
            "K_hat": np.copy(self.K_hat),
            "xi_hat": np.copy(self.xi_hat),
        }

    def state_layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        """Names and shapes of the entries of :meth:`state_vector`, for recorders."""
        est = (self._n,) if self.law == "per_joint" else ()
        return (("chi", (self._n,)), ("K_hat", est), ("xi_hat", est))

    def state_vector(self, out: np.ndarray) -> None:
        """Write chi, K_hat, xi_hat into ``out`` (size nv + 2, or 3 nv per joint)."""
        out[:] = self._st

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
        model, data = self._model, self._data
        qp = q if self._plain_q else self._config(q)
        H = pin.crba(model, data, qp)
        C = pin.computeCoriolisMatrix(model, data, qp, v)
        G = pin.computeGeneralizedGravity(model, data, qp)
        if self._compiled:
            F = self.robot.friction(v) if self._friction else self._zeros
            minv = pin.computeMinverse(model, data, qp) if self._auto_layer else self._eye
            tau = np.empty(self._n)
            if _kernels.dsmc_step(
                q, v, q_ref, v_ref, a_ref, H, C, G, F, minv, self._st, self._p, tau
            ):
                self._raise_non_finite(q, v, q_ref, v_ref, a_ref)
            self._steps += 1
            return tau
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
        # w = g + H f + C J with g = -C q' - G - F
        w = H @ f
        w += C @ (J - v)
        w -= G
        if self._friction:
            w -= self.robot.friction(v)
        if self.law == "per_joint":
            tau = self._per_joint(w, J, qp, q, v, q_ref, v_ref, a_ref)
        else:
            tau = self._paper(w, J, qp, q, v, q_ref, v_ref, a_ref)
        self.chi += self.dt * chi_dot
        self._steps += 1
        return tau

    @property
    def time(self) -> float:
        """Controller time [s]: the number of updates since reset times dt."""
        return self._steps * self.dt

    def _switch(self, J: np.ndarray, gain, qp: np.ndarray) -> np.ndarray:
        """sgn(J), or sat(J / phi) with a fixed or period-sized ("auto") layer."""
        if self.boundary_layer is None:
            return np.sign(J)
        if self.boundary_layer == "auto":
            minv = pin.computeMinverse(self._model, self._data, qp)
            phi = (self.layer_scale * self.dt) * np.diagonal(minv) * gain
            np.maximum(phi, 1e-9, out=phi)
        else:
            phi = self.boundary_layer
        s = J / phi
        np.clip(s, -1.0, 1.0, out=s)
        return s

    def _paper(self, w, J, qp, q, v, q_ref, v_ref, a_ref) -> np.ndarray:
        """The paper's scalar switching and adaptation; advances K_hat, xi_hat."""
        g = self.gains
        K_hat = self.K_hat
        delta = max(map(abs, w.tolist())) + K_hat + g.eps
        gain = (self.xi_hat - 1.0) * delta + K_hat  # gamma + K_hat
        tau = self._switch(J, gain, qp)
        tau *= gain
        tau += w
        np.negative(tau, out=tau)  # tau = -w - (gamma + K_hat) sgn(J)
        if self.clip_to_effort:
            lim = self.robot.effort_limit
            np.clip(tau, -lim, lim, out=tau)

        if not tau @ tau < math.inf:  # NaN or inf anywhere (NaN compares False)
            self._raise_non_finite(q, v, q_ref, v_ref, a_ref)

        # dead zones (39)-(40) and explicit Euler
        absJ = np.abs(J).tolist()
        sumJ = sum(absJ)
        dz = self.dead_zone
        size = max(absJ) if dz == "inf" else (sumJ if dz == "1" else min(absJ))
        dt = self.dt
        if self.adapt and size >= g.lambda1:
            self.K_hat = K_hat + dt * g.mu * sumJ
        if self.adapt and size >= g.lambda2:
            self.xi_hat += dt * g.beta * delta * sumJ
        return tau

    def _per_joint(self, w, J, qp, q, v, q_ref, v_ref, a_ref) -> np.ndarray:
        """Per-joint delta_i, K_hat_i, xi_hat_i (docs/per_joint_law.md); advances them."""
        g = self.gains
        K_hat = self.K_hat
        delta = np.abs(w)
        delta += K_hat
        delta += g.eps
        gain = (self.xi_hat - 1.0) * delta
        gain += K_hat  # gamma_i + K_hat_i
        tau = self._switch(J, gain, qp)
        tau *= gain
        tau += w
        np.negative(tau, out=tau)
        free = None
        if self.clip_to_effort:
            lim = self.robot.effort_limit
            clipped = np.clip(tau, -lim, lim)
            free = clipped == tau
            tau = clipped
        if not tau @ tau < math.inf:  # NaN or inf anywhere (NaN compares False)
            self._raise_non_finite(q, v, q_ref, v_ref, a_ref)
        if not self.adapt:
            return tau
        absJ = np.abs(J)
        on1 = absJ >= g.lambda1
        on2 = absJ >= g.lambda2
        if free is not None:
            on1 &= free
            on2 &= free
        dt = self.dt
        self.K_hat = K_hat + (dt * g.mu) * (absJ * on1)
        self.xi_hat = self.xi_hat + (dt * g.beta) * (delta * absJ * on2)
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

    def _raise_non_finite(self, *vectors: np.ndarray) -> None:
        """Name the non-finite input; if all inputs are finite, say so. Always raises."""
        names = ("q", "v", "q_ref", "v_ref", "a_ref")
        for name, x in zip(names, vectors):
            x = np.asarray(x, dtype=float)
            bad = np.flatnonzero(~np.isfinite(x))
            if bad.size:
                i = int(bad[0])
                raise NonFiniteError(name, i, float(x[i]), self.robot.joint_names[i])
        raise FtcPinError(
            f"AdaptiveDSMC produced a non-finite torque at t = {self.time:.6g} s from finite "
            f"inputs (K_hat = {self.K_hat!r}, xi_hat = {self.xi_hat!r})"
        )
