"""ftc_pin's loop on a Franka through pylibfranka, against a simulated Franka on loopback.

The robot is franky-sim (MuJoCo FR3) speaking libfranka's network protocol, started
by the tests in a child process on a free 127.x.y.z address (libfranka always
connects to port 1337) and stopped at the end; the client is the official
pylibfranka, the same one a user runs on hardware. Nothing here is a mock.
"""

from __future__ import annotations

import numpy as np
import psutil
import pytest

pytest.importorskip("pylibfranka")
pytest.importorskip("franky_sim")

from ftc_pin import (  # noqa: E402
    ComputedTorquePD,
    Controller,
    FaultError,
    FrankaRobot,
    LockedJoint,
    LossOfEffectiveness,
    SafetyLimits,
    Step,
    diagnose,
    load_result,
    run,
)
from ftc_pin.active import ObserverCompensated  # noqa: E402
from ftc_pin.backends.franky_sim import FrankySim, franky_sim_model  # noqa: E402
from ftc_pin.diagnosis import ResidualSettings, calibrate_thresholds  # noqa: E402
from ftc_pin.diagnosis.residual import replay  # noqa: E402
from ftc_pin.references import MinimumJerkPath  # noqa: E402

DT = 1e-3
#: the motion: out and back over 1 s segments, then 1 s at rest
STROKE = np.array([0.2, 0.15, -0.15, 0.2, 0.15, -0.15, 0.2])


@pytest.fixture(scope="module")
def server():
    with FrankySim() as sim:
        yield sim


@pytest.fixture(scope="module")
def fr3():
    return franky_sim_model()


@pytest.fixture(scope="module")
def robot(server, fr3):
    backend = FrankaRobot(server.address, fr3)
    yield backend
    backend.disconnect()


@pytest.fixture(scope="module")
def reference(robot):
    q0 = robot.current_position()
    return MinimumJerkPath([q0, q0 + STROKE, q0], 1.0)


def _pd_observer(fr3):
    """CTC-PD with the momentum observer fed forward: on this robot it trips no rule.

    (The per-joint DSMC with the observer asks for more than 1000 N m/s in a third
    of the periods here and is stopped for chattering: docs/robot.md.)
    """
    return ObserverCompensated(ComputedTorquePD.for_robot(fr3, DT), 30.0)


@pytest.fixture(scope="module")
def healthy(robot, fr3, reference):
    return run(robot, _pd_observer(fr3), reference, duration=3.0)


@pytest.fixture(scope="module")
def faulted(robot, fr3, reference, tmp_path_factory):
    log = tmp_path_factory.mktemp("runs") / "loss.parquet"
    fault = LossOfEffectiveness("joint4", schedule=Step(1.0), factor=0.5)
    res = run(robot, _pd_observer(fr3), reference, duration=3.0, faults=[fault], log=log)
    return res, log


def test_the_loop_tracks_the_reference_on_the_robot(healthy, fr3):
    res = healthy
    assert len(res.t) == 3001 and not res.stopped and res.safety.ok
    # the arm really moved through the stroke: a controller that did nothing would
    # leave an error of the whole stroke (the robot compensates gravity itself)
    moved = np.abs(res.q_meas[1000] - res.q_meas[0])
    np.testing.assert_allclose(moved, np.abs(STROKE), rtol=0.05)
    assert res.max_error().max() < 0.05 * np.abs(STROKE).max()
    assert np.abs(res.z[-1]).max() < 1e-3  # at rest at the start pose again
    # the wire command excludes the gravity the robot adds: tau_sent = tau_cmd - g(q),
    # where the safety layer left the command alone
    import pinocchio as pin

    d = fr3.model.createData()
    g = np.array([pin.computeGeneralizedGravity(fr3.model, d, q) for q in res.q_meas])
    acted = res.safety.rate_limited | res.safety.clipped
    sent = res.extras["tau_sent"]
    np.testing.assert_allclose(sent[~acted], (res.tau_cmd - g)[~acted], atol=1e-9)
    assert np.abs(np.diff(sent, axis=0)).max() <= 1.0 + 1e-9  # 1000 N m/s x 1 ms
    assert res.meta["gravity"].startswith("model")
    assert res.timing is not None and res.timing.tick.size == 3001


def test_an_injected_loss_is_detected_and_isolated_on_the_measured_signals(healthy, faulted, fr3):
    res, _ = faulted
    assert not res.stopped
    np.testing.assert_array_equal(res.fault_active[999, 3], False)
    np.testing.assert_array_equal(res.fault_active[1000:, 3], True)
    # the robot was asked for half the command on joint 4 from 1 s on (its gravity included)
    acted = (res.safety.rate_limited | res.safety.clipped)[:, 3]
    ok = ~acted & (res.t >= 1.0)
    assert ok.sum() > 1900
    np.testing.assert_allclose(res.tau_applied[ok, 3], 0.5 * res.tau_cmd[ok, 3], atol=1e-9)
    np.testing.assert_allclose(
        res.tau_applied, res.extras["tau_sent"] + res.extras["tau_robot"], atol=0
    )
    s = ResidualSettings(gain=50.0)
    healthy_r = replay(fr3, DT, healthy.q_meas, healthy.v_meas, healthy.tau_cmd, s)["residual"]
    th = calibrate_thresholds([healthy_r], 1.0, DT, margin=2.0, settings=s, floor=0.5)
    dg = diagnose(res, thresholds=th)
    first = dg.first_detections()
    assert list(first) == ["joint4"], first
    assert 1.0 < first["joint4"] < 1.2
    # the same detector on the healthy run stays quiet
    assert not diagnose(healthy, thresholds=th).first_detections()


class Chattering(Controller):
    """Gravity plus a +-3 N m square wave on joint 1 that flips every period."""

    def update(self, q, v, q_ref, v_ref, a_ref):
        import pinocchio as pin

        self._steps += 1
        tau = pin.computeGeneralizedGravity(self._model, self._data, q).copy()
        tau[0] += 3.0 if self._steps % 2 else -3.0
        return tau


def test_a_chattering_controller_is_stopped_by_the_safety_layer(robot, fr3, reference):
    res = run(robot, Chattering(fr3, DT), reference, duration=1.0)
    trip = res.safety.first()
    assert res.stopped and trip.rule == "chattering" and trip.joint == "joint1"
    lim = SafetyLimits()
    assert trip.k == lim.chatter_periods * lim.chatter_fraction - 1  # 25 limited periods of 50
    assert len(res.t) == trip.k + 1
    # the rate limit held every sent change to 1000 N m/s x 1 ms
    sent = res.extras["tau_sent"]
    assert np.abs(np.diff(sent[:, 0])).max() <= 1.0 + 1e-9
    assert abs(trip.value) >= 3.0 / DT  # it asked for 3000-4000 N m/s
    # the robot ended the motion and is idle: a new motion starts on the same connection
    again = run(robot, ComputedTorquePD.for_robot(fr3, DT), reference, duration=0.1)
    assert not again.stopped and len(again.t) == 101


def test_with_stop_the_first_discontinuity_stops_the_run(robot, fr3, reference):
    limits = SafetyLimits(torque_rate="stop")
    res = run(robot, Chattering(fr3, DT), reference, duration=1.0, safety=limits)
    trip = res.safety.first()
    assert res.stopped and trip.rule == "torque_rate" and trip.k <= 1


def test_the_log_loads_and_its_metrics_match(faulted, fr3):
    res, log = faulted
    back = load_result(log, robot=fr3)
    for name in ("q", "v", "tau_cmd", "tau_applied", "q_ref", "fault_active", "q_meas"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name), err_msg=name)
    np.testing.assert_array_equal(back.max_error(1.0), res.max_error(1.0))
    np.testing.assert_array_equal(back.rms_error(), res.rms_error())
    assert back.fault_tolerance_time("joint4") == res.fault_tolerance_time("joint4")
    assert back.faults == res.faults
    assert back.safety.trips == res.safety.trips and back.safety.mode == "enforce"
    np.testing.assert_array_equal(back.timing.tick, res.timing.tick)
    for key in res.controller_states:
        np.testing.assert_array_equal(back.controller_states[key], res.controller_states[key])
    assert back.meta["versions"]["pylibfranka"] and back.meta["source"].startswith("franka@")
    # rebuilt from the file alone, the robot is the URDF the run used, rotors included
    alone = load_result(log)
    assert alone.robot.joint_names == fr3.joint_names
    np.testing.assert_array_equal(alone.robot.armature, fr3.armature)


def test_a_lock_is_refused_before_anything_is_sent(robot, fr3, reference):
    with pytest.raises(FaultError, match="a robot must not receive it"):
        run(
            robot,
            ComputedTorquePD.for_robot(fr3, DT),
            reference,
            duration=1.0,
            faults=[LockedJoint("joint2", schedule=Step(0.5))],
        )


def test_the_server_listens_on_loopback_only(server, healthy):
    # after a run, the UDP stream socket exists too
    proc = psutil.Process(server.process.pid)
    conns = proc.net_connections(kind="inet")
    assert conns, "the server has no socket"
    for c in conns:
        assert c.laddr.ip.startswith("127."), c


def test_the_server_leaves_no_process_behind():
    with FrankySim() as sim:
        pid = sim.process.pid
        assert psutil.pid_exists(pid)
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


def test_the_franka_example_runs_against_the_simulated_robot(tmp_path):
    """examples/franka_fault.py, headless: it starts franky-sim, runs, saves and loads the log."""
    import subprocess
    import sys
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "franka_fault.py"
    proc = subprocess.run(
        [sys.executable, str(example), "--controller", "pd", "--duration", "3"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "ComputedTorquePD + observer on franka@127." in proc.stdout
    assert "safety (enforce): no trip" in proc.stdout
    assert "loaded back, same metrics" in proc.stdout
    assert (tmp_path / "franka_fault.parquet").stat().st_size > 10_000


def test_a_real_address_needs_confirmation(tmp_path, capsys, monkeypatch):
    from ftc_pin.cli import main

    def no(*args, **kwargs):
        raise AssertionError("the robot was contacted")

    monkeypatch.setattr(FrankaRobot, "connect", no)
    log = tmp_path / "run.parquet"
    assert main(["run", "192.0.2.10", "--out", str(log)]) == 2  # TEST-NET-1: nothing sent
    err = capsys.readouterr().err
    assert "is not a loopback address: a real robot will move" in err
    assert "torque rate 1000 N m/s" in err and "--i-mean-it" in err
    assert not log.exists()


def test_the_joint_map_works_both_ways_for_any_order(fr3):
    """A model whose joints the robot numbers in another order: read and write map back."""
    order = ("joint3", "joint1", "joint2", "joint7", "joint5", "joint6", "joint4")
    backend = FrankaRobot("127.0.0.1", fr3, joint_names=order)
    robot_vec = np.arange(7.0)  # the robot's joints 1..7
    model_vec = backend._to_model(robot_vec)
    for r, name in enumerate(order):
        assert model_vec[fr3.joint_index(name)] == robot_vec[r]
    np.testing.assert_array_equal(backend._to_robot(model_vec), robot_vec)
    with pytest.raises(FaultError, match="7 different joints"):
        FrankaRobot("127.0.0.1", fr3, joint_names=order[:6] + ("joint3",))


def test_the_servers_log_file_goes_with_it_and_its_output_stays():
    sim = FrankySim()
    with sim:
        log = sim.log_path
        assert log is not None and log.is_file()
        pid = sim.process.pid
    assert not log.exists(), "a stopped server leaves its log file behind"
    assert sim.log_path is None and sim.process is None
    assert f"READY {sim.address}" in sim.output
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    sim.stop()  # idempotent
    assert f"READY {sim.address}" in sim.output


def test_a_server_that_cannot_start_leaves_no_log_file(tmp_path, monkeypatch):
    import tempfile

    from ftc_pin.backends._process import ServerProcess

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    server = ServerProcess([str(tmp_path / "no-such-program")], "127.0.0.9")
    with pytest.raises(FileNotFoundError):
        server.start()
    assert list(tmp_path.iterdir()) == [] and server.log_path is None
    server.stop()  # nothing to stop
