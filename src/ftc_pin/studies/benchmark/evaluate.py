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

from ..campaign.run import run_scenario
from ..rows import METRICS, REST_AFTER, Judging, Window, cost
from .cases import FADE, MOVE_UNTIL, Case
from .families import family

__all__ = ["BANDS", "DIVERGED_RAD", "JUDGING", "WINDOW", "cost", "run_case"]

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


def run_case(args: tuple[str, Mapping[str, float], Case]) -> dict[str, Any]:
    """Run ``family(name)`` with ``params`` on ``case``; return its row.

    The run is the campaign scenario :meth:`Case.spec` describes, run by the
    campaign's :func:`~ftc_pin.studies.campaign.run.run_scenario`: the benchmark is
    a campaign plus the tuner. The row is the case's columns, then the scenario
    row's feasibility and metric columns, the tuning ``cost`` and ``wall_time``.
    """
    name, params, case = args
    t0 = time.perf_counter()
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
    }
    ran = run_scenario(case.spec(family(name).spec(params), JUDGING, HEALTHY_FROM))
    row["feasible"], row["why"] = ran["feasible"], ran["why"]
    row.update({k: ran[k] for k in METRICS})
    row["cost"] = cost(row)
    row["wall_time"] = time.perf_counter() - t0
    return row
