"""What the safety layer reports: the rules that tripped, and what it did over a run."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SafetyReport", "Trip"]


@dataclass(frozen=True)
class Trip:
    """One rule that tripped: when, where, why.

    Attributes:
        t: time [s] of the period that tripped; k: its index.
        rule: ``"torque_rate"``, ``"chattering"``, ``"torque_range"``,
            ``"position_limit"``, ``"velocity_limit"``, ``"watchdog"``,
            ``"non_finite"``, ``"fault_detected"`` or ``"robot_reflex"``.
        joint: the joint's name ("" when the rule is not about one joint).
        value: the offending value; limit: the limit it passed.
        detail: a sentence for people.
    """

    t: float
    k: int
    rule: str
    joint: str
    value: float
    limit: float
    detail: str = ""

    def describe(self) -> str:
        where = f" on {self.joint}" if self.joint else ""
        return f"t = {self.t:.4f} s (period {self.k}): {self.rule}{where}: {self.detail}"


@dataclass(frozen=True)
class SafetyReport:
    """What the safety layer did (or, in record mode, would have done) over a run.

    Attributes:
        mode: the layer's mode.
        limits: the limits in force.
        trips: the first trip of each rule, in time order (enforce mode: at most
            one, the one that stopped the run; a robot's reflex is one too).
        rate_limited: per period and joint, whether the rate limit bound (or would have).
        clipped: per period and joint, whether the torque range clipped (or would have).
        stopped: whether the run was stopped by a trip.
    """

    mode: str
    limits: object  # the SafetyLimits in force (ftc_pin.runtime.safety)
    trips: tuple[Trip, ...] = ()
    rate_limited: np.ndarray | None = field(default=None, repr=False)
    clipped: np.ndarray | None = field(default=None, repr=False)
    stopped: bool = False

    @property
    def ok(self) -> bool:
        """No rule tripped."""
        return not self.trips

    def first(self) -> Trip | None:
        return self.trips[0] if self.trips else None

    def summary(self) -> str:
        if not self.trips:
            return f"safety ({self.mode}): no trip"
        verb = "stopped" if self.stopped else "would have stopped"
        lines = [f"safety ({self.mode}): {verb} at {self.trips[0].describe()}"]
        lines += [f"  also {t.describe()}" for t in self.trips[1:]]
        return "\n".join(lines)


def _first_of_each(trips: list[Trip]) -> tuple[Trip, ...]:
    seen: dict[str, Trip] = {}
    for trip in sorted(trips, key=lambda x: (x.k, x.t)):
        seen.setdefault(trip.rule, trip)
    return tuple(sorted(seen.values(), key=lambda x: (x.k, x.t)))
