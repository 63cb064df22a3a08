"""The sampled-data inertia of a light, heavily damped joint.

A model-based law asks for an acceleration a and commands H a (plus the rest
of the model), held for one control period dt. On a joint whose viscous
damping d_i relaxes it within the period, that is the wrong torque per unit
acceleration: with the torque held, joint i's speed follows
m_i v' = tau - d_i v, m_i = 1 / (H^-1)_ii its effective inertia, whose
exact solution over one period changes v by (tau / d_i - v)(1 - e^-x),
x = d_i (H^-1)_ii dt. The torque that changes v by a dt is therefore

    d_i v + m_s a,   m_s = d_i dt / (1 - e^-x)

instead of d_i v + m_i a. m_s -> m_i as x -> 0 (m_s = m_i (1 + x/2 + ...)),
and m_s = m_i x / (1 - e^-x) is much larger when x is large: the xArm7's last
joint (H^-1 up to about 7400 1/(kg m^2) over the workspace, 2 N m s/rad) has
x up to 14.9 at 1 kHz, so a continuous-time law commands about 15 times too
little there and leaves it 0.9 rad behind a 0.2 rad sinusoid. For one damped
joint in a coupled arm (H frozen over the period) the correction is exact (a
rank-one change of H); with several damped joints it is an approximation.

:func:`held_joints` picks, once per controller, the joints where x can pass
:data:`SAMPLED_FROM` somewhere in the workspace (the seeded samples of
:func:`~ftc_pin.control.workspace.workspace_stats`); :func:`sampled_inertia`
adds m_s - m_i to those joints' diagonal of H at the current pose. An arm
without such a joint (every arm of the paper and the benchmark: the Panda's
largest x is 6e-4) gets H unchanged, the same array. At 1 kHz the xArm7 (all
joints, x from 0.057 to 14.9), the Z1 (joints 1 and 3-7) and the
double_pendulum (joint 2) are corrected.

The gain design (:func:`~ftc_pin.control.workspace.design`) bounds the torque
by the uncorrected inertia, so on a corrected joint a gain may ask up to
x / (1 - e^-x) times more torque than it planned; the effort clip still holds.
"""

from __future__ import annotations

import numpy as np

from ..robot.model import Robot
from .workspace import workspace_stats

__all__ = ["SAMPLED_FROM", "held_joints", "sampled_inertia"]

#: the least x = d_i (H^-1)_ii dt at which a joint's inertia is corrected (5 %: below it
#: m_s / m_i - 1 is at most about 2.5 %, within what a tuned gain absorbs)
SAMPLED_FROM = 0.05


def held_joints(robot: Robot, dt: float) -> np.ndarray:
    """The joints whose damping relaxes them by more than :data:`SAMPLED_FROM` in ``dt``."""
    d = np.asarray(robot.damping, dtype=float)
    if not np.any(d > 0.0):
        return np.zeros(0, dtype=np.intp)
    m = np.asarray(workspace_stats(robot).minv_max)
    return np.flatnonzero(d * m * dt > SAMPLED_FROM)


def sampled_inertia(
    H: np.ndarray,
    minv: np.ndarray | None,
    damping: np.ndarray,
    joints: np.ndarray,
    dt: float,
) -> np.ndarray:
    """H with m_s - m_i added to the diagonal of ``joints`` (module docstring).

    Args:
        H: the mass matrix at the current pose (not changed).
        minv: H^-1 at that pose, or None (then it is computed).
        damping: the viscous damping of every joint [N m s/rad].
        joints: the joints to correct (:func:`held_joints`); none: H itself.
        dt: the control period [s].
    """
    if not joints.size:
        return H
    mi = np.diag(np.linalg.inv(H) if minv is None else minv)[joints]
    d = damping[joints]
    x = d * mi * dt
    out = np.array(H, dtype=float)
    out[joints, joints] += d * dt / -np.expm1(-x) - 1.0 / mi
    return out
