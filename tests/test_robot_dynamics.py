"""The dynamics terms ftc_pin takes from Pinocchio satisfy the textbook identities,
and the bundled arm is the paper's equation (45)."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_pin import load_robot

P = (2.9, 0.76, 0.87, 3.04, 0.87)
G0 = 9.8


def paper_terms(q, v):
    """Equation (45) and the consistent Coriolis matrix of NOTES.md."""
    p1, p2, p3, p4, p5 = P
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    H = np.array([[p1 + p2 + 2 * p3 * c2, p2 + p3 * c2], [p2 + p3 * c2, p2]])
    C = np.array([[-p3 * v[1] * s2, -p3 * (v[0] + v[1]) * s2], [p3 * v[0] * s2, 0.0]])
    G = np.array(
        [
            p4 * G0 * np.cos(q[0]) + p5 * G0 * np.cos(q[0] + q[1]),
            p5 * G0 * np.cos(q[0] + q[1]),
        ]
    )
    return H, C, G


def test_bundled_arm_equals_paper_closed_form(two_link, rng):
    assert two_link.nv == 2
    assert two_link.gravity == pytest.approx(9.8)
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.uniform(-5.0, 5.0, 2)
        H, C, G = paper_terms(q, v)
        np.testing.assert_allclose(two_link.mass_matrix(q), H, rtol=0, atol=1e-10)
        np.testing.assert_allclose(two_link.coriolis_matrix(q, v), C, rtol=0, atol=1e-10)
        np.testing.assert_allclose(two_link.gravity_torque(q), G, rtol=0, atol=1e-10)


def test_bundled_arm_q0_is_horizontal(two_link):
    # at q = 0 the arm lies along +x: the tip is at (2, 0, 0) in the base frame
    import pinocchio as pin

    m = two_link.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, np.zeros(2))
    tip = d.oMf[m.getFrameId("tip")].translation
    np.testing.assert_allclose(tip, [2.0, 0.0, 0.0], atol=1e-12)
    # a positive q1 lifts the arm
    pin.framesForwardKinematics(m, d, np.array([0.3, 0.0]))
    assert d.oMf[m.getFrameId("tip")].translation[2] > 0.0


def _robots():
    return ["two_link", "panda"]


@pytest.fixture(params=_robots())
def robot(request, two_link, panda):
    return {"two_link": two_link, "panda": panda}[request.param]


def _random_state(robot, rng):
    lo = np.where(np.isfinite(robot.lower_position_limit), robot.lower_position_limit, -np.pi)
    hi = np.where(np.isfinite(robot.upper_position_limit), robot.upper_position_limit, np.pi)
    return rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, robot.nv)


def test_mass_matrix_symmetric_positive_definite(robot, rng):
    for _ in range(50):
        q, _ = _random_state(robot, rng)
        H = robot.mass_matrix(q)
        np.testing.assert_array_equal(H, H.T)
        assert np.linalg.eigvalsh(H).min() > 0.0


def test_hdot_minus_2c_is_skew_symmetric(robot, rng):
    h = 1e-6
    for _ in range(30):
        q, v = _random_state(robot, rng)
        Hdot = (robot.mass_matrix(q + h * v) - robot.mass_matrix(q - h * v)) / (2 * h)
        N = Hdot - 2.0 * robot.coriolis_matrix(q, v)
        scale = max(1.0, np.abs(Hdot).max())
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-7 * scale)
        # and C is not trivially zero: the test has teeth
        assert np.abs(robot.coriolis_matrix(q, v)).max() > 1e-6


def test_rnea_equals_h_a_plus_c_v_plus_g(robot, rng):
    for _ in range(50):
        q, v = _random_state(robot, rng)
        a = rng.normal(size=robot.nv)
        expected = (
            robot.mass_matrix(q) @ a + robot.coriolis_matrix(q, v) @ v + robot.gravity_torque(q)
        )
        np.testing.assert_allclose(robot.rnea(q, v, a), expected, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(
            robot.nonlinear_effects(q, v), robot.rnea(q, v, np.zeros(robot.nv)), atol=1e-10
        )


def test_aba_inverts_rnea(robot, rng):
    for _ in range(50):
        q, v = _random_state(robot, rng)
        a = rng.normal(size=robot.nv)
        tau = robot.rnea(q, v, a)
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau), a, rtol=1e-8, atol=1e-8)


def test_panda_has_seven_dofs_with_fingers_locked(panda):
    assert panda.nv == 7
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    np.testing.assert_allclose(panda.effort_limit, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(panda.velocity_limit[:4], 2.175)


def test_friction_from_urdf_dynamics(panda, two_link):
    v = np.linspace(-1.0, 1.0, 7)
    np.testing.assert_allclose(panda.friction(v), 0.003 * v)
    np.testing.assert_array_equal(two_link.friction(np.array([1.0, -2.0])), 0.0)
    assert panda.has_friction and not two_link.has_friction


def test_gravity_argument_sets_magnitude():
    r = load_robot("two_link", gravity=1.0)
    np.testing.assert_allclose(r.gravity_torque(np.zeros(2)), [3.04 + 0.87, 0.87], atol=1e-12)
    assert load_robot("two_link").gravity == pytest.approx(9.81)


def test_locked_joint_with_position():
    r = load_robot("two_link", locked_joints={"joint2": 0.5})
    assert r.nv == 1 and r.joint_names == ("joint1",)
    # gravity on joint 1 with link 2 bent by 0.5 rad
    g = 9.81
    expected = 3.04 * g * np.cos(0.1) + 0.87 * g * np.cos(0.6)
    np.testing.assert_allclose(r.gravity_torque(np.array([0.1])), [expected], atol=1e-10)


def test_continuous_joints_use_angles():
    r = load_robot("double_pendulum")
    assert r.nq == 4 and r.nv == 2
    q = np.array([0.3, -1.2])
    # the same angles on a revolute copy of the arm: gravity must not depend on
    # the representation, and a 2 pi shift changes nothing
    np.testing.assert_allclose(r.gravity_torque(q), r.gravity_torque(q + 2 * np.pi), atol=1e-12)
    assert np.linalg.eigvalsh(r.mass_matrix(q)).min() > 0


@pytest.mark.parametrize("name", ["ur5", "ur3", "ur10", "z1"])
def test_other_example_robot_data_arms_load(name, rng):
    r = load_robot(name)
    q, v = _random_state(r, rng)
    a = rng.normal(size=r.nv)
    np.testing.assert_allclose(r.forward_dynamics(q, v, r.rnea(q, v, a)), a, rtol=1e-7, atol=1e-7)
