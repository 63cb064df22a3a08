"""Actuators in the plant: what happens to a command between the controller and the joint.

Stages, in this order, once per control period (the result is held over the
period, a zero-order hold):

1. **transport delay** of ``delay`` [s], a whole number of periods: the drive
   acts on the command sent ``delay`` earlier;
2. **command dropout** (:class:`~ftc_pin.faults.actuator.CommandDropout`): while
   it acts, the drive keeps the last command it received;
3. **rate limit** ``rate_limit`` [N m/s] on the command, as Franka's control
   interface applies it: the command changes by at most ``rate_limit dt`` per period;
4. **first-order lag** ``time_constant`` [s] (motor bandwidth), discretised
   exactly at the period: y_k = y_{k-1} + (1 - exp(-dt / T)) (u_k - y_{k-1});
5. **saturation** at ``effort_limit`` [N m]: ``"urdf"`` takes the plant's URDF limits;
6. the **actuator faults** (loss of effectiveness, stuck, bias), applied in the
   order given to :func:`~ftc_pin.simulate`. A joint with effectiveness e can
   therefore deliver at most e times its effort limit.

At the first period the delay line, the rate limiter and the lag start at the
first command (the arm starts as if that command had been applied for long),
so a run does not begin with an artificial torque ramp from zero. The default
:class:`Actuators` is ideal: every stage is off, and the applied torque is
the faults' map of the command, bit for bit as without actuators.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..exceptions import GainError
from ..faults.actuator import ActuatorFault
from .stages import ActuationStage, CommandDelay, CommandHold, Lag, RateLimit, Saturation

__all__ = ["ActuatorChain", "Actuators", "drive_stages"]


def _nonneg_vector(name: str, value: object, unit: str) -> float | tuple[float, ...] | None:
    """None, a number >= 0 or a tuple of them; NaN and negatives are refused by name."""
    if value is None:
        return None
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (list, tuple, np.ndarray)):
        if any(isinstance(x, (list, tuple, np.ndarray)) and np.ndim(x) != 0 for x in value):
            got = f"shape {value.shape}" if isinstance(value, np.ndarray) else "nested values"
            raise GainError(
                name, value, f"one number >= 0 {unit} or a flat sequence, one per joint; got {got}"
            )
        out = []
        for i, x in enumerate(value):
            out.append(_nonneg_vector(f"{name}[{i}]", x, unit))
        return tuple(out)  # type: ignore[return-value]
    if isinstance(value, bool):
        raise GainError(name, value, f"a number >= 0 {unit}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GainError(name, value, f"a number >= 0 {unit}") from None
    if math.isnan(x) or x < 0.0:
        raise GainError(name, value, f"a number >= 0 {unit}")
    return x


def whole_periods(name: str, seconds: float, dt: float, most: int | None = None) -> int:
    """``seconds`` as a whole number of periods ``dt``, or an error naming the nearest valid one.

    With ``most`` (the run's periods), a delay longer than the run is refused too.
    """
    k = int(round(seconds / dt))
    if not math.isclose(k * dt, seconds, rel_tol=1e-9, abs_tol=1e-12):
        near = max(k, 0) * dt
        raise GainError(
            name,
            seconds,
            f"a whole number of control periods dt = {dt:g} s; the nearest is {near:g} s",
        )
    if most is not None and k > most:
        raise GainError(
            name,
            seconds,
            f"a delay no longer than the run, {most} periods of {dt:g} s = {most * dt:g} s",
        )
    return k


def _positive_rate(value: float | tuple[float, ...] | None) -> None:
    """A rate limit of 0 would freeze the command: refuse it by name."""
    if value is None:
        return
    for i, x in enumerate(value if isinstance(value, tuple) else (value,)):
        if not x > 0.0:
            name = f"rate_limit[{i}]" if isinstance(value, tuple) else "rate_limit"
            raise GainError(
                name, x, "a rate limit > 0 N m/s (0 would freeze the torque), or None for none"
            )


@dataclass(frozen=True)
class Actuators:
    """The drives between controller and plant (module docstring for the order of the stages).

    Attributes:
        effort_limit: saturation [N m]: None (none), ``"urdf"`` (the plant's URDF
            ``<limit effort>``), a number, or one per joint.
        rate_limit: largest change of the command [N m/s], > 0 (None for none); one or per joint.
        time_constant: first-order lag of the motor [s], None or 0 for none; one or per joint.
        delay: transport delay [s], a whole number of control periods (checked
            by :func:`~ftc_pin.simulate` against its ``dt``).
    """

    effort_limit: float | tuple[float, ...] | Literal["urdf"] | None = None
    rate_limit: float | tuple[float, ...] | None = None
    time_constant: float | tuple[float, ...] | None = None
    delay: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.effort_limit, str):
            if self.effort_limit != "urdf":
                raise GainError(
                    "effort_limit",
                    self.effort_limit,
                    "None, 'urdf', a number >= 0 N m or one per joint",
                )
        else:
            lim = _nonneg_vector("effort_limit", self.effort_limit, "N m")
            object.__setattr__(self, "effort_limit", lim)
        rate = _nonneg_vector("rate_limit", self.rate_limit, "N m/s")
        _positive_rate(rate)
        object.__setattr__(self, "rate_limit", rate)
        object.__setattr__(
            self, "time_constant", _nonneg_vector("time_constant", self.time_constant, "s")
        )
        delay = _nonneg_vector("delay", self.delay, "s")
        if isinstance(delay, tuple) or delay is None or not math.isfinite(delay):
            raise GainError("delay", self.delay, "one finite number >= 0 s")
        object.__setattr__(self, "delay", delay)

    @property
    def ideal(self) -> bool:
        """True when every stage is off."""
        return (
            self.effort_limit is None
            and self.rate_limit is None
            and not self.time_constant
            and self.delay == 0.0
        )


def _per_joint(name: str, value: float | tuple[float, ...], n: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 else None
    if arr is None:
        if len(value) != n:  # type: ignore[arg-type]
            raise GainError(name, value, f"one value or {n} values (one per joint)")
        arr = np.asarray(value, dtype=float)
    return np.array(arr, dtype=float)


def drive_stages(
    actuators: Actuators,
    n: int,
    dt: float,
    urdf_effort: np.ndarray,
    holders: Sequence[tuple[ActuatorFault, int]] | None = None,
    *,
    steps: int | None = None,
) -> list[ActuationStage]:
    """The drive's stages in order (module docstring), one per file in :mod:`ftc_pin.plant.stages`.

    ``holders``: the command dropouts, bound to joints; None leaves the hold stage
    out (``()`` keeps one, for :class:`ActuatorChain`'s ``hold`` argument).
    ``steps``: the run's periods, when known (a longer delay is refused).
    """
    a = actuators
    stages: list[ActuationStage] = []
    delay_steps = whole_periods("actuators.delay", a.delay, dt, steps)
    if delay_steps:
        stages.append(CommandDelay(delay_steps))
    if holders is not None:
        stages.append(CommandHold(n, holders))
    if a.rate_limit is not None:
        stages.append(RateLimit(_per_joint("rate_limit", a.rate_limit, n) * dt))
    tc = None if not a.time_constant else _per_joint("time_constant", a.time_constant, n)
    if tc is not None:
        with np.errstate(divide="ignore"):
            alpha = np.where(tc > 0.0, -np.expm1(-dt / np.where(tc > 0, tc, 1.0)), 1.0)
        stages.append(Lag(alpha))
    if a.effort_limit == "urdf":
        stages.append(Saturation(np.asarray(urdf_effort, dtype=float).copy()))
    elif a.effort_limit is not None:
        stages.append(Saturation(_per_joint("actuators.effort_limit", a.effort_limit, n)))
    return stages


class ActuatorChain:
    """The drive's stages as one object, with a hold mask given per call (the observer's model).

    Args:
        actuators: the configuration.
        n: number of joints.
        dt: control period [s].
        urdf_effort: the plant's URDF effort limits [N m] (for ``effort_limit="urdf"``).
    """

    def __init__(self, actuators: Actuators, n: int, dt: float, urdf_effort: np.ndarray) -> None:
        self.n = n
        self.stages = drive_stages(actuators, n, dt, urdf_effort, holders=())
        #: joints the saturation changed in the last period
        self.saturated = np.zeros(n, dtype=bool)
        #: joints the rate limit changed in the last period
        self.rate_limited = np.zeros(n, dtype=bool)
        # each stage with what step() does with it: 0 run, 1 hold, 2 saturation, 3 rate limit
        self._plan = tuple((st, _role(st)) for st in self.stages)

    def step(self, tau_cmd: np.ndarray, hold: np.ndarray | None) -> np.ndarray:
        """The drive output for this period [N m], before the actuator faults (a new array).

        Args:
            tau_cmd: the command the controller sends now [N m].
            hold: joints whose command is dropped this period (CommandDropout), or None.

        After the call, :attr:`saturated` and :attr:`rate_limited` tell which
        joints the saturation and the rate limit changed this period.
        """
        u = tau_cmd
        for st, what in self._plan:
            if what == 1:
                u = st.apply(u, hold)
                continue
            u = st.step(0.0, u)
            if what == 2:
                self.saturated = st.flags["saturated"]
            elif what == 3:
                self.rate_limited = st.flags["rate_limited"]
        # a copy: the caller applies the actuator faults in place, which must not reach
        # the stages' own state (the delay line, the rate limiter, the lag)
        return u.copy()


def _role(stage: ActuationStage) -> int:
    """What :meth:`ActuatorChain.step` does with ``stage``: 0 run, 1 hold, 2 saturation, 3 rate."""
    for role, kind in ((1, CommandHold), (2, Saturation), (3, RateLimit)):
        if isinstance(stage, kind):
            return role
    return 0
