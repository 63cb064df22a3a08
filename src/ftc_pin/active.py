"""Active fault tolerance: any controller, with the momentum observer's residual fed forward.

The generalized momentum observer (:class:`~ftc_pin.diagnosis.observer.MomentumObserver`)
estimates r ~ tau_u, the torque the model does not explain: tau_applied -
tau_cmd plus every unmodelled term (a payload, a bias, friction errors). The
wrapper commands

    tau_cmd,k = sat(tau_nom,k - r_{k-1}),

with tau_nom the wrapped controller's torque (computed from the same measured
state) and r_{k-1} the residual of the previous sample (the observer needs the
command of a period to explain it). With a loss of effectiveness e on joint i,
tau_u,i = (e - 1) tau_cmd,i, and the loop settles at tau_cmd,i = tau_nom,i / e:
the arm receives the nominal torque again, as long as tau_nom,i / e fits in
the effort limit. The recursion tau <- tau_nom - (e - 1) tau contracts for
every e in (0, 2), and the observer's first-order filter (bandwidth K_O) slows
it to the observer's time constant. This is a disturbance-observer design: it
compensates a fault without naming it; :mod:`ftc_pin.diagnosis` names it.

On a robot whose reflexes stop a fast change of the command (the Panda's
1000 N m/s), ``rate_limit`` [N m/s] bounds how fast the fed-forward
compensation may change: c_k = c_{k-1} + clip(r_{k-1} - c_{k-1}, +-rate_limit dt),
tau_cmd,k = sat(tau_nom,k - c_k). The residual estimates the mismatch of the
command actually sent, so a slower compensation does not wind up. A sudden
loss is then compensated no sooner than (1/e - 1) |tau| / rate_limit seconds,
or the observer's time constant if that is longer (e = 0.2 and |tau| = 50 N m
at 600 N m/s: 0.33 s), and the rest of the robot's rate is left to the law.

``command_rate`` [N m/s] bounds the whole command instead (or as well), law and
compensation together, as :class:`~ftc_pin.control.rate.RateLimited` bounds any
other controller's: tau_cmd,k = clip(sat(tau_nom,k - c_k), tau_cmd,k-1 +-
command_rate dt), the first command from the model's gravity at the first
pose. The clamp comes before the observer, which is told the command that is
sent, so a bound command is not taken for a fault. ``hedge`` [rad/s] adds
pseudo-control hedging to that bound (:mod:`ftc_pin.control.hedge`): the law's
reference gives way by the motion the withheld torque would have made.

Give the observer the nominal drive model (``drive=``, e.g. a preset's
:class:`~ftc_pin.plant.Actuators`) on a plant with delay, lag or rate limits,
so that the drive's own dynamics are not taken for a fault.
"""

from __future__ import annotations

import numpy as np

from .control.base import Controller
from .control.hedge import Hedge
from .control.rate import Slew, check_rate
from .diagnosis.observer import MomentumObserver
from .exceptions import GainError
from .plant.actuators import Actuators
from .plant.stages.saturation import saturate
from .robot.terms import DynamicsTerms

__all__ = ["ObserverCompensated"]


class ObserverCompensated(Controller):
    """``inner``'s torque minus the momentum observer's residual (module docstring).

    Args:
        inner: the nominal controller (its robot and dt are used).
        gain: the observer's bandwidth K_O [1/s], one or per joint.
        drive: the nominal drive model the observer assumes (None: ideal drives).
        clip_to_effort: clip the compensated torque to the URDF effort limits.
        rate_limit: the largest change of the compensation per second [N m/s]
            (None: the residual is fed forward as it is).
        command_rate: the largest change of the whole command per second [N m/s]
            (None: unbounded); its state ``"rate_limited"`` records where it bound.
        hedge: the return bandwidth w [rad/s] of pseudo-control hedging on the
            ``command_rate`` bound (None: none); its state ``"hedge"`` is the
            reference offset.

    Attributes:
        observer: the momentum observer.
        residual: the last residual r [N m] (a copy).
        compensation: the last fed-forward compensation c [N m] (a copy; equal to
            the residual of the period before without ``rate_limit``).
    """

    def __init__(
        self,
        inner: Controller,
        gain: float = 50.0,
        *,
        drive: Actuators | None = None,
        clip_to_effort: bool = True,
        rate_limit: float | None = None,
        command_rate: float | None = None,
        hedge: float | None = None,
    ) -> None:
        if not isinstance(inner, Controller):
            raise GainError("inner", inner, "a Controller to compensate")
        if hedge is not None and command_rate is None:
            raise GainError("hedge", hedge, "None without a command_rate (it hedges that bound)")
        self._rate_limit = check_rate("rate_limit", rate_limit)
        command_rate = check_rate("command_rate", command_rate)
        super().__init__(inner.robot, inner.dt)
        self._slew = None if command_rate is None else Slew(command_rate, inner.dt, self._n)
        if clip_to_effort and not np.all(np.isfinite(inner.robot.effort_limit)):
            raise GainError("clip_to_effort", True, "a robot with effort limits on every joint")
        self.inner = inner
        self.observer = MomentumObserver(inner.robot, inner.dt, gain, drive=drive)
        self._clip = bool(clip_to_effort)
        self.backend = getattr(inner, "backend", "python")
        self._hedge = None if hedge is None else Hedge(inner.robot, hedge, inner.dt)
        # the hedge computes H^-1 itself when the terms lack it: the inner law's terms are
        # those it would get unhedged (a law with held joints reads H^-1 when it is there)
        self.needs_minv = bool(getattr(inner, "needs_minv", False))
        self._terms = DynamicsTerms(inner.robot)
        self._limit = np.ascontiguousarray(inner.robot.effort_limit, dtype=float)
        self._over = np.zeros(inner.robot.nv, dtype=bool)
        # the observer takes the law's terms unless it models a payload the law does not
        self._share = self.observer.shares_terms
        self.reset()

    def __repr__(self) -> str:
        extra = "" if self.rate_limit is None else f", rate_limit={self.rate_limit:g}"
        if self.command_rate is not None:
            extra += f", command_rate={self.command_rate:g}"
        if self._hedge is not None:
            extra += f", hedge={self.hedge:g}"
        return f"ObserverCompensated({self.inner!r}, observer={self.observer!r}{extra})"

    def __reduce__(self):
        return (
            _rebuild,
            (
                self.inner,
                self.observer.gain,
                self.observer.drive,
                self._clip,
                self.rate_limit,
                self.command_rate,
                self.hedge,
            ),
        )

    def reset(self) -> None:
        super().reset()
        self.inner.reset()
        self.observer.reset()
        self._r = np.zeros(self._n)
        self._c = np.zeros(self._n)
        if self._slew is not None:
            self._slew.reset()
        if self._hedge is not None:
            self._hedge.reset()

    @property
    def residual(self) -> np.ndarray:
        return self._r.copy()

    @property
    def compensation(self) -> np.ndarray:
        return self._c.copy()

    @property
    def rate_limit(self) -> float | None:
        """The compensation's largest rate [N m/s] (None: unlimited); read only."""
        return self._rate_limit

    @property
    def command_rate(self) -> float | None:
        """The whole command's largest rate [N m/s] (None: unbounded); read only."""
        return None if self._slew is None else self._slew.rate

    @property
    def hedge(self) -> float | None:
        """The hedging bandwidth [rad/s] (None: no hedging); read only."""
        return None if self._hedge is None else self._hedge.bandwidth

    def state_layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        layout = (*self.inner.state_layout(), ("residual", (self._n,)))
        if self.rate_limit is not None:
            layout = (*layout, ("compensation", (self._n,)))
        if self._slew is not None:
            layout = (*layout, ("rate_limited", (self._n,)))
        if self._hedge is not None:
            layout = (*layout, ("hedge", (self._n,)))
        return layout

    def state_vector(self, out: np.ndarray) -> None:
        own = self._n * (
            1 + (self.rate_limit is not None) + (self._slew is not None) + (self._hedge is not None)
        )
        width = out.size - own
        self.inner.state_vector(out[:width])
        out[width : width + self._n] = self._r
        k = width + self._n
        if self.rate_limit is not None:
            out[k : k + self._n] = self._c
            k += self._n
        if self._slew is not None:
            out[k : k + self._n] = self._slew.limited
            k += self._n
        if self._hedge is not None:
            self._hedge.write_offset(out[k:])

    def update(self, q, v, q_ref, v_ref, a_ref) -> np.ndarray:
        chk = self.robot.check_vector
        return self.compute(
            chk("q", q), chk("v", v), chk("q_ref", q_ref), chk("v_ref", v_ref), chk("a_ref", a_ref)
        )

    def compute(self, q, v, q_ref, v_ref, a_ref, terms=None) -> np.ndarray:
        """The law's torque minus the residual; one set of dynamics terms for both."""
        if terms is None:
            terms = self._terms(q, v, self.needs_minv)
        if self.rate_limit is None:
            self._c = self._r
        else:
            step = self.rate_limit * self.dt
            self._c = self._c + np.clip(self._r - self._c, -step, step)
        if self._hedge is not None:
            q_ref, v_ref, a_ref = self._hedge.reference(q, q_ref, v_ref, a_ref, terms.Minv)
        tau = self.inner.compute(q, v, q_ref, v_ref, a_ref, terms) - self._c
        if self._clip:  # np.clip(tau, -lim, lim, out=tau), compiled
            saturate(tau, self._limit, tau, self._over)
        if self._slew is not None:  # before the observer: it is told the command sent
            asked = tau
            tau = self._slew(tau, None if self._slew.started else terms[4])
            if self._hedge is not None:
                self._hedge.sent(asked, tau)
        self._r = self.observer.update(q, v, tau, check=False, terms=terms if self._share else None)
        self._steps += 1
        return tau


def _rebuild(
    inner: Controller,
    gain: np.ndarray,
    drive: Actuators | None,
    clip: bool,
    rate_limit: float | None = None,
    command_rate: float | None = None,
    hedge: float | None = None,
):
    return ObserverCompensated(
        inner,
        gain,
        drive=drive,
        clip_to_effort=clip,
        rate_limit=rate_limit,
        command_rate=command_rate,
        hedge=hedge,
    )
