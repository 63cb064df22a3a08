"""The plant simulator: physics checks, divergence, bad arguments, metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_pin import (
    AdaptiveDSMC,
    DivergenceError,
    DSMCGains,
    GainError,
    NonFiniteError,
    Sinusoid,
    simulate,
)


class ZeroTorque:
    """A controller that commands nothing: the plant swings freely."""

    def __init__(self, robot, dt):
        self.dt, self.n = dt, robot.nv

    def reset(self):
        pass

    def update(self, q, v, q_ref, v_ref, a_ref):
        return np.zeros(self.n)


class Exploding(ZeroTorque):
    """Commands a huge constant torque: the arm spins up until the run counts as diverged."""

    def update(self, q, v, q_ref, v_ref, a_ref):
        return np.full(self.n, 1e6)


def energy(robot, q, v):
    import pinocchio as pin

    m, d = robot.model, robot.model.createData()
    return pin.computeKineticEnergy(m, d, q, v) + pin.computePotentialEnergy(m, d, q)


@pytest.mark.parametrize("integrator, tol", [("rk4", 1e-7), ("semi_implicit_euler", 2e-2)])
def test_free_swing_conserves_energy(two_link, integrator, tol):
    dt = 1e-3
    res = simulate(
        two_link,
        ZeroTorque(two_link, dt),
        Sinusoid(0.0, 0.0, n=2),
        duration=2.0,
        dt=dt,
        q0=np.array([0.5, -0.3]),
        integrator=integrator,
    )
    e = np.array([energy(two_link, q, v) for q, v in zip(res.q, res.v)])
    assert np.ptp(e) / abs(e[0]) < tol
    # it did swing: released at rest above the horizontal, the arm falls through it
    assert res.q[:, 0].min() < 0.0 < res.q[0, 0]


def test_substeps_converge_to_the_same_trajectory(two_link):
    dt = 1e-3
    a = simulate(
        two_link,
        ZeroTorque(two_link, dt),
        Sinusoid(0.0, 0.0, n=2),
        duration=1.0,
        dt=dt,
        q0=np.array([0.5, -0.3]),
        substeps=1,
    )
    b = simulate(
        two_link,
        ZeroTorque(two_link, dt),
        Sinusoid(0.0, 0.0, n=2),
        duration=1.0,
        dt=dt,
        q0=np.array([0.5, -0.3]),
        substeps=4,
    )
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)


def test_divergence_raises_with_time_and_joint(two_link):
    dt = 1e-3
    with pytest.raises(
        DivergenceError,
        match=r"diverged at t = [\d.]+ s \(step \d+\): v of joint "
        r"'joint\d'",
    ) as exc:
        simulate(two_link, Exploding(two_link, dt), Sinusoid(0.0, 0.0, n=2), duration=5.0, dt=dt)
    assert 0.0 < exc.value.time < 5.0 and exc.value.joint in two_link.joint_names


def test_nan_initial_state_is_refused(two_link):
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), 1e-3)
    with pytest.raises(NonFiniteError, match=r"q0 is not finite at joint 'joint1'"):
        simulate(
            two_link, ctrl, Sinusoid.paper(), duration=1.0, dt=1e-3, q0=np.array([np.nan, 0.0])
        )


def test_mismatched_periods_are_refused(two_link):
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), 1e-3)
    with pytest.raises(GainError, match=r"controller's own period 0.001 s"):
        simulate(two_link, ctrl, Sinusoid.paper(), duration=1.0, dt=1e-4)
    with pytest.raises(GainError, match="whole number of control periods"):
        simulate(two_link, ctrl, Sinusoid.paper(), duration=1.00005, dt=1e-3)


def test_result_arrays_are_read_only_and_consistent(two_link):
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), 1e-3)
    res = simulate(two_link, ctrl, Sinusoid.paper(), duration=0.5, dt=1e-3)
    assert res.t.shape == (501,) and res.q.shape == (501, 2)
    assert res.controller_states["chi"].shape == (501, 2)
    assert res.controller_states["xi_hat"].shape == (501,)
    with pytest.raises(ValueError):
        res.q[0, 0] = 1.0
    np.testing.assert_array_equal(res.z, res.q - res.q_ref)


def test_metrics_on_a_known_signal(two_link):
    """Metrics against hand-computable answers on a zero-torque run with a made-up reference."""
    dt = 1e-3
    res = simulate(
        two_link,
        ZeroTorque(two_link, dt),
        Sinusoid(0.0, 0.0, n=2),
        duration=1.0,
        dt=dt,
        q0=np.zeros(2),
        v0=np.zeros(2),
    )
    # arm falls from horizontal: the error grows, so it never settles into a tight band
    assert math.isinf(res.settling_time(0, position_band=1e-3))
    # and it is inside a huge band from the start
    assert res.settling_time(0, position_band=100.0, speed_band=100.0) == 0.0
    np.testing.assert_array_equal(res.chattering_index(), 0.0)
    np.testing.assert_array_equal(res.control_energy(), 0.0)
    np.testing.assert_allclose(res.rms_error(0.0, 0.0), 0.0)
    assert res.max_error()[0] == pytest.approx(np.abs(res.q[:, 0]).max())


def test_settling_needs_min_hold(two_link):
    """Settling counts only if the final in-band stretch lasts min_hold before the end."""
    from ftc_pin.control.baselines import ComputedTorquePD, CTCGains

    dt = 1e-3
    ctrl = ComputedTorquePD(two_link, CTCGains.two_link(), dt)
    res = simulate(
        two_link, ctrl, Sinusoid(0.0, 0.0, n=2), duration=1.0, dt=dt, q0=np.array([0.1, 0.0])
    )
    t_s = res.settling_time(0, position_band=0.02, speed_band=math.inf)
    # exact model, so z'' + 2 w z' + w^2 z = 0 (w = 10 rad/s, critically damped) from
    # z(0) = 0.1, z'(0) = 0: z = 0.1 (1 + w t) exp(-w t), which reaches 0.02 when
    # (1 + x) exp(-x) = 0.2, x = w t; the zero-order hold at dt moves it by about a sample
    x = 3.0
    for _ in range(50):  # Newton on g(x) = (1 + x) exp(-x) - 0.2, g'(x) = -x exp(-x)
        x += ((1 + x) * math.exp(-x) - 0.2) / (x * math.exp(-x))
    assert abs(t_s - x / 10.0) <= 2 * dt
    assert (
        res.settling_time(0, position_band=0.02, speed_band=math.inf, min_hold=1.0 - t_s - 0.01)
        == t_s
    )
    assert math.isinf(
        res.settling_time(0, position_band=0.02, speed_band=math.inf, min_hold=1.0 - t_s + 0.01)
    )
