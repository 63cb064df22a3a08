"""A benchmark run and its row, judged while the arm moves, on the true state, by robot rules.

Row columns (every error computed on the true plant state, never the measured one):

- ``status``: ``ok``; ``aborted`` (the robot's rules stopped the run: ``reflex``
  names the rule, for example ``torque_rate``); ``diverged`` (a runaway state,
  or a tracking error past :data:`DIVERGED_RAD` = 1 rad at any time, whatever
  the speed); ``failed`` (any other error, in ``error``). Only ``ok`` runs can
  recover; the others are failures, counted in every median and worst case
  (their errors are set to :data:`DIVERGED_RAD`);
- ``recovered``: from some time t_r on, every joint within |z| <= 0.02 rad
  *and* the paper's |z'| <= 0.1 rad/s, until the motion ends
  (:data:`~ftc_pin.studies.benchmark.cases.MOVE_UNTIL`), with t_r at least
  :data:`MIN_HOLD` before it: re-entering the band while the reference still
  moves, and staying in it. Healthy runs are judged from :data:`HEALTHY_FROM`;
- ``recover_time`` [s]: t_r - onset (inf if not recovered);
- ``rms_motion``, ``worst_motion`` [rad]: RMS and largest of max_i |z_i| from the
  onset (healthy: from :data:`HEALTHY_FROM`) to the end of the motion;
- ``jitter_rest`` [rad/s]: the largest true joint speed at rest (from 0.25 s
  after the fade to the end);
- ``filter_active``: the fraction of periods in which libfranka's low-pass
  moved a joint's command by more than 1 % of its effort limit;
  ``rate_limited``: the fraction of periods in which the rate limit bound (or,
  without ``limit_rate``, would have: the reflex); ``self_limited``: the fraction
  of periods in which the controller's own rate bound changed its command
  (:class:`~ftc_pin.control.rate.RateLimited`; 0 without one); ``peak_effort``: the largest
  |tau_applied_i| / tau_max,i; ``max_rate`` [N m/s]: the largest change of the
  wire torque per second; ``chattering`` [N m/s]; ``energy`` [N^2 m^2 s];
- ``feasible`` and ``why``: the feasibility oracle on the true arm, friction and
  disturbance included.

The tuning cost of a row is ``worst_motion`` (capped at 1 rad) + 1 if not
recovered + 10 if not ``ok``: lower is better.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...analysis.feasibility import check_feasible
from ...exceptions import DivergenceError
from ...sim.loop import simulate
from ...sim.result import SimulationResult
from ..runner import Interrupted
from .cases import DT, DURATION, FADE, MOVE_UNTIL, Case, model_of
from .families import family

__all__ = ["BANDS", "DIVERGED_RAD", "cost", "judge", "run_case"]

#: the position band [rad] and the paper's velocity-error band [rad/s]
BANDS = (0.02, 0.1)
#: the band must hold for at least this long before the motion ends [s]
MIN_HOLD = 0.5
#: healthy runs are judged from this time on [s]
HEALTHY_FROM = 0.5
#: a tracking error past this is a diverged run [rad]
DIVERGED_RAD = 1.0
#: what the low-pass must change, as a fraction of the effort limit, to count as active
FILTER_ACTIVE = 0.01


def cost(row: Mapping[str, Any]) -> float:
    """The tuning objective of one row (module docstring)."""
    if row["status"] != "ok":
        return 12.0
    return min(float(row["worst_motion"]), 1.0) + (0.0 if row["recovered"] else 1.0)


def _recovery(res: SimulationResult, start: float) -> float:
    """The first t_r >= start after which every joint stays in the bands until MOVE_UNTIL."""
    t = res.t
    w = (t >= start) & (t <= MOVE_UNTIL)
    inside = (np.abs(res.z[w]) <= BANDS[0]).all(axis=1) & (np.abs(res.z_dot[w]) <= BANDS[1]).all(
        axis=1
    )
    if not inside.size or not inside[-1]:
        return math.inf
    out = np.flatnonzero(~inside)
    first = 0 if not out.size else int(out[-1]) + 1
    tr = float(t[w][first])
    return tr if tr <= MOVE_UNTIL - MIN_HOLD else math.inf


def judge(res: SimulationResult, case: Case) -> dict[str, Any]:
    """The row's metrics of a finished (or stopped) run (module docstring)."""
    model = res.robot
    start = case.onset if case.joint is not None else HEALTHY_FROM
    zmax = np.abs(res.z).max(axis=1)
    out: dict[str, Any] = {}
    trip = res.safety.first() if res.safety is not None else None
    if res.stopped and trip is not None:
        out.update(status="aborted", reflex=trip.rule, error=trip.describe())
    elif zmax.size and float(zmax.max()) > DIVERGED_RAD:
        k = int(np.argmax(zmax > DIVERGED_RAD))
        out.update(
            status="diverged",
            error=f"|z| = {zmax[k]:.3g} rad > {DIVERGED_RAD:g} rad at t = {res.t[k]:.3f} s",
        )
    w = (res.t >= start) & (res.t <= MOVE_UNTIL)
    zm = zmax[w]
    if out.get("status") is None:
        tr = _recovery(res, start)
        rest = res.t >= MOVE_UNTIL + FADE + 0.25
        out.update(
            recovered=math.isfinite(tr),
            # to the nanosecond: a recovery at the onset is 0, not a rounding error
            recover_time=max(0.0, round(tr - start, 9)) if math.isfinite(tr) else math.inf,
            rms_motion=float(np.sqrt(np.mean(zm**2))) if zm.size else math.nan,
            worst_motion=float(zm.max()) if zm.size else math.nan,
            jitter_rest=float(np.abs(res.v[rest]).max()) if rest.any() else math.nan,
        )
    else:
        out.update(
            recovered=False,
            recover_time=math.inf,
            rms_motion=DIVERGED_RAD,
            worst_motion=DIVERGED_RAD,
            jitter_rest=math.nan,
        )
    lim = model.effort_limit
    wire = res.extras.get("tau_sent", res.tau_cmd)
    asked = res.tau_cmd - res.extras["tau_robot"] if "tau_robot" in res.extras else res.tau_cmd
    n = len(res.t)
    filt = 0.0
    if "tau_sent" in res.extras and n > 1:
        filt = float((np.abs(wire[1:] - asked[1:]) > FILTER_ACTIVE * lim).any(axis=1).mean())
    rate = 0.0
    if res.safety is not None and res.safety.rate_limited is not None and n:
        rate = float(res.safety.rate_limited.any(axis=1).mean())
    own = res.controller_states.get("rate_limited")
    mine = float((own > 0).any(axis=1).mean()) if own is not None and len(own) else 0.0
    out.update(
        filter_active=filt,
        rate_limited=rate,
        self_limited=mine,
        peak_effort=float((np.abs(res.tau_applied) / lim).max()),
        max_rate=float(np.abs(np.diff(wire, axis=0)).max() / DT) if n > 1 else 0.0,
        chattering=float(res.chattering_index().sum()) if n > 1 else 0.0,
        energy=float(res.control_energy().sum()) if n > 1 else 0.0,
    )
    return out


def run_case(args: tuple[str, Mapping[str, float], Case]) -> dict[str, Any]:
    """Simulate ``family(name).make(...)`` with ``params`` on ``case``; return its row."""
    name, params, case = args
    t0 = time.perf_counter()
    model = model_of(case.robot)
    rig = case.rig()
    ref = case.reference()
    faults = case.faults()
    feas = check_feasible(rig.plant, ref, faults, DURATION, disturbance=rig.disturbance)
    row: dict[str, Any] = {
        "robot": case.robot,
        "plant": case.plant,
        "controller": name,
        "split": case.split,
        "case": case.label,
        "joint": -1 if case.joint is None else case.joint,
        "factor": case.factor,
        "onset": case.onset,
        "seed": case.seed,
        "path": case.path,
        "payload": case.payload,
        "spread": case.spread,
        "healthy": case.joint is None,
        "feasible": feas.recoverable,
        "why": feas.reason,
        "status": "ok",
        "reflex": "",
        "error": "",
        "recovered": False,
        "recover_time": math.inf,
        "rms_motion": math.nan,
        "worst_motion": math.nan,
        "jitter_rest": math.nan,
        "filter_active": math.nan,
        "rate_limited": math.nan,
        "self_limited": math.nan,
        "peak_effort": math.nan,
        "max_rate": math.nan,
        "chattering": math.nan,
        "energy": math.nan,
    }
    q0, v0, _ = ref.evaluate(0.0)
    try:
        ctrl = family(name).make(model, DT, params, latency=rig.latency, drive=rig.actuators)
        res = simulate(
            model,
            ctrl,
            ref,
            duration=DURATION,
            dt=DT,
            faults=faults,
            disturbance=rig.disturbance,
            q0=q0,
            v0=v0,
            plant=rig.plant,
            actuators=rig.actuators,
            sensors=rig.sensors,
            safety=rig.safety,
            robot_gravity=rig.robot_gravity,
            progress=False,
        )
        row.update(judge(res, case))
    except DivergenceError as exc:
        row.update(
            status="diverged",
            error=str(exc),
            rms_motion=DIVERGED_RAD,
            worst_motion=DIVERGED_RAD,
        )
    except Interrupted:  # a signal stops the tuning or the evaluation: no row for this run
        raise
    except Exception as exc:  # a failed run is a row; the report counts it as a failure
        row.update(
            status="failed",
            error=f"{type(exc).__name__}: {exc}",
            rms_motion=DIVERGED_RAD,
            worst_motion=DIVERGED_RAD,
        )
    row["cost"] = cost(row)
    row["wall_time"] = time.perf_counter() - t0
    return row
