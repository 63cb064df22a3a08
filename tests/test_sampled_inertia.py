"""The sampled-data inertia of light, heavily damped joints (ftc_pin.control.sampled)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_pin import AdaptiveDSMC, ComputedTorquePD, load_robot, simulate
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
    v_end = tau / d + (v - tau / d) * math.exp(-d / m * dt)  # the exact solution
    assert v_end - v == pytest.approx(a * dt, rel=1e-9)
    assert Hs[0, 0] == pytest.approx(m * x / -math.expm1(-x), rel=1e-12)
    assert Hs[0, 0] >= m and H[0, 0] == m  # larger, and H is not changed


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


def test_every_law_takes_the_same_inertia(xarm7):
    """The DSMC's H f uses the corrected H too: one period of each law, corrected or not."""
    q = np.full(xarm7.nv, 0.3)
    v = np.full(xarm7.nv, 0.1)
    ctrl = AdaptiveDSMC.for_robot(xarm7, DT, law="per_joint")
    assert ctrl._held.size == 7
    H = xarm7.mass_matrix(q)
    assert not np.array_equal(ctrl._inertia(H), H)
    pd = ComputedTorquePD.for_robot(xarm7, DT)
    a = np.zeros(xarm7.nv)
    plain = H @ (pd._kd * -v) + xarm7.nonlinear_effects(q, v) + xarm7.friction(v)
    got = pd.update(q, v, q, np.zeros(xarm7.nv), a)
    want = pd._inertia(H) @ (pd._kd * -v) + xarm7.nonlinear_effects(q, v) + xarm7.friction(v)
    assert np.allclose(got, np.clip(want, -xarm7.effort_limit, xarm7.effort_limit))
    assert not np.allclose(got, np.clip(plain, -xarm7.effort_limit, xarm7.effort_limit))
