"""Computed-torque PID with anti-windup: the baseline a reviewer asks for first.

    a   = a_ref - kd z' - kp z - ki I,        z = q - q_ref
    tau = H a + C v + G + F,                   clipped to the effort limits
    I'  = z                                    while no joint is saturated in that
                                               direction (conditional integration),
    |ki_i I_i| <= i_limit_i                    (a clamp on the integral's acceleration)

The integral absorbs a constant torque the model does not know (an unmodelled
payload, a bias, a loss of effectiveness under gravity), which a PD leaves as
a steady error. Anti-windup: the integral freezes on a joint while its torque
is clipped and the error would push it further (Astrom and Hagglund's
conditional integration), and it is clamped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import GainError
from ..robot.model import Robot
from .baselines import _has_limits, _ModelBased, _per_joint, _vector
from .workspace import design_for

__all__ = ["ComputedTorquePID", "PIDGains"]


@dataclass(frozen=True)
class PIDGains:
    """Computed-torque PID gains.

    Attributes:
        kp: position gain [1/s^2]; one or per joint.
        kd: velocity gain [1/s].
        ki: integral gain [1/s^3].
        i_limit: clamp of ki I per joint [rad/s^2].
    """

    kp: float | tuple[float, ...]
    kd: float | tuple[float, ...]
    ki: float | tuple[float, ...]
    i_limit: float | tuple[float, ...] = math.inf
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        for n in ("kp", "kd", "ki"):
            object.__setattr__(self, n, _per_joint(n, getattr(self, n)))
        lim = self.i_limit
        if isinstance(lim, (tuple, list)):
            lim = tuple(float(x) for x in lim)
            bad = [x for x in lim if not x > 0]
        else:
            try:
                lim = float(lim)
            except (TypeError, ValueError):
                raise GainError("i_limit", self.i_limit, "a number > 0 (inf: none)") from None
            bad = [] if lim > 0 else [lim]
        if bad:
            raise GainError("i_limit", self.i_limit, "values > 0 rad/s^2 (inf: none)")
        object.__setattr__(self, "i_limit", lim)


class ComputedTorquePID(_ModelBased):
    """Computed-torque PID with conditional integration and a clamped integral (module doc).

    Args:
        robot: the controller's model.
        gains: :class:`PIDGains`.
        dt: control period [s].
        clip_to_effort: clip the torque to the URDF effort limits.
    """

    def __init__(self, robot: Robot, gains: PIDGains, dt: float, *, clip_to_effort: bool = False):
        if not isinstance(gains, PIDGains):
            raise GainError("gains", gains, "a PIDGains instance")
        super().__init__(robot, dt, clip_to_effort)
        self.gains = gains
        self._kp = _vector("kp", gains.kp, self._n)
        self._kd = _vector("kd", gains.kd, self._n)
        self._ki = _vector("ki", gains.ki, self._n)
        lim = gains.i_limit
        self._ilim = (
            _vector("i_limit", lim, self._n) if isinstance(lim, tuple) else np.full(self._n, lim)
        )
        self.reset()

    def __repr__(self) -> str:
        return f"ComputedTorquePID(robot={self.robot.name!r}, gains={self.gains!r}, dt={self.dt})"

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        dt: float,
        *,
        omega_scale: float = 1.0,
        ki_scale: float = 1.0,
        **design_options: float,
    ) -> ComputedTorquePID:
        """Poles at -omega_i (triple): kp = 3 omega^2, kd = 3 omega, ki = omega^3.

        omega_i from :func:`~ftc_pin.control.workspace.design`; the integral is
        clamped to half the effort limit's acceleration, ki I <= 0.5 tau_max / h_max.
        ``omega_scale`` scales omega, ``ki_scale`` the integral gain.
        """
        d = design_for(cls, robot, dt, design_options, omega_scale=omega_scale, ki_scale=ki_scale)
        w = d.omega * omega_scale
        ilim = 0.5 * d.effort / np.asarray(d.stats.h_max)
        gains = PIDGains(
            kp=tuple(map(float, 3 * w**2)),
            kd=tuple(map(float, 3 * w)),
            ki=tuple(map(float, ki_scale * w**3)),
            i_limit=tuple(map(float, ilim)),
            name="for_robot",
        )
        return cls(robot, gains, dt, clip_to_effort=_has_limits(robot))

    def reset(self) -> None:
        super().reset()
        self._int = np.zeros(self._n)

    def state_layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        return (("integral", (self._n,)),)

    def state_vector(self, out: np.ndarray) -> None:
        out[:] = self._int

    def compute(self, q, v, q_ref, v_ref, a_ref, terms=None) -> np.ndarray:
        H, C, G, F = self._terms(q, v) if terms is None else terms[2:6]
        if self._held.size:
            H = self._inertia(H, None if terms is None else terms.Minv)
        z = q - q_ref
        a = a_ref - self._kd * (v - v_ref) - self._kp * z - self._ki * self._int
        tau = H @ a + C @ v + G + F
        push = np.zeros(self._n)
        if self._clip:
            lim = self.robot.effort_limit
            push = np.sign(tau) * (np.abs(tau) > lim)
        # conditional integration: a clipped joint does not integrate an error that
        # asks for still more torque in the clipped direction (-ki z pushes along -z)
        grow = ~((push != 0) & (np.sign(-z) == push))
        self._int = np.where(grow, self._int + self.dt * z, self._int)
        bound = self._ilim / np.where(self._ki > 0, self._ki, 1.0)
        np.clip(self._int, -bound, bound, out=self._int)
        return self._finish(tau)
