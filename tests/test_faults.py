"""Faults map commanded to applied torque, validate their parameters and compose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_pin import (
    AdaptiveDSMC,
    BiasActuator,
    DSMCGains,
    FaultError,
    FunctionDisturbance,
    Intermittent,
    LockedJoint,
    LossOfEffectiveness,
    MinimumJerk,
    Ramp,
    Sinusoid,
    SinusoidalVelocityDisturbance,
    Step,
    StuckActuator,
    simulate,
)


@pytest.mark.parametrize("factor", [0.0, -0.1, 1.5, float("nan"), "x"])
def test_factor_outside_0_1_is_refused(factor):
    with pytest.raises(FaultError, match=r"expected a (value|number) in \(0, 1\]"):
        LossOfEffectiveness("joint1", factor=factor)


def test_schedules():
    assert Step(10.0).activation(9.999) == 0.0 and Step(10.0).activation(10.0) == 1.0
    r = Ramp(start=2.0, duration=4.0)
    assert [r.activation(t) for t in (1.0, 2.0, 3.0, 6.0, 9.0)] == [0.0, 0.0, 0.25, 1.0, 1.0]
    s = Intermittent(start=1.0, on=0.5, off=1.5, stop=6.0)
    assert [s.activation(t) for t in (0.9, 1.0, 1.4, 1.6, 3.0, 3.49, 3.5, 6.0)] == [
        0,
        1,
        1,
        0,
        1,
        1,
        0,
        0,
    ]
    with pytest.raises(FaultError, match="Ramp.duration"):
        Ramp(1.0, 0.0)
    with pytest.raises(FaultError, match="Intermittent.on"):
        Intermittent(0.0, on=-1.0, off=1.0)
    with pytest.raises(FaultError, match="Step.at"):
        Step(float("nan"))


def test_loss_of_effectiveness_with_ramp():
    f = LossOfEffectiveness(0, schedule=Ramp(0.0, 2.0), factor=0.2)
    tau = np.array([10.0, 5.0])
    f.apply(1.0, 0, tau)
    np.testing.assert_allclose(tau, [6.0, 5.0])  # e = 1 - 0.5 * 0.8


def test_stuck_and_bias():
    tau = np.array([10.0, 5.0])
    StuckActuator(1, schedule=Step(0.0), value=-2.0).apply(0.5, 1, tau)
    BiasActuator(0, schedule=Step(0.0), bias=1.5).apply(0.5, 0, tau)
    np.testing.assert_allclose(tau, [11.5, -2.0])
    assert not StuckActuator(1, value=0.0).within_paper_guarantee
    assert LossOfEffectiveness(1, factor=0.5).within_paper_guarantee


def _run(robot, faults, duration=1.0, dt=1e-3, **kw):
    ctrl = AdaptiveDSMC(robot, DSMCGains.two_link_tuned(), dt)
    return simulate(
        robot,
        ctrl,
        Sinusoid.paper(),
        duration=duration,
        dt=dt,
        faults=faults,
        disturbance=SinusoidalVelocityDisturbance(),
        **kw,
    )


def test_factor_one_changes_nothing_bit_for_bit(two_link):
    a = _run(two_link, [])
    b = _run(two_link, [LossOfEffectiveness("joint2", schedule=Step(0.2), factor=1.0)])
    for name in ("q", "v", "tau_cmd", "tau_applied"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_faults_compose_in_order(two_link):
    res = _run(
        two_link,
        [
            LossOfEffectiveness("joint1", schedule=Step(0.5), factor=0.5),
            BiasActuator("joint1", schedule=Step(0.5), bias=1.0),
            LossOfEffectiveness("joint2", schedule=Step(0.5), factor=0.2),
            LossOfEffectiveness("joint2", schedule=Step(0.5), factor=0.5),
        ],
        duration=1.0,
    )
    k = res.t >= 0.5
    np.testing.assert_allclose(res.tau_applied[k, 0], 0.5 * res.tau_cmd[k, 0] + 1.0, rtol=1e-15)
    np.testing.assert_allclose(res.tau_applied[k, 1], 0.1 * res.tau_cmd[k, 1], rtol=1e-15)
    np.testing.assert_array_equal(res.tau_applied[~k], res.tau_cmd[~k])
    assert res.fault_active[k].all() and not res.fault_active[~k].any()
    assert res.fault_onset == 0.5 and res.faulted_joints() == (0, 1)


def test_fault_on_unknown_joint(two_link):
    with pytest.raises(FaultError, match=r"no joint 'elbow'.*joint1, joint2"):
        _run(two_link, [LossOfEffectiveness("elbow", factor=0.5)])


def test_locked_joint_is_held(two_link):
    res = _run(two_link, [LockedJoint("joint2", schedule=Step(0.3))], duration=1.0)
    k = np.searchsorted(res.t, 0.3)
    np.testing.assert_array_equal(res.v[k + 1 :, 1], 0.0)
    np.testing.assert_allclose(res.q[k + 1 :, 1], res.q[k + 1, 1])
    assert np.abs(res.v[k + 1 :, 0]).max() > 0.0  # joint 1 is not held: it still moves


def test_user_disturbance_is_checked(two_link):
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), 1e-3)
    bad = FunctionDisturbance(lambda t, q, v: np.zeros(3))
    with pytest.raises(FaultError, match=r"returned shape \(3,\).*expected \(2,\)"):
        simulate(two_link, ctrl, Sinusoid.paper(), duration=0.1, dt=1e-3, disturbance=bad)


def test_references_derivatives_are_consistent():
    for ref in (
        Sinusoid(amplitude=(0.7, 1.0), frequency=(0.5, 1.0), phase=0.3, offset=(0.1, 0)),
        MinimumJerk([0.0, 1.0], [1.0, -0.5], duration=2.0, t0=0.5),
    ):
        h = 1e-6
        for t in np.linspace(0.1, 2.4, 13):
            q0, v0, a0 = ref.evaluate(t)
            qp, vp, _ = ref.evaluate(t + h)
            qm, vm, _ = ref.evaluate(t - h)
            np.testing.assert_allclose((qp - qm) / (2 * h), v0, atol=1e-6)
            np.testing.assert_allclose((vp - vm) / (2 * h), a0, atol=1e-5)
        ts = np.linspace(0, 3, 7)
        Q, V, A = ref.sample(ts)
        np.testing.assert_allclose(Q[3], ref.evaluate(ts[3])[0])
    mj = MinimumJerk([0.0], [1.0], duration=2.0)
    assert mj.evaluate(0.0)[1][0] == 0.0 and mj.evaluate(2.0)[0][0] == pytest.approx(1.0)
    ts = np.linspace(0, 2, 20001)
    assert np.abs(mj.sample(ts)[1]).max() == pytest.approx(mj.peak_velocity()[0], rel=1e-6)
    assert Sinusoid.paper().period == pytest.approx(2.0)
    assert math.isclose(Sinusoid(1.0, (0.5, 0.25)).period, 4.0)
