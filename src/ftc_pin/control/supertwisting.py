"""Super-twisting (second-order) sliding mode on the computed-torque model.

With S = z' + l z [rad/s] and the super-twisting algorithm (Levant) acting in
acceleration units:

    u   = -k1 |S|^0.5 sgn(S) + w,       w' = -k2 sgn(S),   |w| <= w_max
    tau = H (a_ref - l z' + u) + C v + G + F,   clipped to the effort limits

Unlike first-order sliding mode, the control is continuous in S (the
discontinuity is integrated), so it needs no boundary layer. For a
perturbation whose derivative is bounded by L [rad/s^3], the classic choice
k1 = 1.5 sqrt(L), k2 = 1.1 L gives finite-time convergence of S and S'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import GainError
from ..robot.model import Robot
from .baselines import _has_limits, _ModelBased, _per_joint, _vector
from .workspace import design_for

__all__ = ["STAGains", "SuperTwistingSMC"]


@dataclass(frozen=True)
class STAGains:
    """Super-twisting gains.

    Attributes:
        l: surface slope [1/s]; one or per joint.
        k1: gain of |S|^0.5 sgn S [(rad/s)^0.5 / s].
        k2: gain of the integrated sgn S [rad/s^2 per s].
        w_max: clamp of the integral term w [rad/s^2] (anti-windup); inf for none.
    """

    l: float | tuple[float, ...]
    k1: float | tuple[float, ...]
    k2: float | tuple[float, ...]
    w_max: float = math.inf
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        for n in ("l", "k1", "k2"):
            object.__setattr__(self, n, _per_joint(n, getattr(self, n)))
        try:
            w = float(self.w_max)
        except (TypeError, ValueError):
            w = math.nan
        if not w > 0:
            raise GainError("w_max", self.w_max, "a number > 0 rad/s^2 (inf: none)")
        object.__setattr__(self, "w_max", w)


class SuperTwistingSMC(_ModelBased):
    """Super-twisting sliding mode control (module docstring).

    Args:
        robot: the controller's model.
        gains: :class:`STAGains`.
        dt: control period [s].
        clip_to_effort: clip the torque to the URDF effort limits.
    """

    def __init__(self, robot: Robot, gains: STAGains, dt: float, *, clip_to_effort: bool = False):
        if not isinstance(gains, STAGains):
            raise GainError("gains", gains, "an STAGains instance")
        super().__init__(robot, dt, clip_to_effort)
        self.gains = gains
        self._l = _vector("l", gains.l, self._n)
        self._k1 = _vector("k1", gains.k1, self._n)
        self._k2 = _vector("k2", gains.k2, self._n)
        self.reset()

    def __repr__(self) -> str:
        return f"SuperTwistingSMC(robot={self.robot.name!r}, gains={self.gains!r}, dt={self.dt})"

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        dt: float,
        *,
        omega_scale: float = 1.0,
        L_scale: float = 1.0,
        **design_options: float,
    ) -> SuperTwistingSMC:
        """l_i = omega_i, and L_i = omega_i m_i k_i (the robust torque's acceleration,
        changing at the loop's bandwidth): k1 = 1.5 sqrt(L), k2 = 1.1 L, w_max = 2 max L.
        """
        d = design_for(cls, robot, dt, design_options, omega_scale=omega_scale, L_scale=L_scale)
        w = d.omega * omega_scale
        L = w * np.asarray(d.stats.minv_max) * d.robust
        if L_scale != 1.0:
            L = L_scale * L
        gains = STAGains(
            l=tuple(map(float, w)),
            k1=tuple(map(float, 1.5 * np.sqrt(L))),
            k2=tuple(map(float, 1.1 * L)),
            w_max=float(2.0 * L.max()),
            name="for_robot",
        )
        return cls(robot, gains, dt, clip_to_effort=_has_limits(robot))

    def reset(self) -> None:
        super().reset()
        self._w = np.zeros(self._n)

    def state_layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        return (("w", (self._n,)),)

    def state_vector(self, out: np.ndarray) -> None:
        out[:] = self._w

    def compute(self, q, v, q_ref, v_ref, a_ref, terms=None) -> np.ndarray:
        H, C, G, F = self._terms(q, v) if terms is None else terms[2:6]
        if self._held.size:
            H = self._inertia(H, None if terms is None else terms.Minv)
        zd = v - v_ref
        S = zd + self._l * (q - q_ref)
        sg = np.sign(S)
        u = -self._k1 * np.sqrt(np.abs(S)) * sg + self._w
        self._w = np.clip(self._w - self.dt * self._k2 * sg, -self.gains.w_max, self.gains.w_max)
        return self._finish(H @ (a_ref - self._l * zd + u) + C @ v + G + F)
