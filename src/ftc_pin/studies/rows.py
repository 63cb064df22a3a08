"""One row schema for every study: a run judged while the arm moves, on the true state.

The benchmark (:mod:`ftc_pin.studies.benchmark.evaluate`) and the campaigns
(:mod:`ftc_pin.studies.campaign.run`) judge their runs here, by the same
rules, into the same columns (:data:`METRICS`). Every error is computed on the
true plant state, never the measured one.

- ``status``: ``ok``; ``aborted`` (the robot's rules stopped the run:
  ``reflex`` names the rule, for example ``torque_rate``); ``diverged`` (a
  runaway state, or a tracking error past :attr:`Judging.diverged` = 1 rad at
  any time, whatever the speed); ``failed`` (any other error, in ``error``).
  Only ``ok`` runs can recover; the others are failures, counted in every
  median and worst case (their ``rms_motion`` and ``worst_motion`` are set to
  :attr:`Judging.diverged`; ``rms_before`` and ``worst_before`` stay NaN, and
  a run that raised has NaN in the columns below it);
- ``recovered``: from some time t_r on, every joint within
  |z| <= :attr:`Judging.position_band` *and* |z'| <= :attr:`Judging.speed_band`
  (the paper's 0.02 rad and 0.1 rad/s), until the reference stops moving
  (:attr:`Window.move_until`), with t_r at least :attr:`Judging.min_hold`
  before it: back in the bands while the reference still moves, and for good.
  A run is judged from its fault's onset; a healthy run from
  :attr:`Window.start`;
- ``recover_time`` [s]: t_r - the start (inf if not recovered);
- ``rms_before``, ``worst_before`` [rad]: RMS and largest of max_i |z_i| from
  the healthy start to the onset (NaN for a healthy run or an onset before it);
- ``rms_motion``, ``worst_motion`` [rad]: the same from the start to the end of
  the motion;
- ``jitter_rest`` [rad/s]: the largest true joint speed at rest (from
  :attr:`Window.rest_from` to the end; NaN for a reference that never rests);
- ``filter_active``: the fraction of periods in which the robot's command
  low-pass moved a joint's command by more than :attr:`Judging.filter_active`
  (1 %) of its effort limit; ``rate_limited``: the fraction of the run's samples
  in which the robot's rate limit bound (or, without ``limit_rate``, would have: the
  reflex); ``self_limited``: the fraction of periods in which the controller's
  own rate bound changed its command (:class:`~ftc_pin.control.rate.RateLimited`;
  0 without one);
- ``saturated``: the fraction of the run's samples in which the drive's
  saturation stage held some joint at its effort limit (0 on an ideal drive,
  which has none; counted as ``rate_limited`` is);
  ``peak_effort``: the largest |tau_applied_i| / tau_max,i;
- ``max_rate`` [N m/s]: the largest change of the wire torque per second;
  ``chattering`` [N m/s]; ``energy`` [N^2 m^2 s] (whole run, summed over joints);
- ``xi_hat_end``, ``xi_true``, ``xi_error``: an adaptive law's fault estimate
  at the end (``xi_hat`` of the faulted joint for the per-joint law, the
  paper's single ``xi_hat`` otherwise) beside the truth it estimates (1 / e;
  1 when healthy), NaN where the law has none or the fault is not a loss of
  effectiveness.

:func:`cost` is the tuner's objective of a row.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import GainError
from ..references import FadeOut, MinimumJerkPath, Reference
from ..sim.result import SimulationResult

__all__ = ["METRICS", "REST_AFTER", "Judging", "Window", "cost", "failure", "judge", "window_of"]

#: the arm counts as at rest this long after its reference stops [s]
REST_AFTER = 0.25


def _check(name: str, value: float, *, zero: bool = False) -> None:
    what = "a finite number >= 0" if zero else "a finite number > 0"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise GainError(name, value, what)
    if value < 0.0 or (value == 0.0 and not zero):
        raise GainError(name, value, what)


@dataclass(frozen=True)
class Judging:
    """The rules a run is judged by (module docstring); the defaults are the benchmark's.

    Attributes:
        position_band: |z| of every joint must stay within it [rad].
        speed_band: |z'| of every joint must stay within it [rad/s].
        min_hold: the bands must hold for at least this long before the motion ends [s]
            (>= 0).
        diverged: a tracking error past this, at any time, is a diverged run [rad].
        filter_active: what the command low-pass must change, as a fraction of
            the effort limit, to count as active.
    """

    position_band: float = 0.02
    speed_band: float = 0.1
    min_hold: float = 0.5
    diverged: float = 1.0
    filter_active: float = 0.01

    def __post_init__(self) -> None:
        for name in ("position_band", "speed_band", "diverged", "filter_active"):
            _check(name, getattr(self, name))
        _check("min_hold", self.min_hold, zero=True)


@dataclass(frozen=True)
class Window:
    """When a run is judged [s].

    Attributes:
        start: a healthy run's judging starts here (a faulted run's at its onset).
        move_until: the reference stops moving here (the run's end if it never does).
        rest_from: the arm is at rest from here (None: it never is).
    """

    start: float
    move_until: float
    rest_from: float | None = None


def window_of(reference: Reference, duration: float, healthy_from: float) -> Window:
    """The judging window of a run of ``duration`` seconds on ``reference``.

    A :class:`~ftc_pin.references.FadeOut` moves until its fade starts and
    rests from :data:`REST_AFTER` after the fade; a
    :class:`~ftc_pin.references.MinimumJerkPath` moves until its last
    waypoint and rests from :data:`REST_AFTER` after it; any other reference
    (a sinusoid, the paper's) moves until the run ends and never rests.
    """
    move, rest = float(duration), None
    if isinstance(reference, FadeOut):
        move, rest = reference.start, reference.rest_from + REST_AFTER
    elif isinstance(reference, MinimumJerkPath):
        move = reference.duration
        rest = move + REST_AFTER
    move = min(move, float(duration))
    if rest is not None and not rest < duration:
        rest = None
    return Window(float(healthy_from), move, rest)


#: every metric column of a row, with its value before a run is judged
METRICS: Mapping[str, Any] = {
    "status": "ok",
    "reflex": "",
    "error": "",
    "recovered": False,
    "recover_time": math.inf,
    "rms_before": math.nan,
    "worst_before": math.nan,
    "rms_motion": math.nan,
    "worst_motion": math.nan,
    "jitter_rest": math.nan,
    "filter_active": math.nan,
    "rate_limited": math.nan,
    "self_limited": math.nan,
    "saturated": math.nan,
    "peak_effort": math.nan,
    "max_rate": math.nan,
    "chattering": math.nan,
    "energy": math.nan,
    "xi_hat_end": math.nan,
    "xi_true": math.nan,
    "xi_error": math.nan,
}


def cost(row: Mapping[str, Any]) -> float:
    """The tuning objective of one row: ``worst_motion`` (capped at 1) + 1 if not
    recovered; 12 if the run is not ``ok``. Lower is better."""
    if row["status"] != "ok":
        return 12.0
    return min(float(row["worst_motion"]), 1.0) + (0.0 if row["recovered"] else 1.0)


def failure(status: str, error: str, judging: Judging = Judging()) -> dict[str, Any]:
    """The metric columns of a run that raised (``diverged`` or ``failed``)."""
    return {
        "status": status,
        "error": error,
        "rms_motion": judging.diverged,
        "worst_motion": judging.diverged,
    }


def _recovery(res: SimulationResult, start: float, window: Window, judging: Judging) -> float:
    """The first t_r >= start after which every joint stays in the bands until move_until."""
    t = res.t
    w = (t >= start) & (t <= window.move_until)
    inside = (np.abs(res.z[w]) <= judging.position_band).all(axis=1) & (
        np.abs(res.z_dot[w]) <= judging.speed_band
    ).all(axis=1)
    if not inside.size or not inside[-1]:
        return math.inf
    out = np.flatnonzero(~inside)
    first = 0 if not out.size else int(out[-1]) + 1
    tr = float(t[w][first])
    return tr if tr <= window.move_until - judging.min_hold else math.inf


def _estimate(res: SimulationResult, fault: tuple[int, str, float] | None) -> dict[str, float]:
    xi = res.controller_states.get("xi_hat")
    out = {"xi_hat_end": math.nan, "xi_true": math.nan, "xi_error": math.nan}
    if xi is None or not len(xi):
        return out
    last = np.asarray(xi[-1])
    if last.ndim == 0 or last.size == 1:
        out["xi_hat_end"] = float(last.reshape(-1)[0])
    elif fault is not None:
        out["xi_hat_end"] = float(last[fault[0]])
    else:
        out["xi_hat_end"] = float(last.max())
    if fault is None:
        out["xi_true"] = 1.0
    elif fault[1] == "loss_of_effectiveness" and fault[2] > 0.0:
        out["xi_true"] = 1.0 / float(fault[2])
    out["xi_error"] = out["xi_hat_end"] - out["xi_true"]
    return out


def judge(
    res: SimulationResult,
    window: Window,
    *,
    onset: float | None = None,
    fault: tuple[int, str, float] | None = None,
    judging: Judging = Judging(),
) -> dict[str, Any]:
    """Every metric column of a finished (or stopped) run (module docstring).

    Args:
        res: the run.
        window: when it is judged.
        onset: the fault's onset [s] (None: a healthy run, judged from ``window.start``).
        fault: (joint index, kind, factor) of the fault, for the estimate columns.
        judging: the bands and bounds.
    """
    model = res.robot
    start = window.start if onset is None else onset
    zmax = np.abs(res.z).max(axis=1)
    out: dict[str, Any] = dict(METRICS)
    trip = res.safety.first() if res.safety is not None else None
    if res.stopped and trip is not None:
        out.update(status="aborted", reflex=trip.rule, error=trip.describe())
    elif zmax.size and float(zmax.max()) > judging.diverged:
        k = int(np.argmax(zmax > judging.diverged))
        out.update(
            status="diverged",
            error=f"|z| = {zmax[k]:.3g} rad > {judging.diverged:g} rad at t = {res.t[k]:.3f} s",
        )
    w = (res.t >= start) & (res.t <= window.move_until)
    zm = zmax[w]
    b = (res.t >= window.start) & (res.t < start)
    zb = zmax[b]
    if out["status"] == "ok":
        tr = _recovery(res, start, window, judging)
        rest = (
            res.t >= window.rest_from
            if window.rest_from is not None
            else np.zeros(res.t.shape, dtype=bool)
        )
        out.update(
            recovered=math.isfinite(tr),
            # to the nanosecond: a recovery at the onset is 0, not a rounding error
            recover_time=max(0.0, round(tr - start, 9)) if math.isfinite(tr) else math.inf,
            rms_before=float(np.sqrt(np.mean(zb**2))) if zb.size else math.nan,
            worst_before=float(zb.max()) if zb.size else math.nan,
            rms_motion=float(np.sqrt(np.mean(zm**2))) if zm.size else math.nan,
            worst_motion=float(zm.max()) if zm.size else math.nan,
            jitter_rest=float(np.abs(res.v[rest]).max()) if rest.any() else math.nan,
        )
    else:
        out.update(
            recovered=False,
            recover_time=math.inf,
            rms_motion=judging.diverged,
            worst_motion=judging.diverged,
            jitter_rest=math.nan,
        )
    lim = model.effort_limit
    wire = res.extras.get("tau_sent", res.tau_cmd)
    asked = res.tau_cmd - res.extras["tau_robot"] if "tau_robot" in res.extras else res.tau_cmd
    n = len(res.t)
    filt = 0.0
    if "tau_sent" in res.extras and n > 1:
        big = np.abs(wire[1:] - asked[1:]) > judging.filter_active * lim
        filt = float(big.any(axis=1).mean())
    rate = 0.0
    if res.safety is not None and res.safety.rate_limited is not None and n:
        rate = float(res.safety.rate_limited.any(axis=1).mean())
    own = res.controller_states.get("rate_limited")
    mine = float((own > 0).any(axis=1).mean()) if own is not None and len(own) else 0.0
    sat = res.saturated
    out.update(
        filter_active=filt,
        rate_limited=rate,
        self_limited=mine,
        saturated=float(sat.any(axis=1).mean()) if sat is not None and n else 0.0,
        peak_effort=float((np.abs(res.tau_applied) / lim).max()),
        max_rate=float(np.abs(np.diff(wire, axis=0)).max() / res.dt) if n > 1 else 0.0,
        chattering=float(res.chattering_index().sum()) if n > 1 else 0.0,
        energy=float(res.control_energy().sum()) if n > 1 else 0.0,
    )
    out.update(_estimate(res, fault))
    return out
