"""The safety layer against the rules it implements: libfranka's limitRate, the URDF's limits."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_pin import GainError, load_robot
from ftc_pin.runtime.audit import audit
from ftc_pin.runtime.safety import KMAX_TORQUE_RATE, SafetyLayer, SafetyLimits

DT = 1e-3


@pytest.fixture(scope="module")
def arm():
    return load_robot("panda")


def _online(layer: SafetyLayer, t, q, v, tau):
    out = []
    for k in range(len(t)):
        layer.check_state(k, t[k], q[k], v[k])
        out.append(layer.filter(k, t[k], tau[k]))
        if layer.trip is not None:
            break
    return np.array(out)


def test_the_rate_limit_is_libfrankas_limitrate(arm, rng):
    layer = SafetyLayer(
        arm,
        DT,
        SafetyLimits(
            chatter_periods=10**6, position_margin=None, velocity_fraction=None, torque="off"
        ),
    )
    layer.reset(np.zeros(7))
    cmd = np.cumsum(rng.normal(0, 0.8, (400, 7)), axis=0)
    last = np.zeros(7)
    for k, c in enumerate(cmd):
        out = layer.filter(k, k * DT, c)
        # libfranka: last + clamp((c - last) / kDeltaT, -max, max) * kDeltaT
        expect = last + np.clip((c - last) / DT, -KMAX_TORQUE_RATE, KMAX_TORQUE_RATE) * DT
        np.testing.assert_allclose(out, expect, rtol=0, atol=1e-12)
        last = out
    assert layer.trip is None


def test_chattering_trips_when_half_the_window_is_limited(arm):
    n = 20
    lim = SafetyLimits(chatter_periods=n, chatter_fraction=0.5)
    tau = np.zeros((100, 7))
    tau[:, 0] = np.where(np.arange(100) % 2, 3.0, -3.0)
    q = np.tile(np.array([0, 0, 0, -1.5, 0, 1.5, 0.7]), (100, 1))
    v = np.zeros((100, 7))
    t = np.arange(100) * DT
    layer = SafetyLayer(arm, DT, lim)
    layer.reset(np.zeros(7))
    _online(layer, t, q, v, tau)
    # from 0, +-3 N m asks 3-4 N m a period: every period is limited, the 10th trips
    assert layer.trip.rule == "chattering" and layer.trip.joint == "panda_joint1"
    assert layer.trip.k == n // 2 - 1
    # one limited period short of it, then a command the limit lets through: no trip
    layer.reset(np.zeros(7))
    sent = _online(layer, t[: n // 2 - 1], q, v, tau)
    for k in range(n // 2 - 1, 100):
        layer.check_state(k, t[k], q[k], v[k])
        layer.filter(k, t[k], sent[-1])
    assert layer.trip is None and not layer.trips


def test_record_mode_audit_equals_the_online_layer(arm, rng):
    """A run the layer does not change: the trips of audit() are those recorded period by period."""
    N = 600
    t = np.arange(N) * DT
    q = np.tile(np.array([0, 0, 0, -1.5, 0, 1.5, 0.7]), (N, 1)) + np.cumsum(
        rng.normal(0, 0.01, (N, 7)), axis=0
    )
    v = rng.normal(0, 1.0, (N, 7))
    v[400, 4] = 3.0 * arm.velocity_limit[4]
    tau = np.cumsum(rng.normal(0, 0.3, (N, 7)), axis=0)
    tau[300:360:2, 2] += 5.0  # a burst of discontinuities
    tau[500, 5] = 40.0  # past the 12 N m effort limit
    t[450:] += 7 * DT  # seven periods missed
    for rate in ("limit", "stop"):
        for torque in ("clip", "stop"):
            lim = SafetyLimits(mode="record", torque_rate=rate, torque=torque, chatter_periods=25)
            layer = SafetyLayer(arm, DT, lim)
            layer.reset(tau[0])
            for k in range(N):
                layer.check_state(k, t[k], q[k], v[k])
                np.testing.assert_array_equal(layer.filter(k, t[k], tau[k]), tau[k])
            online = layer.report(N, False)
            auditor = SafetyLayer(arm, DT, lim)
            auditor.reset(tau[0])
            offline = audit(auditor, t, q, v, tau)
            assert online.trips == offline.trips, (rate, torque)
            np.testing.assert_array_equal(online.rate_limited, offline.rate_limited)
            np.testing.assert_array_equal(online.clipped, offline.clipped)
            rules = {trip.rule for trip in offline.trips}
            assert {"watchdog", "velocity_limit"} <= rules
            assert ("torque_range" in rules) == (torque == "stop")
            assert ("torque_rate" in rules) == (rate == "stop")
            assert ("chattering" in rules) == (rate == "limit")


def test_position_and_velocity_limits_name_the_joint(arm):
    lim = SafetyLimits(position_margin=0.05)
    layer = SafetyLayer(arm, DT, lim)
    q = np.array([0, 0, 0, -1.5, 0, 1.5, 0.7])
    q_bad = q.copy()
    q_bad[3] = arm.upper_position_limit[3] - 0.04  # inside the URDF, inside the margin
    assert layer.check_state(0, 0.0, q, np.zeros(7))
    assert not layer.check_state(1, DT, q_bad, np.zeros(7))
    assert layer.trip.rule == "position_limit" and layer.trip.joint == "panda_joint4"
    assert layer.trip.limit == pytest.approx(arm.upper_position_limit[3] - 0.05)
    layer.reset()
    v = np.zeros(7)
    v[6] = -1.01 * arm.velocity_limit[6]
    assert not layer.check_state(0, 0.0, q, v)
    assert layer.trip.rule == "velocity_limit" and layer.trip.joint == "panda_joint7"


def test_the_watchdog_counts_missed_periods(arm):
    layer = SafetyLayer(arm, DT, SafetyLimits(watchdog_periods=5))
    q = np.array([0, 0, 0, -1.5, 0, 1.5, 0.7])
    assert layer.check_state(0, 0.0, q, np.zeros(7))
    assert layer.check_state(1, 5 * DT, q, np.zeros(7))  # 5 periods: allowed
    assert not layer.check_state(2, 11 * DT, q, np.zeros(7))
    assert layer.trip.rule == "watchdog" and layer.trip.value == pytest.approx(6.0)


def test_a_non_finite_command_never_leaves(arm):
    layer = SafetyLayer(arm, DT)
    layer.reset(np.ones(7))
    bad = np.ones(7)
    bad[2] = np.nan
    out = layer.filter(0, 0.0, bad)
    np.testing.assert_array_equal(out, np.ones(7))
    assert layer.trip.rule == "non_finite" and layer.trip.joint == "panda_joint3"


def test_torques_are_clipped_to_the_urdf_limits(arm):
    layer = SafetyLayer(arm, DT, SafetyLimits(torque_rate="off"))
    out = layer.filter(0, 0.0, np.array([100.0, -100, 0, 0, 20, -20, 0]))
    np.testing.assert_array_equal(out, [87, -87, 0, 0, 12, -12, 0])
    assert layer.trip is None


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_torque_rate": "abc"},
        {"chatter_fraction": True},
        {"position_margin": True},
        {"stop_on_fault": "no"},
        {"mode": "maybe"},
        {"torque_rate": "sometimes"},
        {"max_torque_rate": -1.0},
        {"chatter_periods": 0},
        {"watchdog_periods": 1.5},
        {"position_margin": float("nan")},
    ],
)
def test_bad_limits_are_refused_by_name(kwargs):
    with pytest.raises(GainError, match=f"SafetyLimits.{next(iter(kwargs))}"):
        SafetyLimits(**kwargs)


def test_a_rate_per_joint_must_have_one_per_joint_and_the_period_be_positive(arm):
    with pytest.raises(GainError, match="one rate or 7, one per joint"):
        SafetyLayer(arm, DT, SafetyLimits(max_torque_rate=(1000.0,) * 6))
    with pytest.raises(GainError, match="dt"):
        SafetyLayer(arm, 0.0)


def test_audit_names_the_same_chattering_period_as_the_online_layer(arm):
    n = 30
    tau = np.zeros((120, 7))
    tau[:, 3] = np.where(np.arange(120) % 3 == 0, 4.0, -4.0)  # limited 2 periods in 3
    tau[:40, 3] = 0.0
    q = np.tile(np.array([0, 0, 0, -1.5, 0, 1.5, 0.7]), (120, 1))
    t = np.arange(120) * DT
    lim = SafetyLimits(mode="record", chatter_periods=n, chatter_fraction=0.5)
    online = SafetyLayer(arm, DT, lim)
    for k in range(120):
        online.filter(k, t[k], tau[k])
    offline = audit(SafetyLayer(arm, DT, lim), t, q, np.zeros_like(q), tau)
    assert online.report(120, False).trips == offline.trips
    trip = offline.first()
    # the wave starts at 40; the 15th limited period of the window trips
    limited = np.flatnonzero(np.abs(np.diff(tau[:, 3])) > 1.0) + 1
    assert trip.rule == "chattering" and trip.k == limited[14]
