"""The plant of ``simulate`` has the disturbance and the friction, with their signs:
H q'' = tau + tau_d - F(v) - C v - G,  F(v) = damping v + coulomb sgn(v).

Each check starts one short control period from a known state, reads the plant's
acceleration as (v(dt) - v(0)) / dt, and compares it with H^-1 of the torque the term
should add, from ``Robot.forward_dynamics`` (ABA without friction) or from the URDF's
numbers. Ignoring a term, or flipping its sign, moves that acceleration by H^-1 times the
term: far outside the tolerances, which are the integrator's O(dt) error.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ftc_pin import Controller, FunctionDisturbance, Sinusoid, load_robot, simulate

DT = 1e-4
Q0 = np.array([0.4, -1.1])  # a pose where H is far from diagonal
STILL = Sinusoid(0.0, 0.0, n=2)
INTEGRATORS = [("semi_implicit_euler", 1e-9), ("rk4", 1e-5)]  # rtol on the acceleration


class ZeroTorque(Controller):
    """Commands nothing."""

    def update(self, q, v, q_ref, v_ref, a_ref):
        return np.zeros(self.robot.nv)


class GravityCompensation(Controller):
    """Commands exactly G(q) at the measured q (held over the period)."""

    def update(self, q, v, q_ref, v_ref, a_ref):
        return self.robot.gravity_torque(q)


def one_step(robot, controller, *, q0=Q0, v0=None, integrator="rk4", steps=1, **kw):
    """The plant's acceleration over the first period: (v(dt) - v(0)) / dt."""
    v0 = np.zeros(robot.nv) if v0 is None else np.asarray(v0, dtype=float)
    res = simulate(
        robot,
        controller,
        STILL,
        duration=steps * DT,
        dt=DT,
        q0=q0,
        v0=v0,
        integrator=integrator,
        progress=False,
        **kw,
    )
    return res, (res.v[1] - res.v[0]) / DT


def urdf_with_dynamics(tmp_path, damping, friction):
    """The bundled arm with <dynamics damping=... friction=...> on both joints."""
    text = load_robot("two_link").urdf_path.read_text()
    for j, (b, f) in enumerate(zip(damping, friction), start=1):
        anchor = f'<joint name="joint{j}" type="revolute">'
        assert anchor in text
        head, tail = text.split(anchor)
        limit_end = tail.index("/>", tail.index("<limit")) + 2
        tail = (
            tail[:limit_end] + f'\n    <dynamics damping="{b}" friction="{f}"/>' + tail[limit_end:]
        )
        text = head + anchor + tail
    path = tmp_path / f"two_link_b{damping[0]}_{damping[1]}_f{friction[0]}_{friction[1]}.urdf"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def flat():
    """The bundled arm without gravity: at rest and unactuated, nothing moves."""
    return load_robot("two_link", gravity=0.0)


def test_without_any_term_the_arm_stays_at_rest(flat):
    res, a = one_step(flat, ZeroTorque(flat, DT), steps=3)
    np.testing.assert_array_equal(res.v, 0.0)
    np.testing.assert_array_equal(res.q, np.broadcast_to(Q0, res.q.shape))


# --------------------------------------------------------------------------- disturbance


@pytest.mark.parametrize("integrator, rtol", INTEGRATORS)
@pytest.mark.parametrize("d", [(1.5, -0.7), (-2.0, 0.0), (0.0, 0.3)])
def test_constant_disturbance_accelerates_by_h_inverse_d(flat, integrator, rtol, d):
    """Gravity 0, zero torque, from rest: q'' = H^-1 d (the sign of d included)."""
    d = np.array(d)
    dist = FunctionDisturbance(lambda t, q, v: d)
    _, a = one_step(flat, ZeroTorque(flat, DT), integrator=integrator, disturbance=dist)
    expected = flat.forward_dynamics(Q0, np.zeros(2), d)
    np.testing.assert_allclose(expected, np.linalg.solve(flat.mass_matrix(Q0), d), rtol=1e-12)
    np.testing.assert_allclose(a, expected, rtol=rtol, atol=1e-12)


@pytest.mark.parametrize("integrator, rtol", INTEGRATORS)
def test_disturbance_under_gravity_compensation(integrator, rtol):
    """Gravity 9.8 compensated exactly at q0: q'' = H^-1 d; without d the arm stays put."""
    robot = load_robot("two_link", gravity=9.8)
    d = np.array([-0.8, 1.2])
    dist = FunctionDisturbance(lambda t, q, v: d)
    _, a = one_step(robot, GravityCompensation(robot, DT), integrator=integrator, disturbance=dist)
    expected = robot.forward_dynamics(Q0, np.zeros(2), robot.gravity_torque(Q0) + d)
    np.testing.assert_allclose(expected, np.linalg.solve(robot.mass_matrix(Q0), d), rtol=1e-9)
    np.testing.assert_allclose(a, expected, rtol=10 * rtol)
    # compensated, no disturbance: only the O(dt) drift of G(q) along the step remains
    _, a0 = one_step(robot, GravityCompensation(robot, DT), integrator=integrator)
    assert np.abs(a0).max() < 1e-3 * np.abs(expected).max()


def test_disturbance_sees_the_plant_time_and_state(flat):
    """tau_d(t, q, v) = c for t >= T = 5 dt only. Semi-implicit Euler evaluates the plant at
    the start of each period: the arm is still until T, then q'' = H^-1 c."""
    c = np.array([0.5, -1.0])
    T = 5 * DT
    dist = FunctionDisturbance(lambda t, q, v: c if t >= T - 1e-12 else np.zeros(2))
    res, _ = one_step(
        flat, ZeroTorque(flat, DT), disturbance=dist, steps=6, integrator="semi_implicit_euler"
    )
    np.testing.assert_array_equal(res.v[:6], 0.0)
    a = (res.v[6] - res.v[5]) / DT
    np.testing.assert_allclose(a, np.linalg.solve(flat.mass_matrix(Q0), c), rtol=1e-9)
    # a velocity-dependent disturbance -k v is a damper: it takes energy out
    k = 2.0
    damper = FunctionDisturbance(lambda t, q, v: -k * v)
    v0 = np.array([1.0, -2.0])
    _, a = one_step(flat, ZeroTorque(flat, DT), v0=v0, disturbance=damper)
    _, a_free = one_step(flat, ZeroTorque(flat, DT), v0=v0)
    np.testing.assert_allclose(
        a - a_free, np.linalg.solve(flat.mass_matrix(Q0), -k * v0), rtol=1e-3
    )


# --------------------------------------------------------------------------- friction
#
# From a moving start, semi-implicit Euler gives the acceleration at (q0, v0) exactly: it is
# compared with ABA at (q0, v0). RK4 averages it over the period (O(dt) away): the friction's
# share, (plant with friction) - (same arm without), is compared with H^-1 (-F(v0)) to 1e-3.


def kinetic_energy(robot, q, v):
    return float(pin.computeKineticEnergy(robot.model, robot.model.createData(), q, v))


def friction_share(tmp_path, damping, friction, v0, integrator):
    """(q''_plant - q''_frictionless, robot): what the URDF <dynamics> adds to q''."""
    robot = load_robot(urdf_with_dynamics(tmp_path, damping, friction), gravity=0.0)
    _, a = one_step(robot, ZeroTorque(robot, DT), v0=v0, integrator=integrator)
    free = load_robot("two_link", gravity=0.0)
    if integrator == "semi_implicit_euler":
        a_free = free.forward_dynamics(Q0, v0, np.zeros(2))
    else:
        _, a_free = one_step(free, ZeroTorque(free, DT), v0=v0, integrator=integrator)
    return a - a_free, robot


TERM_RTOL = {"semi_implicit_euler": 1e-9, "rk4": 1e-3}


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
@pytest.mark.parametrize("v0", [(1.0, -2.0), (-0.5, 0.0), (0.0, 3.0)])
def test_viscous_damping_opposes_the_velocity(tmp_path, integrator, v0):
    """q''_damped - q''_free = H^-1 (-b v): sign opposite to v, magnitude b v."""
    b = np.array([0.8, 0.3])
    v0 = np.array(v0)
    share, robot = friction_share(tmp_path, b, (0.0, 0.0), v0, integrator)
    np.testing.assert_array_equal(robot.damping, b)  # the URDF was read
    H = robot.mass_matrix(Q0)
    expected = np.linalg.solve(H, -b * v0)
    np.testing.assert_allclose(
        robot.forward_dynamics(Q0, v0, -b * v0) - robot.forward_dynamics(Q0, v0, np.zeros(2)),
        expected,
        atol=1e-12,
    )
    np.testing.assert_allclose(share, expected, rtol=TERM_RTOL[integrator], atol=1e-9)
    # decelerates: the power of the friction's share of the torque, v^T H share, is -b v^2
    assert float(v0 @ H @ share) == pytest.approx(-float(b @ v0**2), rel=10 * TERM_RTOL[integrator])


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
def test_damping_dissipates_kinetic_energy_at_rate_b_v2(tmp_path, integrator):
    """Gravity 0, no torque: C does no work, so dE/dt = -sum b_i v_i^2 < 0 (to O(dt))."""
    b = np.array([0.8, 0.3])
    robot = load_robot(urdf_with_dynamics(tmp_path, b, (0.0, 0.0)), gravity=0.0)
    v0 = np.array([1.0, -2.0])
    res, _ = one_step(robot, ZeroTorque(robot, DT), v0=v0, integrator=integrator)
    e0, e1 = (kinetic_energy(robot, res.q[k], res.v[k]) for k in (0, 1))
    rate = (e1 - e0) / DT
    assert rate < 0.0
    assert rate == pytest.approx(-float(b @ v0**2), rel=1e-2)


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
@pytest.mark.parametrize("v0", [(1.0, -2.0), (3.0, -6.0), (-0.5, 0.25)])
def test_coulomb_friction_opposes_motion_whatever_the_speed(tmp_path, integrator, v0):
    """q''_friction - q''_free = H^-1 (-f sgn v): the same push at any speed, against v."""
    f = np.array([0.6, 0.4])
    v0 = np.array(v0)
    share, robot = friction_share(tmp_path, (0.0, 0.0), f, v0, integrator)
    np.testing.assert_array_equal(robot.coulomb_friction, f)
    push = np.linalg.solve(robot.mass_matrix(Q0), -f * np.sign(v0))
    np.testing.assert_allclose(share, push, rtol=TERM_RTOL[integrator], atol=1e-9)
    # it takes energy out at the rate sum f_i |v_i| (to O(dt))
    res, _ = one_step(robot, ZeroTorque(robot, DT), v0=v0, integrator=integrator)
    e0, e1 = (kinetic_energy(robot, res.q[k], res.v[k]) for k in (0, 1))
    assert (e1 - e0) / DT == pytest.approx(-float(f @ np.abs(v0)), rel=1e-2)


def test_damping_and_coulomb_add_up(tmp_path):
    b, f = np.array([0.8, 0.3]), np.array([0.6, 0.4])
    robot = load_robot(urdf_with_dynamics(tmp_path, b, f), gravity=0.0)
    v0 = np.array([1.0, -2.0])
    _, a = one_step(robot, ZeroTorque(robot, DT), v0=v0, integrator="semi_implicit_euler")
    expected = robot.forward_dynamics(Q0, v0, -b * v0 - f * np.sign(v0))
    np.testing.assert_allclose(a, expected, rtol=1e-9)


def test_friction_acts_with_gravity_and_disturbance(tmp_path):
    """All terms at once, gravity compensated at q0 (semi-implicit Euler: exact at q0, v0):
    q'' = ABA(q0, v0, G + d - b v - f sgn v)."""
    b, f = np.array([0.8, 0.3]), np.array([0.6, 0.4])
    robot = load_robot(urdf_with_dynamics(tmp_path, b, f), gravity=9.8)
    d = np.array([1.5, -0.7])
    v0 = np.array([-1.0, 0.5])
    _, a = one_step(
        robot,
        GravityCompensation(robot, DT),
        v0=v0,
        integrator="semi_implicit_euler",
        disturbance=FunctionDisturbance(lambda t, q, v: d),
    )
    G = robot.gravity_torque(Q0)
    expected = robot.forward_dynamics(Q0, v0, G + d - b * v0 - f * np.sign(v0))
    np.testing.assert_allclose(a, expected, rtol=1e-9)
