"""A benchmark run and its row, judged while the arm moves, on the true state, by robot rules.

A row has the case's columns (robot, plant, controller, split, case, joint,
factor, onset, seed, path, payload, spread, healthy), the feasibility oracle's
``feasible`` and ``why`` (on the true arm, friction and disturbance included),
the metric columns of the one row schema (:mod:`ftc_pin.studies.rows`: status,
recovered, the errors while moving, the robot's rules, saturation, the fault
estimate), ``cost`` and ``wall_time``. The benchmark judges with the default
:class:`~ftc_pin.studies.rows.Judging` (0.02 rad, 0.1 rad/s, held 0.5 s, 1 rad
diverged), healthy runs from :data:`HEALTHY_FROM`, the motion until
:data:`~ftc_pin.studies.benchmark.cases.MOVE_UNTIL` and the rest from 0.25 s
after the fade.

The tuning cost of a row is :func:`~ftc_pin.studies.rows.cost`: ``worst_motion``
(capped at 1 rad) + 1 if not recovered, 12 if not ``ok``: lower is better.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from ...analysis.feasibility import check_feasible
from ...exceptions import DivergenceError
from ...sim.result import SimulationResult
from ...sim.scenario import Scenario
from ..rows import METRICS, REST_AFTER, Judging, Window, cost, failure
from ..rows import judge as judge_row
from ..runner import Interrupted
from .cases import DT, DURATION, FADE, MOVE_UNTIL, Case, model_of
from .families import family

__all__ = ["BANDS", "DIVERGED_RAD", "JUDGING", "cost", "judge", "run_case"]

#: how the benchmark judges a run (the one row schema's defaults)
JUDGING = Judging()
#: the position band [rad] and the paper's velocity-error band [rad/s]
BANDS = (JUDGING.position_band, JUDGING.speed_band)
#: healthy runs are judged from this time on [s]
HEALTHY_FROM = 0.5
#: a tracking error past this is a diverged run [rad]
DIVERGED_RAD = JUDGING.diverged
#: the benchmark's judging window: healthy from 0.5 s, moving until MOVE_UNTIL, at rest
#: from 0.25 s after the fade
WINDOW = Window(HEALTHY_FROM, MOVE_UNTIL, MOVE_UNTIL + FADE + REST_AFTER)


def judge(res: SimulationResult, case: Case) -> dict[str, Any]:
    """The row's metric columns of a finished (or stopped) run of ``case``."""
    if case.joint is None:
        return judge_row(res, WINDOW, judging=JUDGING)
    return judge_row(
        res,
        WINDOW,
        onset=case.onset,
        fault=(case.joint, "loss_of_effectiveness", case.factor),
        judging=JUDGING,
    )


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
        **METRICS,
    }
    q0, v0, _ = ref.evaluate(0.0)
    try:
        ctrl = family(name).make(model, DT, params, latency=rig.latency, drive=rig.actuators)
        scenario = Scenario(
            robot=model,
            controller=ctrl,
            reference=ref,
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
            name=f"{name} on {case.label}",
        )
        row.update(judge(scenario.run(progress=False), case))
    except DivergenceError as exc:
        row.update(failure("diverged", str(exc), JUDGING))
    except Interrupted:  # a signal stops the tuning or the evaluation: no row for this run
        raise
    except Exception as exc:  # a failed run is a row; the report counts it as a failure
        row.update(failure("failed", f"{type(exc).__name__}: {exc}", JUDGING))
    row["cost"] = cost(row)
    row["wall_time"] = time.perf_counter() - t0
    return row
