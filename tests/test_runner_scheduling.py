"""The runner keeps every core busy: longest runs first, and new work as soon as it is known.

A pool starts the runs with the largest cost estimate first (LPT), so that the last
minutes of a study are not spent on one core; :meth:`Runner.stream` submits a
tuning's next trial when its last run is in, so no worker waits for a round. None of
this changes a result: a tuning on two workers gives the trials of one.
"""

from __future__ import annotations

import json
import os
import time

import pytest

from ftc_pin.exceptions import ArgumentError
from ftc_pin.studies.benchmark.tune import tune
from ftc_pin.studies.runner import Runner, check_costs, run_all


def _timed(seconds: float) -> tuple[float, float, int]:
    start = time.time()
    time.sleep(seconds)
    return seconds, start, os.getpid()


def _square(x: int) -> int:
    return x * x


def test_costs_order_the_runs_longest_first():
    assert check_costs(None, "abc") == [0, 1, 2]
    assert check_costs([1.0, 5.0, 3.0], "abc") == [1, 2, 0]
    assert check_costs(lambda x: -x, [1, 2, 3]) == [0, 1, 2]
    assert check_costs([2.0, 2.0, 1.0], "abc") == [0, 1, 2]  # ties keep the given order
    for bad in ([1.0], [1.0, float("nan"), 2.0], [True, 1.0, 2.0], ["1", 1.0, 2.0]):
        with pytest.raises(ArgumentError, match="cost"):
            check_costs(bad, "abc")


def test_a_pool_starts_the_costliest_run_first():
    """Given last, the long run starts with the first pair (not after the short ones)."""
    items = [0.3, 0.3, 0.3, 0.3, 1.2]
    out = dict(run_all(_timed, items, workers=2, progress=False, cost=items))
    starts = sorted(start for _, start, _ in out.values())
    assert out[4][1] < starts[2]  # in the given order it would start third or later
    assert {i: s for i, (s, _, _) in out.items()} == dict(enumerate(items))


@pytest.mark.parametrize("workers", [1, 2])
def test_stream_submits_the_work_each_result_makes(workers):
    def more(key, out):
        return [(key + 10, key + 10)] if key < 10 else []

    with Runner(workers=workers) as runner:
        got = dict(runner.stream(_square, [(k, k) for k in range(3)], more))
    assert got == {0: 0, 1: 1, 2: 4, 10: 100, 11: 121, 12: 144}


def test_one_pool_serves_many_batches():
    with Runner(workers=2) as runner:
        first = dict(runner.map(_timed, [0.01, 0.01], progress=False))
        pool = runner._pool
        second = dict(runner.map(_timed, [0.01, 0.01, 0.01], progress=False))
        assert runner._pool is pool  # the workers were started once
    pids = {p for *_, p in first.values()} | {p for *_, p in second.values()}
    assert len(pids) <= 2 and os.getpid() not in pids
    assert runner._pool is None  # ended with the block


def test_a_tuning_on_two_workers_gives_the_trials_of_one(tmp_path):
    docs = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        doc = tune(
            ["two_link"],
            ["ideal"],
            out,
            controllers=["CTC-PD", "SMC"],
            trials=2,
            workers=workers,
            progress=False,
        )
        trials = {
            p.relative_to(out).as_posix(): json.loads(p.read_text())
            for p in sorted(out.glob("*/*/seed*/*.json"))
        }
        docs[workers] = (
            [(p["controller"], p["params"], p["cost"]) for p in doc["presets"]],
            {k: (t["number"], t["params"], t["cost"]) for k, t in trials.items()},
        )
    assert len(docs[1][1]) == 4
    assert docs[1] == docs[2]
