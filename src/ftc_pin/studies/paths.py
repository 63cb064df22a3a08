"""The benchmark's seeded paths: a multi-sine about a home pose, faded to rest.

One definition for the benchmark (:func:`ftc_pin.studies.benchmark.cases.reference_of`)
and for a campaign's ``reference = { kind = "multisine", path = N }``, so that a
campaign can run the benchmark's scenarios.

Joint i moves by a_i sin(2 pi f_i t + phi_i) about the home pose, at full amplitude
until :data:`MOVE_UNTIL`, brought to rest by a minimum-jerk fade over :data:`FADE`
(:class:`~ftc_pin.references.FadeOut`) and held for :data:`REST`. The amplitude
a_i is in [0.6, 1] of the joint's amplitude (a quarter of its range, at most
0.35 rad and 0.8 of its room from home), the frequency f_i in [0.15, 0.35] Hz,
the phase phi_i in [0, 2 pi), all drawn from the path's seed (an unbounded
joint's amplitude is 0.35 rad). Where the path's
peak speed (fade included, sampled every :data:`GRID` s) would pass
:data:`SPEED_SHARE` of the joint's URDF speed limit, a_i shrinks until it does not.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..exceptions import GainError
from ..references import FadeOut, Sinusoid
from ..robot.model import Robot

__all__ = ["DURATION", "FADE", "MOVE_UNTIL", "REST", "SPEED_SHARE", "home_pose", "multisine"]

#: full-amplitude motion until [s], the fade to rest [s], the rest [s]
MOVE_UNTIL, FADE, REST = 5.0, 1.0, 1.0
#: the length of a run on a path [s]
DURATION = MOVE_UNTIL + FADE + REST
#: the largest share of a joint's URDF speed limit that a path asks for
SPEED_SHARE = 0.5
#: the grid on which a path's peak speed is checked [s] (the benchmark's control period)
GRID = 1e-3


def _ranges(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    lo = np.where(np.isfinite(robot.lower_position_limit), robot.lower_position_limit, -np.pi)
    hi = np.where(np.isfinite(robot.upper_position_limit), robot.upper_position_limit, np.pi)
    return lo, hi


def home_pose(robot: Robot, home: Sequence[float] | None = None) -> np.ndarray:
    """``home`` checked against ``robot`` [rad], or the middle of its joint ranges
    (pi for an unbounded side)."""
    if home is None:
        lo, hi = _ranges(robot)
        return 0.5 * (lo + hi)
    h = np.asarray(home, dtype=float)
    if h.shape != (robot.nv,) or not np.all(np.isfinite(h)):
        raise GainError("home", list(np.ravel(h)), f"{robot.nv} finite joint positions [rad]")
    lo, hi = robot.lower_position_limit, robot.upper_position_limit
    outside = np.flatnonzero((h < lo) | (h > hi))  # an infinite limit holds every value
    if outside.size:
        i = int(outside[0])
        raise GainError(
            f"home[{i}]",
            float(h[i]),
            f"within joint {robot.joint_names[i]}'s range [{lo[i]:g}, {hi[i]:g}] rad",
        )
    return h


def multisine(robot: Robot, path: int, home: Sequence[float] | None = None) -> FadeOut:
    """Path ``path`` of ``robot`` about ``home`` (default :func:`home_pose`): module docstring."""
    if isinstance(path, bool) or not isinstance(path, (int, np.integer)) or path < 0:
        raise GainError("path", path, "a whole number >= 0 (the path's seed)")
    center = home_pose(robot, home)
    # an unbounded side gives infinite room (a continuous joint moves by 0.35 rad)
    lo, hi = robot.lower_position_limit, robot.upper_position_limit
    room = np.minimum(center - lo, hi - center)
    amp_max = np.minimum(0.25 * (hi - lo), np.minimum(0.35, 0.8 * room))
    rng = np.random.default_rng([7, int(path)])
    amp = amp_max * rng.uniform(0.6, 1.0, robot.nv)
    freq = rng.uniform(0.15, 0.35, robot.nv)
    phase = rng.uniform(0.0, 2 * np.pi, robot.nv)
    ref = FadeOut(Sinusoid(amp, freq, phase, center), center, MOVE_UNTIL, FADE)
    # the path is linear in a_i about home: scale the joints that are too fast
    peak = np.abs(ref.sample(np.arange(0.0, DURATION, GRID))[1]).max(axis=0)
    limit = SPEED_SHARE * robot.velocity_limit
    fast = np.isfinite(limit) & (peak > limit)
    if not fast.any():
        return ref
    amp = np.where(fast, amp * limit / np.where(fast, peak, 1.0), amp)
    return FadeOut(Sinusoid(amp, freq, phase, center), center, MOVE_UNTIL, FADE)
