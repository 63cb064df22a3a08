"""The robot's own reflexes, enforced by franka-sim: a healthy run is clean, a discontinuity
ends the motion and reaches the user as a ReflexError, after the run so far is saved.

franka-sim pins numpy 1.26 and mujoco < 3.3, so the suite makes it a virtual
environment of its own (once, cached: ftc_pin.backends.franka_sim) and starts
its server from there on a free loopback address, with franky-sim's FR3 MJCF.
"""

from __future__ import annotations

import time

import numpy as np
import psutil
import pytest

pytest.importorskip("pylibfranka")
pytest.importorskip("franky_sim")

from ftc_pin import (  # noqa: E402
    ComputedTorquePD,
    FrankaRobot,
    LossOfEffectiveness,
    ReflexError,
    SafetyLimits,
    Step,
    load_result,
    run,
)
from ftc_pin.backends.franka_sim import FrankaSim  # noqa: E402
from ftc_pin.backends.franky_sim import franky_sim_model  # noqa: E402
from ftc_pin.references import MinimumJerkPath  # noqa: E402

from .test_franka import DT, STROKE, Chattering  # noqa: E402


@pytest.fixture(scope="module")
def server():
    try:
        sim = FrankaSim()
    except Exception as exc:  # no registry to install franka-sim from
        pytest.skip(f"franka-sim is not available: {exc}")
    with sim:
        yield sim


@pytest.fixture(scope="module")
def fr3():
    return franky_sim_model()


@pytest.fixture(scope="module")
def robot(server, fr3):
    backend = FrankaRobot(server.address, fr3)
    yield backend
    backend.disconnect()


@pytest.fixture
def reference(robot):
    """The stroke from where the robot is now, at rest (each test starts from there)."""
    for _ in range(2000):
        if np.abs(robot.connect().read_once().dq).max() < 1e-3:
            break
        time.sleep(0.002)
    q0 = robot.current_position()
    return MinimumJerkPath([q0, q0 + STROKE, q0], 1.0)


#: franka-sim runs in real time, not in lockstep: on a loaded 2-core machine the client
#: can miss a few periods in a row, which the watchdog (its own test: test_safety.py)
#: would rightly stop; here the robot's rules are under test
LENIENT = SafetyLimits(watchdog_periods=100)


def test_a_smooth_controller_runs_cleanly_under_the_robots_reflexes(robot, fr3, reference):
    """CTC-PD, a 50 % loss on joint 4 from 1 s: no reflex, no trip.

    (With the observer fed forward, the real-time robot's late periods, which it
    fills with the last command, now and then make the observer's feed-forward
    chatter at the fault's onset, and the layer stops it: docs/robot.md.)
    """
    ctrl = ComputedTorquePD.for_robot(fr3, DT)
    loss = LossOfEffectiveness("joint4", schedule=Step(1.0), factor=0.5)
    res = run(robot, ctrl, reference, duration=3.0, faults=[loss], safety=LENIENT)
    assert len(res.t) == 3001 and res.safety.ok, res.safety.summary()
    # it tracks: doing nothing leaves the whole 0.2 rad stroke; CTC-PD without the
    # observer leaves 0.03-0.04 rad to the friction its model does not know
    assert res.max_error().max() < 0.25 * np.abs(STROKE).max()
    assert res.fault_active[1500:, 3].all()


def test_a_discontinuity_is_the_robots_reflex_reported_as_ours(robot, fr3, reference, tmp_path):
    log = tmp_path / "reflex.parquet"
    off = SafetyLimits(torque_rate="off", watchdog_periods=100)  # the discontinuity goes out
    with pytest.raises(ReflexError) as info:
        run(robot, Chattering(fr3, DT), reference, duration=1.0, safety=off, log=log)
    err = info.value
    assert "controller_torque_discontinuity" in err.reflexes
    assert err.address == robot.address and err.log == str(log)
    saved = load_result(log, robot=fr3)
    assert saved.safety.trips[-1].rule == "robot_reflex"
    assert "controller_torque_discontinuity" in saved.safety.trips[-1].detail
    # the robot recovers, and the same controller with our layer on never reaches it
    robot.recover()
    res = run(robot, Chattering(fr3, DT), reference, duration=1.0, safety=LENIENT)
    assert res.stopped and res.safety.first().rule == "chattering", res.safety.summary()


def test_franka_sim_listens_on_loopback_only(server, robot):
    conns = psutil.Process(server.process.pid).net_connections(kind="inet")
    assert conns
    for c in conns:
        assert c.laddr.ip == server.address, c
