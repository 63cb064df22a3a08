"""The realistic plant's stages: actuators and sensors against their closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_pin import (
    AdaptiveDSMC,
    Controller,
    DSMCGains,
    GainError,
    LossOfEffectiveness,
    Sinusoid,
    Step,
    simulate,
)
from ftc_pin.faults import (
    CommandDropout,
    SensorBias,
    SensorDrift,
    SensorDropout,
    SensorFreeze,
    Window,
)
from ftc_pin.plant import Actuators, Sensors, franka_like, from_urdf
from ftc_pin.plant.actuators import ActuatorChain
from ftc_pin.plant.sensors import SensorChain


class Scripted(Controller):
    """Returns a scripted torque per step, and records what it was given."""

    def __init__(self, robot, dt, torques):
        super().__init__(robot, dt)
        self.torques = np.asarray(torques, dtype=float)
        self.seen_q: list[np.ndarray] = []
        self.seen_v: list[np.ndarray] = []

    def reset(self):
        super().reset()
        self.seen_q, self.seen_v = [], []

    def update(self, q, v, q_ref, v_ref, a_ref):
        self.seen_q.append(np.array(q))
        self.seen_v.append(np.array(v))
        k = min(self._steps, len(self.torques) - 1)
        self._steps += 1
        return self.torques[k].copy()


N, DT = 2, 1e-3


def chain(**kw):
    return ActuatorChain(Actuators(**kw), N, DT, np.array([50.0, 20.0]))


def test_saturation_clips_at_the_urdf_limits_and_flags_it():
    c = chain(effort_limit="urdf")
    out = c.step(np.array([80.0, -5.0]), None)
    np.testing.assert_array_equal(out, [50.0, -5.0])
    np.testing.assert_array_equal(c.saturated, [True, False])


def test_rate_limit_turns_a_step_into_a_ramp_of_the_stated_slope():
    c = chain(rate_limit=1000.0)  # 1 N m per 1 ms period
    c.step(np.zeros(N), None)
    outs = [c.step(np.array([10.0, 0.5]), None) for _ in range(12)]
    np.testing.assert_allclose([o[0] for o in outs[:10]], np.arange(1, 11) * 1.0)
    assert outs[-1][0] == 10.0 and all(o[1] == 0.5 for o in outs)
    assert c.rate_limited.tolist() == [False, False]


def test_first_order_lag_follows_its_exact_discretisation():
    T = 5e-3
    c = chain(time_constant=T)
    c.step(np.zeros(N), None)
    y = [c.step(np.ones(N), None)[0] for _ in range(20)]
    k = np.arange(1, 21)
    np.testing.assert_allclose(y, 1.0 - np.exp(-k * DT / T), rtol=1e-12)


def test_transport_delay_shifts_the_command_by_whole_periods():
    c = chain(delay=3e-3)
    cmds = [np.full(N, float(k)) for k in range(8)]
    outs = [c.step(u, None)[0] for u in cmds]
    assert outs == [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]


def test_delay_not_whole_periods_names_the_nearest_valid_one():
    with pytest.raises(GainError, match=r"nearest is 0.002 s"):
        ActuatorChain(Actuators(delay=2.4e-3), N, DT, np.ones(N))


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"rate_limit": -1.0}, "rate_limit"),
        ({"rate_limit": math.nan}, "rate_limit"),
        ({"time_constant": -1e-3}, "time_constant"),
        ({"delay": math.nan}, "delay"),
        ({"effort_limit": (1.0, -2.0)}, r"effort_limit\[1\]"),
    ],
)
def test_bad_actuator_values_are_refused_by_name(kw, name):
    with pytest.raises(GainError, match=name):
        Actuators(**kw)


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"position_noise": -1.0}, "position_noise"),
        ({"velocity_noise": math.nan}, "velocity_noise"),
        ({"resolution": -1e-3}, "resolution"),
        ({"velocity": "guess"}, "velocity"),
        ({"velocity_cutoff": 0.0}, "velocity_cutoff"),
        ({"delay": -1.0}, "delay"),
    ],
)
def test_bad_sensor_values_are_refused_by_name(kw, name):
    with pytest.raises(GainError, match=name):
        Sensors(**kw)


def test_ideal_stages_give_the_ideal_loop_bit_for_bit(two_link):
    dt = 1e-3
    faults = [LossOfEffectiveness("joint2", schedule=Step(0.5), factor=0.3)]

    def run(**kw):
        ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), dt)
        return simulate(two_link, ctrl, Sinusoid.paper(), duration=1.0, dt=dt, faults=faults, **kw)

    a, b = run(), run(actuators=Actuators(), sensors=Sensors())
    for name in ("q", "v", "tau_cmd", "tau_applied"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert b.q_meas is b.q and not b.saturated.any()


def test_loss_of_effectiveness_acts_after_saturation(two_link):
    """A joint with effectiveness e delivers at most e times its effort limit."""
    lim = two_link.effort_limit
    steps = 5
    ctrl = Scripted(two_link, DT, np.tile(10 * lim, (steps + 1, 1)))
    res = simulate(
        two_link,
        ctrl,
        Sinusoid.paper(),
        duration=steps * DT,
        dt=DT,
        faults=[LossOfEffectiveness("joint2", factor=0.25)],
        actuators=Actuators(effort_limit="urdf"),
    )
    np.testing.assert_allclose(res.tau_applied[:, 1], 0.25 * lim[1])
    np.testing.assert_allclose(res.tau_applied[:, 0], lim[0])
    assert res.saturated.all()


def test_command_dropout_holds_the_last_command_then_recovers(two_link):
    torques = np.arange(10.0)[:, None] * np.ones((1, 2))
    ctrl = Scripted(two_link, DT, torques)
    res = simulate(
        two_link,
        ctrl,
        Sinusoid.paper(),
        duration=9 * DT,
        dt=DT,
        faults=[CommandDropout("joint1", schedule=Window(3 * DT, 4 * DT))],
    )
    # joint1 holds the command of step 2 over steps 3-6, then follows again
    np.testing.assert_array_equal(res.tau_applied[:, 0], [0, 1, 2, 2, 2, 2, 2, 7, 8, 9])
    np.testing.assert_array_equal(res.tau_applied[:, 1], np.arange(10.0))
    assert res.fault_active[3:7, 0].all() and not res.fault_active[7:, 0].any()


def test_position_noise_has_the_stated_deviation_and_a_seeded_stream():
    s = Sensors(position_noise=1e-3, seed=7)
    q, v = np.zeros(N), np.zeros(N)
    a = SensorChain(s, (), N, DT)
    b = SensorChain(s, (), N, DT)
    xs = np.array([a.measure(0.0, q, v)[0] for _ in range(4000)])
    ys = np.array([b.measure(0.0, q, v)[0] for _ in range(4000)])
    np.testing.assert_array_equal(xs, ys)
    # the sample deviation of 4000 normal draws is within 5 % of sigma (> 4 sigma margin)
    np.testing.assert_allclose(xs.std(axis=0), 1e-3, rtol=0.05)
    assert abs(xs.mean()) < 1e-4


def test_quantisation_reports_the_nearest_multiple_of_the_resolution():
    res = 2 * np.pi / 2**12
    c = SensorChain(Sensors(resolution=res), (), N, DT)
    q = np.array([0.1234567, -1.0])
    qm, _ = c.measure(0.0, q, np.zeros(N))
    np.testing.assert_allclose(qm, np.round(q / res) * res, rtol=0, atol=1e-15)
    assert np.all(np.abs(qm - q) <= res / 2 + 1e-15)


def test_finite_difference_velocity_of_a_ramp_and_its_filter_response():
    w = np.array([0.5, -2.0])
    raw = SensorChain(Sensors(velocity="finite_difference"), (), N, DT)
    fc = 50.0
    filt = SensorChain(Sensors(velocity="finite_difference", velocity_cutoff=fc), (), N, DT)
    v_raw, v_filt = [], []
    for k in range(40):
        q = w * k * DT
        v_raw.append(raw.measure(k * DT, q, np.zeros(N))[1])
        v_filt.append(filt.measure(k * DT, q, np.zeros(N))[1])
    np.testing.assert_allclose(v_raw[1:], np.tile(w, (39, 1)), rtol=1e-9)
    # a first-order filter from 0 towards w: w (1 - (1 - alpha)^k)
    alpha = -np.expm1(-2 * np.pi * fc * DT)
    k = np.arange(40)[:, None]
    np.testing.assert_allclose(v_filt, w * (1 - (1 - alpha) ** k), rtol=1e-9, atol=1e-12)


def test_sensor_faults_bias_drift_freeze_dropout():
    faults = [
        (SensorBias("joint1", schedule=Window(0.002, 0.003), bias=0.1), 0),
        (SensorDrift("joint2", schedule=Step(0.002), rate=2.0), 1),
    ]
    c = SensorChain(Sensors(), faults, N, DT)
    out = [c.measure(k * DT, np.full(N, k * 1.0), np.zeros(N))[0] for k in range(7)]
    np.testing.assert_allclose([o[0] for o in out], [0, 1, 2.1, 3.1, 4.1, 5, 6])
    np.testing.assert_allclose([o[1] for o in out], [0, 1, 2, 3.002, 4.004, 5.006, 6.008])
    faults = [
        (SensorFreeze("joint1", schedule=Window(0.002, 0.002)), 0),
        (SensorDropout("joint2", schedule=Window(0.003, 0.002)), 1),
    ]
    c = SensorChain(Sensors(), faults, N, DT)
    out = [c.measure(k * DT, np.full(N, k * 1.0), np.full(N, -k * 1.0)) for k in range(7)]
    np.testing.assert_allclose([o[0][0] for o in out], [0, 1, 1, 1, 4, 5, 6])
    np.testing.assert_allclose([o[0][1] for o in out], [0, 1, 2, 2, 2, 5, 6])
    np.testing.assert_allclose([o[1][1] for o in out], [0, -1, -2, -2, -2, -5, -6])
    np.testing.assert_allclose([o[1][0] for o in out], [0, -1, -2, -3, -4, -5, -6])


def test_sensor_delay_and_metrics_on_the_true_state(two_link):
    steps = 20
    ctrl = Scripted(two_link, DT, np.zeros((steps + 1, 2)))
    v0 = np.array([1.0, -1.0])
    res = simulate(
        two_link,
        ctrl,
        Sinusoid.paper(),
        duration=steps * DT,
        dt=DT,
        v0=v0,
        sensors=Sensors(delay=2 * DT),
        faults=[SensorBias("joint1", bias=0.5)],
    )
    # the controller saw the (biased) measurement of two periods earlier
    np.testing.assert_allclose(ctrl.seen_q[5], res.q[3] + [0.5, 0.0])
    np.testing.assert_array_equal(res.q_meas[5], ctrl.seen_q[5])
    # metrics use the true state: the bias does not enter z
    np.testing.assert_array_equal(res.z, res.q - res.q_ref)
    assert not np.allclose(res.q_meas, res.q)


def test_presets_state_their_sources_and_build_from_a_urdf(panda):
    fr = franka_like()
    assert fr.dt == 1e-3 and fr.actuators.rate_limit == 1000.0
    assert any("kMaxTorqueRate" in s for s in fr.sources)
    assert any("assumed" in s for s in fr.sources)
    p = from_urdf(panda, 1e-3)
    np.testing.assert_allclose(p.actuators.rate_limit, panda.effort_limit / 1e-2)
    assert p.actuators.delay == 1e-3


def test_plant_with_other_joints_is_refused(two_link, panda):
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), DT)
    with pytest.raises(Exception, match=r"same joints in the same order: only in the model"):
        simulate(two_link, ctrl, Sinusoid.paper(), duration=0.01, dt=DT, plant=panda)


def test_a_start_outside_the_limits_warns_and_the_excursion_is_reported(panda):
    ctrl = AdaptiveDSMC(panda, DSMCGains.panda_1khz(), DT, law="per_joint")
    ref = Sinusoid(amplitude=0.0, frequency=1.0, n=7)
    with pytest.warns(UserWarning, match=r"panda_joint4.*does not enforce joint position limits"):
        res = simulate(panda, ctrl, ref, duration=0.005, dt=DT)
    viol = res.limit_violation()
    assert viol[3] >= 0.0698 - 1e-12 and np.all(np.delete(viol, 3) == 0.0)


def test_divergence_by_the_norm_alone_is_reported_not_an_index_error(two_link):
    """Every entry under the limit, the norm over it: still a DivergenceError naming a joint."""
    from ftc_pin import DivergenceError

    big = np.full((3, 2), 0.8e12)  # |tau_i| < 1e12 for each i, ||tau|| > 1e12
    ctrl = Scripted(two_link, DT, big)
    with pytest.raises(DivergenceError, match=r"\|\|tau_cmd\|\| = 1.13e\+12 >= 1e\+12"):
        simulate(two_link, ctrl, Sinusoid.paper(), duration=2 * DT, dt=DT)


@pytest.mark.parametrize(
    "kw", [{"time_constant": 1e-3}, {"rate_limit": 1000.0}, {"delay": 2e-3}, {}]
)
def test_a_loss_after_the_drive_scales_its_output_exactly_and_leaves_its_state_alone(two_link, kw):
    """e = 0.5 after a lag, a rate limit or a delay delivers exactly half the drive's output."""
    steps = 60
    cmd = np.tile([10.0, 4.0], (steps + 1, 1))
    faults = [LossOfEffectiveness("joint1", schedule=Step(0.0), factor=0.5)]

    def run(fs):
        ctrl = Scripted(two_link, DT, cmd)
        return simulate(
            two_link,
            ctrl,
            Sinusoid.paper(),
            duration=steps * DT,
            dt=DT,
            faults=fs,
            actuators=Actuators(**kw),
        )

    healthy, faulted = run(()), run(faults)
    np.testing.assert_array_equal(faulted.tau_applied[:, 0], 0.5 * healthy.tau_applied[:, 0])
    np.testing.assert_array_equal(faulted.tau_applied[:, 1], healthy.tau_applied[:, 1])
