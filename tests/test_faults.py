"""Faults map commanded to applied torque, validate their parameters and compose."""

from __future__ import annotations

import math
import re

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
    make_fault,
    simulate,
)
from ftc_pin.faults import FAULT_KINDS, SensorBias, SensorDrift, Window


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


# --------------------------------------------------------------------------- validation
# (each check names the field and the rule: the messages are part of the interface)


def _raises(message):
    return pytest.raises(FaultError, match="^" + re.escape(message) + "$")


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Step("abc"), "Step.at = 'abc': expected a number"),
        (lambda: Step(-1), "Step.at = -1: expected a value >= 0.0"),
        (lambda: Step(math.inf), "Step.at = inf: expected a finite number"),
        (lambda: Ramp(-2.0, 1.0), "Ramp.start = -2.0: expected a value >= 0.0"),
        (lambda: Ramp(1.0, "x"), "Ramp.duration = 'x': expected a number"),
        (lambda: Ramp(1.0, -1.0), "Ramp.duration = -1.0: expected a duration > 0 s"),
        (
            lambda: Intermittent(-1.0, 1.0, 1.0),
            "Intermittent.start = -1.0: expected a value >= 0.0",
        ),
        (lambda: Intermittent(0.0, "x", 1.0), "Intermittent.on = 'x': expected a number"),
        (lambda: Intermittent(0.0, 0.0, 1.0), "Intermittent.on = 0.0: expected a duration > 0 s"),
        (lambda: Intermittent(0.0, 1.0, 0.0), "Intermittent.off = 0.0: expected a duration > 0 s"),
        (
            lambda: Intermittent(2.0, 1.0, 1.0, stop=2.0),
            "Intermittent.stop = 2.0: expected stop > start",
        ),
        (lambda: Window(-0.5), "Window.start = -0.5: expected a value >= 0.0"),
        (lambda: Window(1.0, "x"), "Window.duration = 'x': expected a number"),
        (lambda: Window(1.0, 0.0), "Window.duration = 0.0: expected a duration > 0 s"),
        (lambda: Window(1.0, math.nan), "Window.duration = nan: expected a duration > 0 s"),
        (lambda: LossOfEffectiveness(True), "joint = True: expected a joint name or index"),
        (lambda: LossOfEffectiveness(1.5), "joint = 1.5: expected a joint name or index"),
        (
            lambda: LossOfEffectiveness(0, schedule=2.0),
            "schedule = 2.0: expected a Step, Ramp or Intermittent schedule",
        ),
        (
            lambda: LossOfEffectiveness("joint2", factor=2.0),
            "loss-of-effectiveness factor = 2.0 on joint 'joint2': expected a value in (0, 1] "
            "(1 = healthy; the paper's e_i)",
        ),
        (lambda: StuckActuator(0, value="x"), "StuckActuator.value = 'x': expected a number"),
        (
            lambda: StuckActuator(0, value=math.nan),
            "StuckActuator.value = nan: expected a finite number",
        ),
        (lambda: BiasActuator(0, bias="x"), "BiasActuator.bias = 'x': expected a number"),
        (lambda: SensorBias(False), "joint = False: expected a joint name or index"),
        (
            lambda: SensorBias(0, schedule="soon"),
            "schedule = 'soon': expected a Schedule (e.g. Window)",
        ),
        (
            lambda: SensorBias(0, signal="torque"),
            "signal = 'torque': expected 'position' or 'velocity'",
        ),
        (lambda: SensorBias(0, bias="x"), "SensorBias.bias = 'x': expected a number"),
        (lambda: SensorDrift(0, rate=math.inf), "SensorDrift.rate = inf: expected a finite number"),
    ],
)
def test_bad_fault_parameters_are_named(make, message):
    with _raises(message):
        make()


def test_fault_numbers_are_stored_as_floats():
    """Ints and numpy scalars are normalised to float (what repr, hashing and the kernels see)."""
    values = [
        (Step(2), "at"),
        (Ramp(1, 3), "start"),
        (Ramp(1, 3), "duration"),
        (Intermittent(1, 2, 3, stop=10), "start"),
        (Intermittent(1, 2, 3, stop=10), "on"),
        (Intermittent(1, 2, 3, stop=10), "stop"),
        (Window(1, 2), "start"),
        (Window(1, 2), "duration"),
        (LossOfEffectiveness(0, factor=np.float32(0.5)), "factor"),
        (StuckActuator(0, value=np.int64(-2)), "value"),
        (BiasActuator(0, bias=3), "bias"),
        (SensorBias(0, bias=np.float32(0.25)), "bias"),
        (SensorDrift(0, rate=1), "rate"),
    ]
    for obj, name in values:
        assert type(getattr(obj, name)) is float, (obj, name)
    assert Step(2) == Step(2.0) and Ramp(1, 3) == Ramp(1.0, 3.0)


def test_schedule_edges():
    # a ramp is 0 at its start and full at start + duration
    r = Ramp(1.0, 2.0)
    assert (r.activation(1.0), r.activation(2.0), r.activation(3.0)) == (0.0, 0.5, 1.0)
    # intermittent: nothing before the start even where the phase would be "on", nothing from
    # the stop on, and the phase counted from the start
    s = Intermittent(start=1.0, on=1.5, off=0.5, stop=5.0)
    assert [s.activation(t) for t in (0.2, 0.6, 0.99)] == [0.0, 0.0, 0.0]
    assert [s.activation(t) for t in (1.0, 2.4, 2.6, 3.0, 4.99)] == [1.0, 1.0, 0.0, 1.0, 0.0]
    assert s.activation(5.0) == 0.0 and s.activation(5.2) == 0.0  # 5.0 would be "on"
    h = Intermittent(start=0.5, on=1.0, off=1.0)
    assert [h.activation(t) for t in (0.5, 1.4, 1.6, 2.4, 2.6)] == [1.0, 1.0, 0.0, 0.0, 1.0]
    assert h.stop == math.inf
    w = Window(1.0, 0.5)
    assert [w.activation(t) for t in (0.99, 1.0, 1.49, 1.5)] == [0.0, 1.0, 1.0, 0.0]
    assert w.end == 1.5 and w.onset == 1.0 and Window(2.0).end == math.inf


def test_partially_active_faults_blend():
    """At activation a: stuck gives (1 - a) tau + a value, bias adds a bias."""
    half = Ramp(0.0, 2.0)  # a = 0.5 at t = 1
    tau = np.array([10.0, 4.0])
    StuckActuator(0, schedule=half, value=-2.0).apply(1.0, 0, tau)
    BiasActuator(1, schedule=half, bias=3.0).apply(1.0, 1, tau)
    np.testing.assert_array_equal(tau, [0.5 * 10.0 + 0.5 * -2.0, 4.0 + 1.5])
    before = tau.copy()
    StuckActuator(0, schedule=Step(5.0), value=-2.0).apply(1.0, 0, tau)
    np.testing.assert_array_equal(tau, before)


def test_fault_activity_follows_the_schedule():
    lock = LockedJoint("joint2", schedule=Step(1.0))
    assert not lock.locks(0.5) and lock.locks(1.0) and lock.onset == 1.0
    assert not lock.active(0.5) and lock.active(1.0)
    tau = np.array([1.0, 2.0])
    lock.apply(2.0, 1, tau)  # the plant holds the joint; the torque is left alone
    np.testing.assert_array_equal(tau, [1.0, 2.0])
    for f in (LossOfEffectiveness(0, factor=0.5), StuckActuator(0), BiasActuator(0)):
        assert not f.locks(0.0) and not f.holds(0.0)


# --------------------------------------------------------------------------- make_fault


@pytest.mark.parametrize(
    "kind, value, cls, field",
    [
        ("loss_of_effectiveness", 0.4, LossOfEffectiveness, "factor"),
        ("stuck", -1.5, StuckActuator, "value"),
        ("bias", 2.5, BiasActuator, "bias"),
        ("locked", None, LockedJoint, None),
    ],
)
def test_make_fault_builds_each_kind(kind, value, cls, field):
    f = make_fault(kind, "joint2", value, 1.5)
    assert type(f) is cls and f.joint == "joint2" and f.schedule == Step(1.5)
    if field is not None:
        assert getattr(f, field) == value
    ramp = Ramp(2.0, 1.0)
    g = make_fault(kind, 1, value, schedule=ramp)
    assert g.schedule is ramp and g.joint == 1
    assert make_fault(kind, 0, value).schedule == Step(0.0)  # from the start by default
    assert kind in FAULT_KINDS


def test_make_fault_errors():
    with _raises(
        "fault kind = 'melted': expected one of loss_of_effectiveness, stuck, bias, locked"
    ):
        make_fault("melted", 0, 0.5)
    with _raises("a stuck fault needs a value: the stuck actuator's output [N m]"):
        make_fault("stuck", 0)
    assert isinstance(make_fault("locked", 0), LockedJoint)  # needs no value
