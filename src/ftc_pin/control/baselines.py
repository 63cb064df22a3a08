"""Baseline controllers with the same interface as :class:`~ftc_pin.AdaptiveDSMC`.

- :class:`ComputedTorquePD`: computed-torque control with PD feedback, the standard baseline.
- :class:`SlidingModeControl`: classical SMC on S = z' + l z with a fixed switching gain.

The DSMC with its adaptation switched off, :class:`~ftc_pin.control.dsmc.FixedDSMC`,
lives beside the adaptive law in :mod:`ftc_pin.control.dsmc`.

The named presets are hand-picked starting points, not tuned: they were
chosen by rule of thumb (a natural frequency, a switching gain) for one robot
at one rate, and a fair comparison must not use them as they are.

Every model term comes from Pinocchio (CRBA, ``computeCoriolisMatrix``,
``computeGeneralizedGravity``) and the URDF friction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import GainError
from ..robot.model import Robot
from ..robot.terms import DynamicsTerms
from .base import Controller
from .gains import _positive
from .workspace import design_for

__all__ = ["CTCGains", "ComputedTorquePD", "SMCGains", "SlidingModeControl"]


def _per_joint(name: str, value: float | Sequence[float]) -> float | tuple[float, ...]:
    if isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, str):
        if len(value) == 0:
            raise GainError(name, value, "a positive number or a non-empty sequence of them")
        return tuple(_positive(f"{name}[{i}]", x) for i, x in enumerate(value))
    return _positive(name, value)


def _vector(name: str, value: float | tuple[float, ...], n: int) -> np.ndarray:
    if isinstance(value, tuple):
        if len(value) != n:
            raise GainError(name, value, f"one value or {n} values (one per joint)")
        return np.array(value, dtype=float)
    return np.full(n, float(value))


@dataclass(frozen=True)
class CTCGains:
    """Computed-torque PD gains: a = a_ref + kd (v_ref - v) + kp (q_ref - q).

    Attributes:
        kp: position gain per joint or for all [1/s^2].
        kd: velocity gain per joint or for all [1/s].
    """

    kp: float | tuple[float, ...]
    kd: float | tuple[float, ...]
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _per_joint("kp", self.kp))
        object.__setattr__(self, "kd", _per_joint("kd", self.kd))

    @classmethod
    def two_link(cls) -> CTCGains:
        """Untuned: omega_n = 10 rad/s, critically damped (kp = 100, kd = 20)."""
        return cls(kp=100.0, kd=20.0, name="two_link")

    @classmethod
    def panda(cls) -> CTCGains:
        """Untuned: omega_n = 20 rad/s, critically damped (kp = 400, kd = 40)."""
        return cls(kp=400.0, kd=40.0, name="panda")


@dataclass(frozen=True)
class SMCGains:
    """Classical sliding mode gains: S = z' + l z, tau = model - k sat(S / phi).

    Attributes:
        l: surface slope per joint or for all [1/s].
        k: switching gain per joint or for all [N m].
        phi: boundary-layer width [rad/s]; 0 means pure sgn(S).
    """

    l: float | tuple[float, ...]
    k: float | tuple[float, ...]
    phi: float | tuple[float, ...] = 0.0
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "l", _per_joint("l", self.l))
        object.__setattr__(self, "k", _per_joint("k", self.k))
        phis = self.phi if isinstance(self.phi, (tuple, list, np.ndarray)) else (self.phi,)
        out = []
        for x in phis:
            try:
                v = float(x)
            except (TypeError, ValueError):
                v = math.nan
            if not math.isfinite(v) or v < 0.0:
                raise GainError("phi", self.phi, "a finite width >= 0 rad/s (0 = sgn)")
            out.append(v)
        object.__setattr__(
            self, "phi", out[0] if len(out) == 1 and np.ndim(self.phi) == 0 else tuple(out)
        )

    @classmethod
    def two_link(cls) -> SMCGains:
        """Untuned: l = 3, k = 20 N m, phi = 0.05 rad/s."""
        return cls(l=3.0, k=20.0, phi=0.05, name="two_link")

    @classmethod
    def panda(cls) -> SMCGains:
        """Untuned: l = 10; k = 20 N m on shoulder and elbow, 3 N m on the wrists; phi = 0.1."""
        return cls(l=10.0, k=(20.0, 20.0, 20.0, 20.0, 3.0, 3.0, 3.0), phi=0.1, name="panda")


class _ModelBased(Controller):
    """Shared plumbing: input checks, the Pinocchio terms, effort clipping."""

    def __init__(self, robot: Robot, dt: float, clip_to_effort: bool) -> None:
        super().__init__(robot, dt)
        if not isinstance(clip_to_effort, (bool, np.bool_)):
            raise GainError("clip_to_effort", clip_to_effort, "True or False")
        if clip_to_effort and not np.all(np.isfinite(robot.effort_limit)):
            raise GainError("clip_to_effort", True, "a robot with effort limits on every joint")
        self._clip = bool(clip_to_effort)
        self._dynamics = DynamicsTerms(robot)
        self._find_held_joints()

    @property
    def clip_to_effort(self) -> bool:
        """Whether the torque is clipped to the URDF effort limits (fixed at construction)."""
        return self._clip

    def __reduce__(self):
        """Pickle as its constructor's arguments (the Pinocchio data is rebuilt)."""
        return (_rebuild, (type(self), self.robot, self.gains, self.dt, self._clip))

    def _check(self, *vectors: np.ndarray) -> tuple[np.ndarray, ...]:
        names = ("q", "v", "q_ref", "v_ref", "a_ref")
        return tuple(self.robot.check_vector(n, x) for n, x in zip(names, vectors))

    def update(self, q, v, q_ref, v_ref, a_ref) -> np.ndarray:
        """The torque [N m] for the measured state and the reference (inputs checked)."""
        return self.compute(*self._check(q, v, q_ref, v_ref, a_ref))

    def _terms(self, q: np.ndarray, v: np.ndarray):
        return self._dynamics(q, v)[2:6]

    def _finish(self, tau: np.ndarray) -> np.ndarray:
        if self._clip:
            lim = self.robot.effort_limit
            np.clip(tau, -lim, lim, out=tau)
        self._steps += 1
        return tau


class ComputedTorquePD(_ModelBased):
    """tau = H (a_ref + kd (v_ref - v) + kp (q_ref - q)) + C v + G + F.

    Args:
        robot: the arm.
        gains: :class:`CTCGains`.
        dt: control period [s].
        clip_to_effort: clip the torque to the URDF effort limits.
    """

    def __init__(self, robot: Robot, gains: CTCGains, dt: float, *, clip_to_effort: bool = False):
        if not isinstance(gains, CTCGains):
            raise GainError("gains", gains, "a CTCGains instance")
        super().__init__(robot, dt, clip_to_effort)
        self.gains = gains
        self._kp = _vector("kp", gains.kp, self._n)
        self._kd = _vector("kd", gains.kd, self._n)

    def __repr__(self) -> str:
        return f"ComputedTorquePD(robot={self.robot.name!r}, gains={self.gains!r}, dt={self.dt})"

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        dt: float,
        *,
        omega_scale: float = 1.0,
        zeta: float = 1.0,
        **design_options: float,
    ) -> ComputedTorquePD:
        """Critically damped PD at the bandwidth of :func:`~ftc_pin.control.workspace.design`.

        kp_i = w_i^2, kd_i = 2 zeta w_i with w_i = omega_scale omega_i; clipped to the
        effort limits where the URDF has them. The scales are what a tuner searches.
        """
        d = design_for(cls, robot, dt, design_options, omega_scale=omega_scale, zeta=zeta)
        w = d.omega * omega_scale
        kd = 2 * w if zeta == 1.0 else 2 * zeta * w
        gains = CTCGains(kp=tuple(map(float, w**2)), kd=tuple(map(float, kd)), name="for_robot")
        return cls(robot, gains, dt, clip_to_effort=_has_limits(robot))

    def compute(self, q, v, q_ref, v_ref, a_ref, terms=None) -> np.ndarray:
        H, C, G, F = self._terms(q, v) if terms is None else terms[2:6]
        if self._held.size:
            H = self._inertia(H, None if terms is None else terms.Minv)
        a = a_ref + self._kd * (v_ref - v) + self._kp * (q_ref - q)
        return self._finish(H @ a + C @ v + G + F)


class SlidingModeControl(_ModelBased):
    """tau = H (a_ref - l z') + C v + G + F - k sat(S / phi), S = z' + l z.

    Args:
        robot: the arm.
        gains: :class:`SMCGains` (phi = 0 is pure sgn).
        dt: control period [s].
        clip_to_effort: clip the torque to the URDF effort limits.
    """

    def __init__(self, robot: Robot, gains: SMCGains, dt: float, *, clip_to_effort: bool = False):
        if not isinstance(gains, SMCGains):
            raise GainError("gains", gains, "an SMCGains instance")
        super().__init__(robot, dt, clip_to_effort)
        self.gains = gains
        self._l = _vector("l", gains.l, self._n)
        self._k = _vector("k", gains.k, self._n)
        self._phi = _vector("phi", gains.phi, self._n) if isinstance(gains.phi, tuple) else None

    def __repr__(self) -> str:
        return f"SlidingModeControl(robot={self.robot.name!r}, gains={self.gains!r}, dt={self.dt})"

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        dt: float,
        *,
        omega_scale: float = 1.0,
        layer_scale: float = 1.0,
        **design_options: float,
    ) -> SlidingModeControl:
        """SMC with l_i = omega_i, k_i = the robust gain and a period-sized layer phi_i.

        From :func:`~ftc_pin.control.workspace.design`: the layer phi_i = 2 dt m_i k_i
        keeps one period of switching inside half the layer, so the discrete loop
        does not chatter across it. ``omega_scale`` and ``layer_scale`` scale l and
        phi; the design option ``robust_fraction`` sets k.
        """
        d = design_for(
            cls, robot, dt, design_options, omega_scale=omega_scale, layer_scale=layer_scale
        )
        gains = SMCGains(
            l=tuple(map(float, d.omega * omega_scale)),
            k=tuple(map(float, d.robust)),
            phi=tuple(map(float, d.layer * layer_scale)),
            name="for_robot",
        )
        return cls(robot, gains, dt, clip_to_effort=_has_limits(robot))

    def compute(self, q, v, q_ref, v_ref, a_ref, terms=None) -> np.ndarray:
        H, C, G, F = self._terms(q, v) if terms is None else terms[2:6]
        if self._held.size:
            H = self._inertia(H, None if terms is None else terms.Minv)
        z = q - q_ref
        zd = v - v_ref
        S = zd + self._l * z
        phi = self.gains.phi if self._phi is None else self._phi
        if np.all(phi == 0.0):
            s = np.sign(S)
        else:
            s = np.clip(S / np.where(phi > 0, phi, 1.0), -1.0, 1.0)
            s = np.where(phi > 0, s, np.sign(S))
        return self._finish(H @ (a_ref - self._l * zd) + C @ v + G + F - self._k * s)


def _has_limits(robot: Robot) -> bool:
    return bool(np.all(np.isfinite(robot.effort_limit)))


def _rebuild(cls: type, robot: Robot, gains: object, dt: float, clip: bool):
    return cls(robot, gains, dt, clip_to_effort=clip)
