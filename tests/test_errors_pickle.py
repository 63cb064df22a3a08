"""Every error of the family survives pickle, so an error raised in a worker process
reaches the caller intact instead of breaking the pool."""

from __future__ import annotations

import inspect
import multiprocessing
import pickle
import signal
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from ftc_pin import exceptions
from ftc_pin.exceptions import FtcPinError, GainError
from ftc_pin.studies.runner import Interrupted

#: one instance of every error class, built with its own constructor
SAMPLES: dict[type, FtcPinError] = {
    exceptions.FtcPinError: exceptions.FtcPinError("something went wrong"),
    exceptions.UrdfError: exceptions.UrdfError(
        "/a/robot.urdf", "mass is -1 kg; expected a mass >= 0", element="link 'l1'", line=12
    ),
    exceptions.UnsupportedJointError: exceptions.UnsupportedJointError(
        "r.urdf", "type 'floating' is not supported", element="joint 'j1'", line=4
    ),
    exceptions.JointNotFoundError: exceptions.JointNotFoundError(
        "elbow", ["joint1", "joint2"], "robot 'two_link'"
    ),
    exceptions.DimensionError: exceptions.DimensionError("q0", (3,), (2,)),
    exceptions.NonFiniteError: exceptions.NonFiniteError("q0", 1, float("nan"), "joint2"),
    exceptions.ArgumentError: exceptions.ArgumentError("gravity", "abc", "a finite number"),
    exceptions.GainError: exceptions.GainError("K0", -1.0, "a value > 0"),
    exceptions.FaultError: exceptions.FaultError("factor = -1: expected a factor in [0, 1]"),
    exceptions.CampaignError: exceptions.CampaignError("plan.toml: key 'duration': bad"),
    exceptions.DivergenceError: exceptions.DivergenceError(
        1.25, 1250, "joint2", "v", float("inf"), "velocity is not finite"
    ),
    exceptions.RobotError: exceptions.RobotError("127.0.0.2", "connection refused"),
    exceptions.ReflexError: exceptions.ReflexError(
        "127.0.0.2", 0.25, 250, ["controller_torque_discontinuity"], "motion aborted", "run.parquet"
    ),
    Interrupted: Interrupted(signal.SIGTERM),
}


def _family() -> set[type]:
    found = {
        obj
        for _, obj in inspect.getmembers(exceptions, inspect.isclass)
        if issubclass(obj, FtcPinError) and obj.__module__ == exceptions.__name__
    }
    return found | {Interrupted}


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return a == b


def test_every_class_of_the_family_has_a_sample():
    assert _family() == set(SAMPLES), "add the new error class to SAMPLES"


@pytest.mark.parametrize("cls", list(SAMPLES), ids=lambda c: c.__name__)
def test_round_trip_keeps_type_message_and_attributes(cls):
    err = SAMPLES[cls]
    assert type(err) is cls
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is cls
    assert str(back) == str(err) and back.args == err.args
    assert set(vars(back)) == set(vars(err))
    for k, v in vars(err).items():
        assert _same(getattr(back, k), v), k
    assert isinstance(back, FtcPinError)


def test_an_unpicklable_attribute_becomes_its_repr():
    err = GainError("callback", lambda: None, "a number")
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err)
    assert isinstance(back.value, str) and "lambda" in back.value


def test_joint_not_found_message_is_not_quoted_by_key_error():
    back = pickle.loads(pickle.dumps(SAMPLES[exceptions.JointNotFoundError]))
    assert str(back).startswith("no joint 'elbow'")


def _raise_gain_error(value: float) -> None:
    raise GainError("dt", value, "a finite number > 0 [s]")


def test_an_error_raised_in_a_spawned_worker_reaches_the_parent():
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        future = pool.submit(_raise_gain_error, -1.0)
        with pytest.raises(GainError, match=r"gain dt = -1\.0 is invalid") as exc:
            future.result(timeout=60)
        assert exc.value.name == "dt" and exc.value.value == -1.0
        # the pool is not broken: it still runs work
        assert pool.submit(abs, -3).result(timeout=60) == 3
