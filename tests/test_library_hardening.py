"""Bad inputs found by an adversarial pass end in a clear error of our family (naming the
argument, the value and what was expected) or work as a user expects; one test per item."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from ftc_pin import (
    AdaptiveDSMC,
    BiasActuator,
    ComputedTorquePD,
    DSMCGains,
    FaultError,
    LossOfEffectiveness,
    SafetyLimits,
    Sinusoid,
    Step,
    UrdfError,
    load_robot,
    simulate,
)
from ftc_pin.cli import main
from ftc_pin.exceptions import GainError
from ftc_pin.plant import Actuators, Sensors, engine, from_urdf
from ftc_pin.plant.engine import MAX_PLANT_STEPS, MAX_SUBSTEPS
from ftc_pin.robot.urdf_check import MAX_JOINTS, MAX_LINKS
from ftc_pin.runtime.safety import MAX_CHATTER_PERIODS, MAX_WATCHDOG_PERIODS

DT = 1e-3
TWO_LINK = Path(__file__).parents[1] / "src" / "ftc_pin" / "urdf" / "two_link.urdf"


@pytest.fixture
def ctrl(two_link):
    return ComputedTorquePD.for_robot(two_link, DT)


def _cli_fails(argv, capsys) -> str:
    """The last error line of ``ftc-pin argv``: exit 2, no traceback."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


def _chain(n: int, movable: int) -> str:
    parts = ['<robot name="chain"><link name="l0"/>']
    for i in range(1, n + 1):
        kind = "revolute" if i <= movable else "fixed"
        parts.append(
            f'<joint name="j{i}" type="{kind}"><parent link="l{i - 1}"/><child link="l{i}"/>'
            '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>'
            f'<link name="l{i}"><inertial><mass value="0.1"/>'
            '<inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>'
            "</inertial></link>"
        )
    return "".join(parts) + "</robot>"


# ------------------------------------------------------------------ D
@pytest.mark.parametrize(
    "old, new, attr",
    [
        ('<mass value="2.6"/>', '<mass value=" 2.6 "/>', "value"),
        ('<mass value="2.6"/>', '<mass value="2_6"/>', "value"),
        ('effort="500"', 'effort="500 "', "effort"),
        ('velocity="20"', 'velocity="20 "', "velocity"),
        ('iyy="0.51"', 'iyy="0.51 "', "iyy"),
        ('<origin xyz="1.0 0 0"', '<origin xyz="1.0 0 0_0"', "xyz"),
    ],
)
def test_d_urdf_number_urdfdom_cannot_read_is_refused(tmp_path, old, new, attr):
    text = TWO_LINK.read_text()
    assert old in text
    bad = tmp_path / "bad.urdf"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(UrdfError, match=rf"bad\.urdf:\d+: .*attribute {attr}=") as info:
        load_robot(bad)
    assert "urdfdom" in str(info.value)
    # what urdfdom does read (leading whitespace, a sign, an exponent) loads the right number
    ok = tmp_path / "ok.urdf"
    ok.write_text(text.replace('<mass value="2.6"/>', '<mass value=" +26e-1"/>', 1))
    robot = load_robot(ok)
    assert robot.model.inertias[1].mass == pytest.approx(2.6)


# ------------------------------------------------------------------ E
def test_e_urdf_joint_and_link_counts_are_bounded(tmp_path):
    many = tmp_path / "many_joints.urdf"
    many.write_text(_chain(MAX_JOINTS + 1, MAX_JOINTS + 1))
    with pytest.raises(UrdfError, match=rf"{MAX_JOINTS + 1} movable joints; at most {MAX_JOINTS}"):
        load_robot(many)
    deep = tmp_path / "many_links.urdf"
    deep.write_text(_chain(MAX_LINKS, 2))  # MAX_LINKS + 1 links, 2 movable joints
    with pytest.raises(UrdfError, match=rf"{MAX_LINKS + 1} links; at most {MAX_LINKS}"):
        load_robot(deep)


# ------------------------------------------------------------------ F
def test_f_substeps_are_bounded_before_the_run(two_link, ctrl, capsys, tmp_path, monkeypatch):
    with pytest.raises(GainError, match=rf"substeps = {10**9} .*at most {MAX_SUBSTEPS}"):
        simulate(two_link, ctrl, Sinusoid.paper(), duration=0.05, dt=DT, substeps=10**9)
    out = str(tmp_path / "rep")
    last = _cli_fails(
        ["reproduce", "--substeps", "1000000000", "--no-figures", "--out", out], capsys
    )
    assert f"--substeps: 1000000000: expected at most {MAX_SUBSTEPS}" in last
    # the work budget (periods x substeps), with a small budget so that a miss stays quick
    assert MAX_PLANT_STEPS == 10**8
    monkeypatch.setattr(engine, "MAX_PLANT_STEPS", 1000)
    with pytest.raises(GainError, match=r"substeps = 100 .*50 periods x 100 substeps = 5e\+03"):
        simulate(two_link, ctrl, Sinusoid.paper(), duration=0.05, dt=DT, substeps=100)
    assert main(["reproduce", "--substeps", "2", "--no-figures", "--out", out]) == 2
    assert "MAX_PLANT_STEPS" in capsys.readouterr().err
    assert not Path(out).exists()


def test_f_safety_periods_are_bounded(two_link, ctrl):
    with pytest.raises(
        GainError, match=rf"chatter_periods = {10**12} .*1\.\.{MAX_CHATTER_PERIODS}"
    ):
        SafetyLimits(chatter_periods=10**12)
    with pytest.raises(GainError, match=rf"watchdog_periods = {10**9} .*{MAX_WATCHDOG_PERIODS}"):
        SafetyLimits(watchdog_periods=10**9)
    limits = SafetyLimits(chatter_periods=MAX_CHATTER_PERIODS, watchdog_periods=None)
    simulate(two_link, ctrl, Sinusoid.paper(), duration=0.01, dt=DT, safety=limits)


# ------------------------------------------------------------------ G
@pytest.mark.parametrize("dt", [0, "x", -1e-3, float("nan"), True])
def test_g_from_urdf_checks_dt_first(two_link, dt):
    with pytest.raises(GainError, match=r"gain dt = .* control period > 0 s"):
        from_urdf(two_link, dt)


def test_g_actuators_refuse_a_non_flat_array():
    with pytest.raises(GainError, match=r"(?s)effort_limit = .*flat sequence.*shape \(2, 2\)"):
        Actuators(effort_limit=np.ones((2, 2)))
    with pytest.raises(GainError, match=r"rate_limit = .*nested"):
        Actuators(rate_limit=[[1.0, 2.0]])
    assert Actuators(effort_limit=np.array([1.0, 2.0])).effort_limit == (1.0, 2.0)


def test_g_layer_scale_without_auto_layer_is_refused(two_link):
    gains = DSMCGains.two_link_tuned()
    with pytest.raises(GainError, match=r"layer_scale = 5\.0 .*boundary_layer='auto'"):
        AdaptiveDSMC(two_link, gains, 1e-4, layer_scale=5.0)
    with pytest.raises(GainError, match=r"layer_scale = 5\.0 .*boundary_layer=0\.05"):
        AdaptiveDSMC(two_link, gains, 1e-4, layer_scale=5.0, boundary_layer=0.05)
    ctrl = AdaptiveDSMC(two_link, gains, 1e-4, layer_scale=5.0, boundary_layer="auto")
    assert ctrl.layer_scale == 5.0


def test_g_sensors_cutoff_with_measured_velocity_is_refused():
    with pytest.raises(GainError, match=r"velocity_cutoff = 50\.0 .*velocity='measured'"):
        Sensors(velocity="measured", velocity_cutoff=50.0)
    assert Sensors(velocity="finite_difference", velocity_cutoff=50.0).velocity_cutoff == 50.0


def test_g_from_urdf_rate_limit_and_rise_time_together_are_refused(two_link):
    with pytest.raises(GainError, match=r"rise_time = 0\.5 .*rate_limit=100\.0"):
        from_urdf(two_link, DT, rate_limit=100.0, rise_time=0.5)
    assert from_urdf(two_link, DT, rise_time=0.5).actuators.rate_limit == (1000.0, 1000.0)


def test_g_fault_numbers_refuse_booleans():
    with pytest.raises(FaultError, match=r"factor = True .*not a boolean"):
        LossOfEffectiveness("joint2", schedule=Step(1.0), factor=True)
    with pytest.raises(FaultError, match=r"Step\.at = True: .*not a boolean"):
        Step(True)
    with pytest.raises(FaultError, match=r"BiasActuator\.bias = np\.True_: .*not a boolean"):
        BiasActuator("joint2", Step(1.0), np.True_)


def test_g_fault_starting_after_the_run_warns(two_link, ctrl):
    late = LossOfEffectiveness("joint2", schedule=Step(100.0), factor=0.5)
    with pytest.warns(UserWarning, match=r"starts at 100 s, .*after the end.*duration = 0\.05 s"):
        simulate(two_link, ctrl, Sinusoid.paper(), duration=0.05, dt=DT, faults=[late])
    early = LossOfEffectiveness("joint2", schedule=Step(0.01), factor=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simulate(two_link, ctrl, Sinusoid.paper(), duration=0.05, dt=DT, faults=[early])


def test_g_run_refuses_a_fault_after_its_duration(capsys, tmp_path):
    argv = [
        "run",
        "franky-sim",
        "--duration",
        "1",
        "--fault",
        "loss_of_effectiveness:joint4:0.5@5",
        "--out",
        str(tmp_path / "run.parquet"),
    ]
    last = _cli_fails(argv, capsys)
    assert re.search(r"--fault: .*starts at 5 s, .*\(--duration 1 s\)", last), last
    assert not (tmp_path / "run.parquet").exists()


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--case", "2", "--host", "127.0.0.1"], r"--host only acts with --view"),
        (["--speed", "2"], r"--speed only acts with --view"),
        (["--robot", "panda", "--case", "3"], r"--case chooses the two-link arm's paper case"),
        (["--robot", "panda", "--gains", "paper"], r"--gains chooses the two-link"),
    ],
)
def test_g_animate_refuses_flags_without_effect(capsys, tmp_path, argv, match):
    last = _cli_fails(["animate", *argv, "--out", str(tmp_path / "a.html")], capsys)
    assert re.search(match, last), last
    assert not (tmp_path / "a.html").exists()
