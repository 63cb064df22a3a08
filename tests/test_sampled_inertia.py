"""The sampled-data inertia of light, heavily damped joints (ftc_pin.control.sampled)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_pin import (
    AdaptiveDSMC,
    ComputedTorquePD,
    ComputedTorquePID,
    SlidingModeControl,
    SuperTwistingSMC,
    load_robot,
    simulate,
)
from ftc_pin.control.sampled import SAMPLED_FROM, held_joints, sampled_inertia
from ftc_pin.references import Sinusoid
from ftc_pin.robot.loading import example_robot_data_dir
from ftc_pin.studies.benchmark.cases import BENCH_ROBOTS, model_of

DT = 1e-3


@pytest.fixture(scope="module")
def xarm7():
    path = example_robot_data_dir() / "example-robot-data/robots/xarm_description/urdf/xarm7.urdf"
    return load_robot(str(path))


@pytest.mark.parametrize("x", [1e-6, 0.05, 1.0, 14.3])
def test_the_held_torque_changes_the_speed_by_exactly_a_dt(x):
    """One joint, m v' = tau - d v, tau held: d v + m_s a gives v(dt) - v(0) = a dt."""
    m, d, v, a = 2e-4, 2.0, 0.3, 5.0
    dt = x * m / d
    H = np.array([[m]])
    Hs = sampled_inertia(H, None, np.array([d]), np.array([0]), dt)
    tau = d * v + Hs[0, 0] * a
    dv = (tau / d - v) * -math.expm1(-d / m * dt)  # the exact solution, without cancellation
    assert dv == pytest.approx(a * dt, rel=1e-9, abs=0.0)
    assert Hs[0, 0] == pytest.approx(m * x / -math.expm1(-x), rel=1e-9, abs=0.0)
    assert Hs[0, 0] > m and H[0, 0] == m  # larger, and H is not changed
    plain = d * v + m * a  # the continuous-time torque misses by m (x / (1 - e^-x) - 1) a
    assert (plain / d - v) * -math.expm1(-x) != pytest.approx(a * dt, rel=1e-9, abs=0.0)


def test_no_joint_to_correct_gives_h_itself():
    H = np.eye(3)
    assert sampled_inertia(H, None, np.ones(3), np.zeros(0, dtype=np.intp), DT) is H


@pytest.mark.parametrize("robot", list(BENCH_ROBOTS))
def test_no_benchmark_arm_is_corrected(robot):
    """The Panda's largest x is 1e-3: the published laws are unchanged."""
    assert held_joints(model_of(robot), DT).size == 0


def test_the_xarm7s_damped_joints_are_corrected(xarm7):
    held = held_joints(xarm7, DT)
    assert 6 in held and held.size == 7  # x from 0.057 (joint 2) to 14.9 (joint 7)
    held_slow = held_joints(xarm7, 1e-5)
    assert list(held_slow) == [6]  # at 100 kHz only joint 7 relaxes by > 5 % in a period
    assert SAMPLED_FROM == 0.05


def test_a_for_robot_ctc_tracks_the_xarm7s_last_joint(xarm7):
    """Was 0.92 rad behind on joint 7 and 0.083 rad on joints 1 and 3 (issue 18, item 8)."""
    ref = Sinusoid(amplitude=0.2, frequency=0.5, offset=0.3, n=xarm7.nv)
    q0, v0, _ = ref.evaluate(0.0)
    ctrl = ComputedTorquePD.for_robot(xarm7, DT)
    res = simulate(xarm7, ctrl, ref, duration=2.0, dt=DT, q0=q0, v0=v0, substeps=10, progress=False)
    late = np.abs(res.z[-1000:]).max(axis=0)
    assert np.all(late[:6] < 0.01) and late[6] < 0.1


@pytest.mark.parametrize(
    "make",
    [
        lambda r: ComputedTorquePD.for_robot(r, DT),
        lambda r: ComputedTorquePID.for_robot(r, DT),
        lambda r: SlidingModeControl.for_robot(r, DT),
        lambda r: SuperTwistingSMC.for_robot(r, DT),
        lambda r: AdaptiveDSMC.for_robot(r, DT, law="per_joint"),
    ],
    ids=["ctc_pd", "ctc_pid", "smc", "super_twisting", "dsmc_per_joint"],
)
def test_every_model_based_law_uses_the_corrected_inertia(xarm7, make):
    """A law with its correction against the same law without: they differ by dH a."""
    q, v = np.full(xarm7.nv, 0.3), np.full(xarm7.nv, 0.1)
    q_ref, v_ref, a_ref = q + 0.01, v, np.full(xarm7.nv, 2.0)
    on, off = make(xarm7), make(xarm7)
    assert on._held.size == 7
    off._held = off._held[:0]
    got, plain = on.update(q, v, q_ref, v_ref, a_ref), off.update(q, v, q_ref, v_ref, a_ref)
    H = xarm7.mass_matrix(q)
    dH = np.diag(on._inertia(H) - H)
    assert np.all(dH > 0)
    diff = got - plain
    assert np.any(np.abs(diff) > 1e-6)
    if isinstance(on, ComputedTorquePD):  # the whole difference is dH times the PD's a
        a = a_ref + on._kd * (v_ref - v) + on._kp * (q_ref - q)
        lim = xarm7.effort_limit
        free = np.abs(plain + dH * a) < lim
        assert np.allclose(diff[free], (dH * a)[free], rtol=1e-9, atol=1e-12)
