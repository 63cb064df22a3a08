"""Bad inputs to the library are clear errors of our family, named after the argument,
the value and what was expected, or they work as a user expects (issue 19, one test each)."""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import numpy as np
import pytest

import ftc_pin
from ftc_pin import (
    AdaptiveDSMC,
    ComputedTorquePD,
    ComputedTorquePID,
    FixedDSMC,
    FtcPinError,
    LossOfEffectiveness,
    MinimumJerkPath,
    Sinusoid,
    SlidingModeControl,
    Step,
    SuperTwistingSMC,
    UrdfError,
    diagnose,
    load_robot,
    simulate,
)
from ftc_pin.cli import build_parser, main
from ftc_pin.exceptions import ArgumentError, GainError
from ftc_pin.plant import Actuators, Sensors, franka_like, from_urdf, payload_at
from ftc_pin.plant.stages import CommandDelay, MeasurementDelay
from ftc_pin.plant.stages.delay import MAX_DELAY_STEPS
from ftc_pin.runtime import budget

DT = 1e-3


@pytest.fixture(scope="module")
def ctrl(two_link):
    return ComputedTorquePD.for_robot(two_link, DT)


def _ours(exc: BaseException, *words: str) -> str:
    """The message of an error of our family that names every word; it survives pickle."""
    assert isinstance(exc, FtcPinError), repr(exc)
    msg = str(exc)
    for w in words:
        assert w in msg, (w, msg)
    again = pickle.loads(pickle.dumps(exc))
    assert type(again) is type(exc) and str(again) == msg
    return msg


def _parse_fails(argv, capsys) -> str:
    """The one error line argparse prints for ``argv`` (exit 2, no traceback)."""
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


# ------------------------------------------------------------------ A. sizes
def test_simulate_refuses_a_duration_it_cannot_hold(two_link, ctrl, monkeypatch):
    with pytest.raises(ArgumentError) as info:
        simulate(two_link, ctrl, Sinusoid.paper(), duration=1e9, dt=DT)
    msg = _ours(info.value, "duration", "1000000000001 periods", "TiB", "over the limit of")
    assert info.value.name == "duration"
    # the limit is stated and applies to any run: a small one refuses a 10 s run
    monkeypatch.setattr(budget, "MAX_RECORD_BYTES", 100_000)
    with pytest.raises(ArgumentError, match=r"10001 periods x \d+ columns x 8 bytes"):
        simulate(two_link, ctrl, Sinusoid.paper(), duration=10.0, dt=DT)
    assert "MAX_RECORD_BYTES" in msg or "available" in msg


def test_simulate_refuses_a_delay_longer_than_the_run(two_link, ctrl):
    kw = {"duration": 0.01, "dt": DT}
    with pytest.raises(GainError) as info:
        simulate(two_link, ctrl, Sinusoid.paper(), actuators=Actuators(delay=1e6), **kw)
    _ours(info.value, "actuators.delay", "1000000.0", "no longer than the run, 10 periods")
    with pytest.raises(GainError) as info:
        simulate(two_link, ctrl, Sinusoid.paper(), sensors=Sensors(delay=1e6), **kw)
    _ours(info.value, "sensors.delay", "no longer than the run")
    for stage in (CommandDelay, MeasurementDelay):  # the stages hold a stated maximum
        with pytest.raises(GainError, match=rf"delay = {MAX_DELAY_STEPS + 1} .*at most"):
            stage(MAX_DELAY_STEPS + 1)
    res = simulate(two_link, ctrl, Sinusoid.paper(), actuators=Actuators(delay=0.01), **kw)
    assert res.t.size == 11  # a delay as long as the run still runs


# ---------------------------------------------------------- B. silently wrong
def test_finite_difference_velocity_refuses_a_velocity_noise():
    with pytest.raises(GainError) as info:
        Sensors(velocity="finite_difference", velocity_noise=10.0)
    _ours(info.value, "velocity_noise", "10.0", "finite_difference", "position_noise")
    Sensors(velocity="finite_difference", position_noise=1e-4)  # the noise goes there
    Sensors(velocity="measured", velocity_noise=10.0)


def test_a_rate_limit_of_zero_is_refused():
    with pytest.raises(GainError) as info:
        Actuators(rate_limit=0)
    _ours(info.value, "rate_limit", "> 0", "None for none")
    with pytest.raises(GainError, match=r"rate_limit\[1\] = 0.0"):
        Actuators(rate_limit=(1000.0, 0.0))
    assert Actuators(rate_limit=None).rate_limit is None


def test_simulate_refuses_a_controller_built_for_another_robot(two_link):
    pendulum = load_robot("double_pendulum", gravity=9.8)
    assert pendulum.joint_names == two_link.joint_names  # the joint names alone do not tell
    other = ComputedTorquePD.for_robot(pendulum, DT)
    with pytest.raises(ArgumentError) as info:
        simulate(two_link, other, Sinusoid.paper(), duration=0.01, dt=DT)
    _ours(info.value, "controller", "'two_link'", "'double_pendulum'", "nq, nv = 4, 2")
    heavy = payload_at(two_link, "link2", 1.0)  # the true arm goes in plant=, not robot=
    with pytest.raises(ArgumentError, match=r"joint 'joint2' has a mass of"):
        simulate(
            heavy, ComputedTorquePD.for_robot(two_link, DT), Sinusoid.paper(), duration=0.01, dt=DT
        )
    twice = load_robot("two_link", gravity=9.8)  # the same URDF loaded again: the same arm
    assert twice is not two_link
    res = simulate(
        two_link, ComputedTorquePD.for_robot(twice, DT), Sinusoid.paper(), duration=0.01, dt=DT
    )
    assert res.t.size == 11


# --------------------------------------------------------- C. raw tracebacks
@pytest.mark.parametrize(
    "cls",
    [
        AdaptiveDSMC,
        FixedDSMC,
        ComputedTorquePD,
        SlidingModeControl,
        ComputedTorquePID,
        SuperTwistingSMC,
    ],
)
def test_for_robot_refuses_an_unknown_keyword(two_link, cls):
    with pytest.raises(ArgumentError) as info:
        cls.for_robot(two_link, DT, bogus=1)
    msg = _ours(info.value, "bogus = 1", f"{cls.__name__}.for_robot", "omega_scale", "omega_dt")
    assert info.value.name == "bogus"
    assert "design()" not in msg


def test_a_per_joint_effort_limit_as_an_array_is_accepted(two_link, ctrl):
    act = Actuators(effort_limit=np.array([10.0, 20.0]))
    assert act.effort_limit == (10.0, 20.0)
    res = simulate(two_link, ctrl, Sinusoid.paper(), duration=0.05, dt=DT, actuators=act)
    assert np.all(np.abs(res.tau_applied) <= np.array([10.0, 20.0]) + 1e-12)
    with pytest.raises(GainError, match=r"effort_limit = 'urfd'.*'urdf'"):
        Actuators(effort_limit="urfd")


def test_from_urdf_and_diagnose_refuse_what_is_not_a_robot_or_a_result():
    with pytest.raises(ArgumentError) as info:
        from_urdf("two_link", DT)
    _ours(info.value, "robot = 'two_link'", "a Robot", "load_robot('two_link')")
    with pytest.raises(ArgumentError) as info:
        diagnose("x", 10, [1, 1])
    _ours(info.value, "result = 'x'", "SimulationResult")


def test_simulate_accepts_a_single_fault_as_a_list_of_one(two_link, ctrl):
    fault = LossOfEffectiveness("joint1", Step(0.01), 0.5)
    kw = {"duration": 0.05, "dt": DT}
    one = simulate(two_link, ctrl, Sinusoid.paper(), faults=fault, **kw)
    listed = simulate(two_link, ctrl, Sinusoid.paper(), faults=[fault], **kw)
    assert one.faults == (fault,)
    np.testing.assert_array_equal(one.tau_applied, listed.tau_applied)
    with pytest.raises(ArgumentError, match=r"faults = 3 .*a fault or a list of faults"):
        simulate(two_link, ctrl, Sinusoid.paper(), faults=3, **kw)


def test_minimum_jerk_path_refuses_ragged_waypoints():
    with pytest.raises(ftc_pin.FaultError) as info:
        MinimumJerkPath([[0, 0], [1]], 1.0)
    _ours(info.value, "waypoints = [[0, 0], [1]]", "(m >= 2, n)", "[2, 1]")


def test_payload_at_an_unwritable_path_names_the_path(two_link):
    with pytest.raises(ArgumentError) as info:
        payload_at(two_link, "link2", 1, path="/proc/nope/x.urdf")
    _ours(info.value, "path = '/proc/nope/x.urdf'", "a file ftc_pin can write")


def test_a_negative_noise_seed_is_refused_at_construction():
    for build in (lambda: Sensors(seed=-1), lambda: franka_like(seed=-1)):
        with pytest.raises(GainError) as info:
            build()
        _ours(info.value, "seed = -1", "an integer >= 0")


def test_from_urdf_refuses_a_rise_time_of_zero(two_link):
    for bad in (0, -1.0, float("nan"), "fast"):
        with pytest.raises(GainError) as info:
            from_urdf(two_link, DT, rise_time=bad)
        _ours(info.value, "rise_time", "> 0 s")


# ----------------------------------------------------------- D. unclear errors
def test_animate_refuses_a_host_it_cannot_listen_on(capsys):
    last = _parse_fails(["animate", "--view", "--host", "999.1.1.1"], capsys)
    assert re.search(r"argument --host: host = '999\.1\.1\.1' is invalid.*IPv4", last), last
    last = _parse_fails(["animate", "--view", "--host", "no-such-host.invalid"], capsys)
    assert "no-such-host.invalid" in last and "does not resolve" in last, last
    assert build_parser().parse_args(["animate", "--host", "127.0.0.1"]).host == "127.0.0.1"


def test_a_urdf_robot_without_a_name_is_a_urdf_error(tmp_path, capfd):
    text = (Path(ftc_pin.__file__).parent / "urdf" / "two_link.urdf").read_text()
    bad = tmp_path / "noname.urdf"
    bad.write_text(re.sub(r'<robot\s+name="[^"]*"', "<robot", text, count=1))
    with pytest.raises(UrdfError) as info:
        load_robot(bad)
    _ours(info.value, str(bad), "<robot>", "has no name attribute")
    assert "No name given" not in capfd.readouterr().err  # urdfdom's C++ text is not printed


# -------------------------------------------------------------------- E. friction
def test_info_accepts_kinova_as_load_robot_does(capsys):
    assert main(["info", "kinova"]) == 0
    out = capsys.readouterr().out
    assert "robot 'kinova'" in out and "6 degrees of freedom" in out


def test_tune_refuses_an_out_folder_it_cannot_write(capsys):
    last = _parse_fails(["tune", "--out", "/proc/nope"], capsys)
    assert re.search(r"tune: error: argument --out: /proc/nope: cannot write in /proc", last), last
