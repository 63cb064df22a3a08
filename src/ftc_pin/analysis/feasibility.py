"""Which faults are physically recoverable: can the faulted arm still make the reference's torque?

The oracle works on the *true* plant. Along the reference after the fault
onset, the torque the arm needs is inverse dynamics plus friction,

    tau_need(t) = RNEA(q_d, q_d', q_d'') + F(q_d')       (Pinocchio's RNEA on the plant)

and a fault is recoverable when every joint can still deliver it with a
margin, at every sample:

- loss of effectiveness e on joint i: |tau_need,i| <= margin e tau_max,i;
- bias b: |tau_need,i - b| <= margin tau_max,i;
- stuck at s: only if the reference needs s on that joint (|tau_need,i - s| <=
  tolerance) for the whole run, which a moving reference never does;
- locked joint: only if the reference does not move that joint after the onset;
- command dropout and sensor faults end or leave the drive intact: recoverable
  if the healthy arm is.

``margin`` (default 0.8) leaves 20 % of the remaining effort for feedback.
With ``disturbance`` given (a known plant friction or external torque
tau_d(t, q, v)), the drive must also cancel it: tau_need - tau_d(t, q_d, q_d').
The oracle ignores the actuators' rate limit, so it is necessary, not sufficient.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..disturbances import Disturbance
from ..exceptions import GainError
from ..faults.actuator import (
    ActuatorFault,
    BiasActuator,
    LockedJoint,
    LossOfEffectiveness,
    StuckActuator,
)
from ..references import Reference
from ..robot.model import Robot

__all__ = ["Feasibility", "check_feasible", "required_torque"]


def required_torque(
    plant: Robot, reference: Reference, t: np.ndarray, disturbance: Disturbance | None = None
) -> np.ndarray:
    """tau_need(t) = RNEA(q_d, q_d', q_d'') + F(q_d') - tau_d on the plant [N m], (len(t), nv)."""
    t = np.asarray(t, dtype=float)
    qd, vd, ad = reference.sample(t)
    out = np.empty_like(qd)
    for k in range(len(out)):
        out[k] = plant.rnea(qd[k], vd[k], ad[k])
        if plant.has_friction:
            out[k] += plant.friction(vd[k])
        if disturbance is not None:
            out[k] -= disturbance(float(t[k]), qd[k], vd[k])
    return out


@dataclass(frozen=True)
class Feasibility:
    """The oracle's verdict on one fault.

    Attributes:
        recoverable: whether the faulted arm can deliver the reference's torque.
        reason: why not (empty when recoverable).
        worst_ratio: the largest |tau_need| / (what the faulted joint can give) after onset.
    """

    recoverable: bool
    reason: str
    worst_ratio: float


def check_feasible(
    plant: Robot,
    reference: Reference,
    faults: tuple[ActuatorFault, ...] | list[ActuatorFault],
    duration: float,
    *,
    dt: float = 1e-2,
    margin: float = 0.8,
    tolerance: float = 1e-3,
    disturbance: Disturbance | None = None,
) -> Feasibility:
    """Whether ``faults`` leave the reference physically trackable by ``plant`` (module doc).

    Args:
        plant: the true arm.
        reference: the trajectory to track.
        faults: the actuator faults of the run (others are treated as recoverable).
        duration: the run's length [s].
        dt: sampling step of the check [s].
        margin: fraction of the remaining effort the reference may use.
        tolerance: [N m] for a stuck actuator, [rad] for a locked joint.
        disturbance: a torque the plant feels that the drive must cancel (module docstring).
    """
    if not 0.0 < margin <= 1.0:
        raise GainError("margin", margin, "a fraction in (0, 1]")
    t = np.arange(0.0, float(duration) + 0.5 * dt, dt)
    need = required_torque(plant, reference, t, disturbance)
    lim = plant.effort_limit
    worst = 0.0
    for f in faults:
        i = plant.joint_index(f.joint)
        after = t >= f.onset
        if not after.any():
            continue
        n_i = need[after, i]
        name = plant.joint_names[i]
        if isinstance(f, LossOfEffectiveness):
            cap = margin * f.factor * lim[i]
            ratio = float(np.abs(n_i).max() / cap)
            worst = max(worst, ratio)
            if ratio > 1.0:
                return Feasibility(
                    False,
                    f"{name}: needs {np.abs(n_i).max():.3g} N m, a {f.factor:g} loss leaves "
                    f"{cap:.3g} N m ({margin:g} of {f.factor:g} x {lim[i]:g})",
                    ratio,
                )
        elif isinstance(f, BiasActuator):
            ratio = float(np.abs(n_i - f.bias).max() / (margin * lim[i]))
            worst = max(worst, ratio)
            if ratio > 1.0:
                return Feasibility(
                    False, f"{name}: a bias of {f.bias:g} N m exceeds the effort", ratio
                )
        elif isinstance(f, StuckActuator):
            if np.abs(n_i - f.value).max() > tolerance:
                return Feasibility(False, f"{name}: stuck at {f.value:g} N m", np.inf)
        elif isinstance(f, LockedJoint):
            qd = reference.sample(t[after])[0][:, i]
            if np.ptp(qd) > tolerance:
                return Feasibility(False, f"{name}: locked while the reference moves it", np.inf)
    healthy = float((np.abs(need) / (margin * lim)).max())
    if healthy > 1.0:
        return Feasibility(False, "the healthy arm cannot deliver the reference's torque", healthy)
    return Feasibility(True, "", max(worst, healthy))
