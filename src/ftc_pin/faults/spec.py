"""The one way to build a fault from plain data (a campaign row, a CLI flag, a TOML table)."""

from __future__ import annotations

from collections.abc import Mapping

from ..exceptions import FaultError
from .actuator import ActuatorFault, BiasActuator, LockedJoint, LossOfEffectiveness, StuckActuator
from .schedules import Schedule, Step

__all__ = ["FAULT_KINDS", "make_fault"]

#: fault kinds by name, and what the number ``value`` of :func:`make_fault` means for each
FAULT_KINDS: Mapping[str, str] = {
    "loss_of_effectiveness": "the remaining effectiveness e in (0, 1]",
    "stuck": "the stuck actuator's output [N m]",
    "bias": "the additive bias [N m]",
    "locked": "ignored (the joint is held in place)",
}


def make_fault(
    kind: str,
    joint: int | str,
    value: float | None = None,
    schedule: Schedule | float = 0.0,
) -> ActuatorFault:
    """A fault of ``kind`` on ``joint``.

    Args:
        kind: a key of :data:`FAULT_KINDS`.
        joint: joint name or index.
        value: the kind's number (:data:`FAULT_KINDS` says what it is).
        schedule: a :class:`~ftc_pin.faults.schedules.Schedule`, or an onset
            time [s] for a step.
    """
    if not isinstance(schedule, Schedule):
        schedule = Step(schedule)
    if not isinstance(kind, str) or kind not in FAULT_KINDS:
        raise FaultError(f"fault kind = {kind!r}: expected one of {', '.join(FAULT_KINDS)}")
    if kind != "locked" and value is None:
        raise FaultError(f"a {kind} fault needs a value: {FAULT_KINDS[kind]}")
    if kind == "loss_of_effectiveness":
        return LossOfEffectiveness(joint, schedule=schedule, factor=value)  # type: ignore[arg-type]
    if kind == "stuck":
        return StuckActuator(joint, schedule=schedule, value=value)  # type: ignore[arg-type]
    if kind == "bias":
        return BiasActuator(joint, schedule=schedule, bias=value)  # type: ignore[arg-type]
    return LockedJoint(joint, schedule=schedule)
