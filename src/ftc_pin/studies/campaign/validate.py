"""The checks of a whole campaign plan: its values alone, then together, then its size.

:class:`~ftc_pin.studies.campaign.spec.Campaign` runs :func:`check_values` and
:func:`check_together` when it is built, so a plan is refused before anything
runs, whether it comes from TOML or from Python. The functions read the
campaign's fields only; they do not build robots (``Campaign.check`` does).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...control.registry import CONTROLLER_KINDS, build_gains, check_options
from ...exceptions import CampaignError, FtcPinError
from ...faults.spec import FAULT_KINDS, make_fault
from ...references import Reference
from ..rows import window_of
from .values import (
    ENGINES,
    MAX_SCENARIOS,
    REFERENCE_KINDS,
    boolean,
    disturbance_table,
    joint_list,
    number,
    numbers,
    pair,
    plant_table,
    reference_table,
    text,
    text_list,
    whole,
)

__all__ = [
    "MIN_HOLD",
    "MIN_STEPS",
    "PlanWarning",
    "check_speed",
    "check_together",
    "check_values",
    "check_window",
    "min_hold_error",
    "plan_size",
]

#: the fewest control periods a run may have: ``duration / dt >= MIN_STEPS``
MIN_STEPS = 10

#: the default ``campaign.min_hold`` [s]; a value given (in TOML: any) must be < duration
MIN_HOLD = 1.0
#: the default ``campaign.healthy_from`` [s]; a value given must be < duration
HEALTHY_FROM = 0.5


def min_hold_error(min_hold: float, duration: float) -> CampaignError:
    """The error for a ``min_hold`` that no run of ``duration`` seconds can meet."""
    return CampaignError(
        f"campaign.min_hold = {min_hold!r} with campaign.duration = {duration!r}; expected "
        "min_hold < duration (a run is recovered once it is back in the bands at least "
        "min_hold s before its reference stops moving, so no run could be)"
    )


def check_values(c: Any) -> None:
    """Every value of a campaign ``c``, alone; errors name the key (no prefix)."""
    if not c.robots:
        raise CampaignError("[[robots]] is empty; expected at least one robot")
    if not c.controllers:
        raise CampaignError("[[controllers]] is empty; expected at least one")
    for ctrl in c.controllers:
        if ctrl.kind not in CONTROLLER_KINDS:
            raise CampaignError(
                f"controller {ctrl.name!r} has kind = {ctrl.kind!r}; expected one of "
                f"{', '.join(CONTROLLER_KINDS)}"
            )
    if len({ctrl.name for ctrl in c.controllers}) != len(c.controllers):
        raise CampaignError("controller names must be unique")
    f = c.faults
    if isinstance(f.kinds, str) or not f.kinds:
        raise CampaignError(
            f"faults.kind = {f.kinds!r}; expected one or a list of {', '.join(FAULT_KINDS)}"
        )
    for kind in f.kinds:
        if kind not in FAULT_KINDS:
            raise CampaignError(f"faults.kind = {kind!r}; expected one of {', '.join(FAULT_KINDS)}")
    for i, r in enumerate(c.robots):
        kind = r.reference.get("kind") if isinstance(r.reference, Mapping) else None
        if kind not in REFERENCE_KINDS:
            raise CampaignError(
                f"robot {r.source!r} has reference kind = {kind!r}; expected one "
                f"of {', '.join(REFERENCE_KINDS)}"
            )
        key = f"robots[{i}]"
        text(r.source, f"{key}.source")
        if r.gravity is not None:
            number(r.gravity, f"{key}.gravity")
        text_list(r.locked_joints, f"{key}.locked_joints")
        reference_table(r.reference, f"{key}.reference")
        boolean(r.start_on_reference, f"{key}.start_on_reference")
        plant_table(r.plant, f"{key}.plant")
        text(r.engine, f"{key}.engine", ENGINES)
    for key in ("duration", "dt", "position_band", "speed_band"):
        value = getattr(c, key)
        if not (
            isinstance(value, (int, float))
            and not isinstance(value, bool)
            and math.isfinite(value)
            and value > 0
        ):
            raise CampaignError(f"campaign.{key} = {value!r}; expected a number > 0")
    number(c.min_hold, "campaign.min_hold", minimum=0.0, unit="s")
    number(c.healthy_from, "campaign.healthy_from", minimum=0.0, unit="s")
    whole(c.seed, "campaign.seed")
    if c.disturbance is not None:
        disturbance_table(c.disturbance, "disturbance")
    joint_list(f.joints, "faults.joints")
    numbers(f.factors, "faults.factors")
    numbers(f.onsets, "faults.onsets", finite=False)
    whole(f.random_count, "faults.random.count", maximum=MAX_SCENARIOS)
    pair(f.random_factor, "faults.random.factor")
    pair(f.random_onset, "faults.random.onset")
    boolean(f.healthy, "faults.healthy")
    for i, ctrl in enumerate(c.controllers):
        for key in ("observer", "command_rate", "hedge"):
            value = getattr(ctrl, key)
            if value is not None:
                number(value, f"controllers[{i}].{key}", above=0.0)
        if ctrl.hedge is not None and ctrl.command_rate is None:
            raise CampaignError(
                f"controllers[{i}].hedge = {ctrl.hedge!r} without a command_rate; "
                "expected a command_rate for it to hedge, or no hedge"
            )
        try:
            if ctrl.gains != "for_robot":
                build_gains(ctrl.kind, ctrl.gains)
            check_options(ctrl.kind, ctrl.options, for_robot=ctrl.gains == "for_robot")
        except FtcPinError as exc:
            raise CampaignError(f"controller {ctrl.name!r}: {exc}") from None


def check_together(c: Any) -> None:
    """The checks between a campaign's values: time step, onsets, factor ranges, size."""
    T, dt, f = float(c.duration), float(c.dt), c.faults
    periods = T / dt
    n = round(periods)
    if n < MIN_STEPS or not math.isclose(n * dt, T, rel_tol=1e-9, abs_tol=1e-12):
        raise CampaignError(
            f"campaign.dt = {c.dt!r} with campaign.duration = {c.duration!r} "
            f"({periods:.4g} periods); expected a period that divides the duration into a "
            f"whole number of at least {MIN_STEPS} periods"
        )
    if c.min_hold != MIN_HOLD and not c.min_hold < T:
        raise min_hold_error(c.min_hold, c.duration)
    if c.healthy_from != HEALTHY_FROM and not c.healthy_from < T:
        raise CampaignError(
            f"campaign.healthy_from = {c.healthy_from!r} with campaign.duration = "
            f"{c.duration!r}; expected a time before the end of the run"
        )
    for i, ctrl in enumerate(c.controllers):
        if ctrl.hedge is not None and ctrl.hedge * dt > 0.1:
            raise CampaignError(
                f"controllers[{i}].hedge = {ctrl.hedge!r} rad/s with campaign.dt = {c.dt!r}; "
                f"expected a bandwidth w with w dt <= 0.1 (w <= {0.1 / dt:g} rad/s)"
            )
    span = f"[0, duration = {c.duration!r}) s"
    for k, t in enumerate(f.onsets):
        if not (math.isfinite(t) and 0.0 <= t < T):
            raise CampaignError(f"faults.onsets[{k}] = {t!r}; expected a finite time in {span}")
    j0 = f.joints[0] if f.joints else 0
    valued = [k for k in f.kinds if k != "locked"]
    for k, value in enumerate(f.factors):
        for kind in valued:
            if not _valid_factor(kind, j0, value):
                raise CampaignError(
                    f"faults.factors[{k}] = {value!r}; expected for a {kind} fault "
                    f"{FAULT_KINDS[kind]}"
                )
    if not valued and f.factors:  # the factors would be silently ignored
        raise CampaignError(
            f'faults.factors = {list(f.factors)!r} with faults.kind = "locked": a locked '
            "joint has no factor (it is held where it is at the onset); remove "
            "faults.factors (the grid is then faults.joints x faults.onsets)"
        )
    if valued:
        names, grid = ("joints", "factors", "onsets"), (f.joints, f.factors, f.onsets)
    else:
        names, grid = ("joints", "onsets"), (f.joints, f.onsets)
    if (f.factors or f.onsets) and not all(grid):
        empty = names[[bool(g) for g in grid].index(False)]
        product = " x ".join(f"faults.{n}" for n in names)
        raise CampaignError(
            f"faults.{empty} is empty, so the grid {product} has no fault; "
            f"give all {len(names)} or none"
        )
    if f.random_count:
        if not f.joints:
            raise CampaignError(
                f"faults.random.count = {f.random_count}: random faults need faults.joints"
            )
        lo, hi = f.random_onset
        if not (0.0 <= lo and round(hi, 6) < T):
            raise CampaignError(
                f"faults.random.onset = {[lo, hi]!r}; expected [low, high] within {span}"
            )
        lo, hi = f.random_factor
        for kind in valued:
            if not all(_valid_factor(kind, j0, round(x, 6)) for x in (lo, hi)):
                raise CampaignError(
                    f"faults.random.factor = {[lo, hi]!r}; expected [low, high] within the "
                    f"range of a {kind} fault: {FAULT_KINDS[kind]}"
                )
    total, (nr, nc, nf) = plan_size(c)
    if total > MAX_SCENARIOS:
        raise CampaignError(
            f"the plan has {total} scenarios ({nr} robots x {nc} controllers x {nf} faults); "
            f"the limit is MAX_SCENARIOS = {MAX_SCENARIOS}: split it into smaller campaigns"
        )
    if total == 0:
        raise CampaignError(
            "the plan has no scenario; expected faults.joints, factors and onsets, "
            "faults.random.count > 0 or faults.healthy = true"
        )


class PlanWarning(UserWarning):
    """A plan that runs as given but some of whose runs cannot be judged recovered."""


def check_window(c: Any, where: str, r: Any, ref: Reference) -> None:
    """A fault (or a healthy start) of robot ``r`` too late to be judged recovered while
    ``ref`` still moves (:func:`~ftc_pin.studies.rows.window_of`): refused with a
    ``min_hold`` other than the default :data:`MIN_HOLD`; with the default (as in a
    short trial plan), a :class:`PlanWarning`."""
    w = window_of(ref, c.duration, c.healthy_from)
    last = w.move_until - c.min_hold
    moving = f"its reference moves until {w.move_until:g} s"
    hold = f"a run must be back in the bands {c.min_hold:g} s (min_hold) before that"
    problem = None
    if c.faults.healthy and not c.healthy_from <= last:
        problem = (
            f"{where}: robot {r.source!r}: campaign.healthy_from = {c.healthy_from!r}; "
            f"{moving} and {hold}, so no healthy run can be recovered; expected at "
            f"most {last:g} s"
        )
    late = [(f"faults.onsets[{k}] = {t!r}", "") for k, t in enumerate(c.faults.onsets)]
    late = [x for x, t in zip(late, c.faults.onsets) if not t <= last]
    hi = round(c.faults.random_onset[1], 6)
    if c.faults.random_count and not hi <= last:
        late.append((f"faults.random.onset = {list(c.faults.random_onset)!r}", "some of "))
    if late and problem is None:
        key, some = late[0]
        problem = (
            f"{where}: robot {r.source!r}: {key} s; {moving} and {hold}, so {some}these "
            f"runs cannot be recovered; expected onsets of at most {last:g} s (a longer "
            "path, or a later end of the motion)"
        )
    if problem is None:
        return
    if c.min_hold != MIN_HOLD:
        raise CampaignError(problem)
    warnings.warn(
        PlanWarning(problem + " (with the default min_hold the plan is run as given)"),
        stacklevel=3,
    )


def check_speed(c: Any, where: str, r: Any, ref: Reference, robot: Any, rig: Any) -> None:
    """A reference faster than a joint's URDF speed limit on a plant with the robot's rules
    (``rig.safety``): its speed rule would stop the runs; a :class:`PlanWarning`."""
    fraction = None if rig.safety is None else rig.safety.velocity_fraction
    if fraction is None:
        return
    limit = fraction * robot.velocity_limit  # where the robot's speed rule stops a run
    n = int(min(20_000, max(2, round(c.duration / c.dt) + 1)))
    _, v, _ = ref.sample(np.linspace(0.0, c.duration, n))
    peak = np.max(np.abs(v), axis=0)
    over = np.flatnonzero(peak > limit)
    if not over.size:
        return
    i = int(over[np.argmax(peak[over] / limit[over])])
    warnings.warn(
        PlanWarning(
            f"{where}: robot {r.source!r}: its reference asks {peak[i]:.3g} rad/s of "
            f"{robot.joint_names[i]!r}, and the robot's speed rule on plant.preset = "
            f"{r.plant.get('preset')!r} stops a run above {limit[i]:.4g} rad/s "
            f"({fraction:g} of its limit): a slower path (a longer reference.segment)"
        ),
        stacklevel=3,
    )


def plan_size(c: Any) -> tuple[int, tuple[int, int, int]]:
    """(scenarios, (robots, controllers, faults)), counted without expanding the plan."""
    f = c.faults
    k = len(f.kinds)
    valued = sum(kind != "locked" for kind in f.kinds)  # a locked fault has no factor
    faults = int(bool(f.healthy)) + len(f.joints) * len(f.onsets) * (
        valued * len(f.factors) + (k - valued)
    )
    if f.random_count and f.joints:
        faults += k * int(f.random_count)
    nr, nc = len(c.robots), len(c.controllers)
    return nr * nc * faults, (nr, nc, faults)


def _valid_factor(kind: str, joint: str | int, value: float) -> bool:
    """Whether :func:`~ftc_pin.faults.make_fault` accepts ``value`` for ``kind``."""
    try:
        make_fault(kind, joint, value, 0.0)
    except FtcPinError:
        return False
    return True
