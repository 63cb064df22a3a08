"""A controller that bounds its own torque rate, as a robot without a rate limiter needs.

A Franka stops the motion with a ``controller_torque_discontinuity`` reflex
when the commanded torque changes faster than 1000 N m/s on a joint, and its
rate limiter (libfranka's ``limitRate``) is off by default; pylibfranka's
``ActiveTorqueControl::writeOnce`` sends the command as it is. A controller
meant for such a robot keeps its own command smooth: :class:`RateLimited`
wraps any controller and clamps each joint's change to ``rate dt`` from the
command it sent the period before,

    tau_k = clip(tau_inner,k, tau_{k-1} - rate dt, tau_{k-1} + rate dt),

(libfranka's ``limitRate``, :func:`ftc_pin.plant.stages.rate_limit.rate_limit`,
one implementation). The first command of a run is bounded the same way from
the torque that holds the arm at its first measured pose, the model's gravity
g(q_0): a Franka holds zero torque on the wire before the loop starts and adds
its own gravity, so that is the command it compares the first one with (a run
that starts at rest asks for about g(q_0) anyway).

:class:`~ftc_pin.active.ObserverCompensated` takes the same bound as its
``command_rate``: there the clamp must come before the momentum observer,
which needs the command actually sent (a clamp outside it would be taken for
a fault).

Both take ``hedge=w`` [rad/s]: pseudo-control hedging
(:mod:`ftc_pin.control.hedge`), which moves the law's reference by the motion
the withheld torque would have made, so that a bound command does not make the
law overshoot and ring.

Both record, per period, which joints the bound changed (the controller state
``"rate_limited"``, 1.0 where it bound), so that a study can say how often a
controller leans on its own limit. The loop records a controller's states
before each period's update, so command k's flags are in row k + 1 and the
last command's are not recorded.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import GainError
from ..plant.stages.rate_limit import rate_limit as _clamp
from .base import Controller
from .hedge import Hedge

__all__ = ["RateLimited", "Slew", "check_rate"]


def check_rate(name: str, value: object) -> float | None:
    """``value`` as a rate > 0 N m/s (None passes), or a :class:`GainError` naming ``name``."""
    if value is None:
        return None
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )
    if not (ok and np.isfinite(value) and value > 0):
        raise GainError(name, value, "a rate > 0 N m/s, or None")
    return float(value)


class Slew:
    """The clamp of one command per period: each joint moves by at most ``rate dt``.

    Args:
        rate: the largest change per second [N m/s] (> 0).
        dt: the control period [s].
        n: the number of joints.

    Attributes:
        limited: the joints the last call changed (a boolean array, size n).
    """

    def __init__(self, rate: float, dt: float, n: int) -> None:
        checked = check_rate("rate", rate)
        if checked is None:
            raise GainError("rate", rate, "a rate > 0 N m/s")
        self.rate = checked
        self._step = np.full(n, checked * dt)
        self.limited = np.zeros(n, dtype=bool)
        self.reset()

    def reset(self) -> None:
        self._last: np.ndarray | None = None
        self.limited[:] = False

    @property
    def started(self) -> bool:
        """Whether a command has been clamped since the last reset."""
        return self._last is not None

    def __call__(self, tau: np.ndarray, held: np.ndarray | None = None) -> np.ndarray:
        """``tau`` clamped to ``rate dt`` from the last output (a new array).

        ``held``: the command to be continuous with at the first call after a
        reset (None: the first command passes as it is).
        """
        last = self._last if self._last is not None else held
        if last is None:
            self._last = np.array(tau, dtype=float)
            self.limited[:] = False
            return self._last.copy()
        out = np.empty(self._step.shape)
        _clamp(tau, np.asarray(last, dtype=float), self._step, out, self.limited)
        self._last = out
        return out.copy()


class RateLimited(Controller):
    """``inner``'s torque with its change per period bounded by ``rate dt`` (module docstring).

    Args:
        inner: the controller to bound (its robot and dt are used). Wrap an
            :class:`~ftc_pin.active.ObserverCompensated` through its own
            ``command_rate`` instead, so that its observer sees the bound command.
        rate: the largest change of each joint's command per second [N m/s] (> 0).
        hedge: the return bandwidth w [rad/s] of pseudo-control hedging
            (:class:`~ftc_pin.control.hedge.Hedge`); None: none.
    """

    def __init__(self, inner: Controller, rate: float, *, hedge: float | None = None) -> None:
        if not isinstance(inner, Controller):
            raise GainError("inner", inner, "a Controller to bound")
        if getattr(inner, "observer", None) is not None:
            raise GainError(
                "inner",
                inner,
                "a controller without a momentum observer; give ObserverCompensated "
                "command_rate= instead, so that its observer sees the command sent",
            )
        checked = check_rate("rate", rate)
        if checked is None:
            raise GainError("rate", rate, "a rate > 0 N m/s")
        super().__init__(inner.robot, inner.dt)
        self.inner = inner
        self._slew = Slew(checked, inner.dt, self._n)
        self._hedge = None if hedge is None else Hedge(inner.robot, hedge, inner.dt)
        self.backend = getattr(inner, "backend", "python")
        self.needs_minv = bool(getattr(inner, "needs_minv", False))

    @property
    def rate(self) -> float:
        """The bound [N m/s]; read only."""
        return self._slew.rate

    @property
    def limited(self) -> np.ndarray:
        """The joints the bound changed in the last period (a copy)."""
        return self._slew.limited.copy()

    @property
    def hedge(self) -> float | None:
        """The hedging bandwidth [rad/s] (None: no hedging); read only."""
        return None if self._hedge is None else self._hedge.bandwidth

    def __repr__(self) -> str:
        extra = "" if self._hedge is None else f", hedge={self.hedge:g}"
        return f"RateLimited({self.inner!r}, rate={self.rate:g}{extra})"

    def __reduce__(self):
        return (_rebuild, (self.inner, self.rate, self.hedge))

    def reset(self) -> None:
        super().reset()
        self.inner.reset()
        self._slew.reset()
        if self._hedge is not None:
            self._hedge.reset()

    def state_layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        own = (("rate_limited", (self._n,)),)
        if self._hedge is not None:
            own = (*own, ("hedge", (self._n,)))
        return (*self.inner.state_layout(), *own)

    def state_vector(self, out: np.ndarray) -> None:
        n = self._n
        width = out.size - n * (1 + (self._hedge is not None))
        self.inner.state_vector(out[:width])
        out[width : width + n] = self._slew.limited
        if self._hedge is not None:
            self._hedge.write_offset(out[width + n :])

    def update(self, q, v, q_ref, v_ref, a_ref) -> np.ndarray:
        chk = self.robot.check_vector
        return self.compute(
            chk("q", q), chk("v", v), chk("q_ref", q_ref), chk("v_ref", v_ref), chk("a_ref", a_ref)
        )

    def compute(self, q, v, q_ref, v_ref, a_ref, terms=None) -> np.ndarray:
        """The inner controller's torque, clamped to ``rate dt`` from the last one sent."""
        if self._hedge is not None:
            q_ref, v_ref, a_ref = self._hedge.reference(
                q, q_ref, v_ref, a_ref, None if terms is None else terms.Minv
            )
        asked = self.inner.compute(q, v, q_ref, v_ref, a_ref, terms)
        held = None
        if not self._slew.started:  # the first command: from the torque that holds the arm
            held = terms[4] if terms is not None else self.robot.gravity_torque(q)
        tau = self._slew(asked, held)
        if self._hedge is not None:
            self._hedge.sent(asked, tau)
        self._steps += 1
        return tau


def _rebuild(inner: Controller, rate: float, hedge: float | None = None) -> RateLimited:
    return RateLimited(inner, rate, hedge=hedge)
