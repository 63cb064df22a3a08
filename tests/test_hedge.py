"""Pseudo-control hedging of a command's rate bound (``ftc_pin.control.hedge``).

The hedge moves the law's reference by the motion the withheld torque would
have made: e'' = H^-1 (tau_sent - tau_asked) - 2 w e' - w^2 e. These tests
check that recursion against a hand-written one, that a bound that never binds
leaves every command unchanged bit for bit, that the offset moves the way the
withheld torque would have moved the arm, and that on the benchmark's
robot-faithful Panda it removes the elbow's speed reflex that the unhedged
bound trips after a loss of effectiveness (a slew-rate-induced oscillation).
"""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pinocchio as pin
import pytest

from ftc_pin import ComputedTorquePD, LossOfEffectiveness, MinimumJerkPath, Step, simulate
from ftc_pin._jit import python_function
from ftc_pin.active import ObserverCompensated
from ftc_pin.control.base import Controller
from ftc_pin.control.hedge import Hedge, hedge_step
from ftc_pin.control.rate import RateLimited
from ftc_pin.exceptions import GainError
from ftc_pin.robot.loading import load_robot
from ftc_pin.studies.benchmark.cases import Case
from ftc_pin.studies.benchmark.evaluate import HEALTHY_FROM, JUDGING
from ftc_pin.studies.benchmark.families import family
from ftc_pin.studies.campaign.run import run_scenario
from ftc_pin.studies.controllers import assemble
from ftc_pin.studies.panda import PANDA_HOME

DT = 1e-3


class _StepUp(Controller):
    """Gravity at the measured pose, plus ``size`` N m on joint 1 from ``at`` seconds on."""

    def __init__(self, robot, dt, size=5.0, at=0.0):
        super().__init__(robot, dt)
        self.size, self.at = size, at
        self.seen = []

    def update(self, q, v, q_ref, v_ref, a_ref):
        self.seen.append((q_ref.copy(), v_ref.copy(), a_ref.copy()))
        tau = self.robot.gravity_torque(q)
        if self.time >= self.at:
            tau[0] += self.size
        self._steps += 1
        return tau


@pytest.mark.parametrize("kernel", [hedge_step, python_function(hedge_step)])
def test_the_offset_follows_the_hedging_recursion_written_by_hand(kernel):
    rng = np.random.default_rng(3)
    n, w = 3, 12.0
    a = rng.normal(size=(n, n))
    minv = a @ a.T + n * np.eye(n)
    e, de = np.zeros(n), np.zeros(n)
    E, dE = np.zeros(n), np.zeros(n)
    qh, vh = np.empty(n), np.empty(n)
    for k in range(300):
        d = rng.normal(size=n) if k < 100 else np.zeros(n)  # a deficit, then none
        qr, vr = rng.normal(size=n), rng.normal(size=n)
        kernel(minv, d, e, de, w, DT, qr, vr, qh, vh)
        acc = minv @ d - 2 * w * dE - w * w * E
        dE = dE + DT * acc
        E = E + DT * dE
        np.testing.assert_allclose(e, E, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(de, dE, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(qh, qr + e)
        np.testing.assert_array_equal(vh, vr + de)
    # a constant deficit D settles at e = H^-1 D / w^2; once it stops, e returns to 0
    e, de = np.zeros(n), np.zeros(n)
    d = np.array([1.0, -2.0, 0.5])
    for _ in range(3000):
        kernel(minv, d, e, de, w, DT, qr, vr, qh, vh)
    np.testing.assert_allclose(e, minv @ d / w**2, rtol=1e-6)
    for _ in range(3000):
        kernel(minv, np.zeros(n), e, de, w, DT, qr, vr, qh, vh)
    assert np.abs(e).max() < 1e-9 * np.abs(minv @ d).max()


def test_a_bound_that_never_binds_leaves_every_command_as_it_was(two_link):
    ref = MinimumJerkPath(np.array([[0.3, 0.5], [0.5, 0.7]]), 1.0)
    q0, v0, _ = ref.evaluate(0.0)
    kw = dict(duration=1.5, dt=DT, q0=q0, v0=v0, progress=False)
    free = simulate(two_link, ComputedTorquePD.for_robot(two_link, DT), ref, **kw)
    fast = max(np.abs(np.diff(free.tau_cmd, axis=0)).max() / DT, 1.0)
    bound = RateLimited(ComputedTorquePD.for_robot(two_link, DT), 10 * fast, hedge=10.0)
    res = simulate(two_link, bound, ref, **kw)
    np.testing.assert_array_equal(res.tau_cmd, free.tau_cmd)
    assert not res.controller_states["hedge"].any()


def test_the_reference_gives_way_as_the_withheld_torque_would_have_moved_the_arm(panda):
    """A 3 N m step on joint 1 bound at 800 N m/s: 2.2 N m are withheld in the first period.

    The next period's reference is moved by dt^2 H^-1 (tau_sent - tau_asked) in
    position and dt H^-1 (...) in speed: the way the withheld torque would have
    pushed the arm, here backwards on joint 1. The acceleration is not hedged.
    """
    q = np.array(PANDA_HOME)
    z = np.zeros(panda.nv)
    inner = _StepUp(panda, DT, 3.0)
    ctrl = RateLimited(inner, 800.0, hedge=10.0)
    ctrl.update(q, z, q, z, z)
    withheld = np.zeros(panda.nv)
    withheld[0] = 0.8 - 3.0  # sent g + 0.8, asked g + 3
    ctrl.update(q, z, q, z, z)
    minv = pin.computeMinverse(panda.model, panda.model.createData(), q)
    q_ref, v_ref, a_ref = inner.seen[1]
    np.testing.assert_allclose(q_ref - q, DT * DT * minv @ withheld, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(v_ref, DT * minv @ withheld, rtol=1e-9, atol=1e-15)
    np.testing.assert_array_equal(a_ref, z)
    assert q_ref[0] < q[0] and v_ref[0] < 0
    np.testing.assert_array_equal(inner.seen[0][0], q)  # nothing withheld before the first


def test_the_observer_variant_hedges_its_command_bound_the_same_way(panda):
    q = np.array(PANDA_HOME)
    z = np.zeros(panda.nv)
    plain_inner, obs_inner = _StepUp(panda, DT, 3.0), _StepUp(panda, DT, 3.0)
    plain = RateLimited(plain_inner, 800.0, hedge=10.0)
    obs = ObserverCompensated(obs_inner, 50.0, command_rate=800.0, hedge=10.0)
    for _ in range(3):  # the residual is 0 until the observer has seen a command
        plain.update(q, z, q, z, z)
        obs.update(q, z, q, z, z)
    np.testing.assert_allclose(obs_inner.seen[1][0], plain_inner.seen[1][0], rtol=0, atol=1e-15)
    names = [n for n, _ in obs.state_layout()]
    assert names == ["residual", "rate_limited", "hedge"]
    out = np.full(3 * panda.nv, np.nan)
    obs.state_vector(out)
    np.testing.assert_array_equal(out[2 * panda.nv :], obs._hedge.offset)
    assert not obs.needs_minv and "hedge=10" in repr(obs)  # the law's terms: as unhedged
    # the deficit is the bound's alone: from the command after the compensation and the
    # effort clip (here 200 N m asked on joint 1, clipped to its 87 N m)
    big = ObserverCompensated(_StepUp(panda, DT, 200.0), 50.0, command_rate=800.0, hedge=10.0)
    sent = big.update(q, z, q, z, z)
    g = panda.gravity_torque(q)
    asked = g.copy()
    asked[0] = panda.effort_limit[0]
    np.testing.assert_allclose(big._hedge._deficit, sent - asked, atol=1e-12)
    assert big._hedge._deficit[0] == pytest.approx(0.8 + g[0] - panda.effort_limit[0])


def test_the_recorded_states_are_the_flags_then_the_offset_of_a_binding_run(two_link):
    """A 0.6 loss the bound cannot follow: the offset recorded is the hedge's, after the flags."""
    ref = MinimumJerkPath(np.array([[0.3, 0.5], [0.5, 0.7]]), 1.0)
    q0, v0, _ = ref.evaluate(0.0)
    kw = dict(duration=1.0, dt=DT, q0=q0, v0=v0, progress=False)
    kw["faults"] = [LossOfEffectiveness("joint1", schedule=Step(0.5), factor=0.4)]
    free = simulate(two_link, ComputedTorquePD.for_robot(two_link, DT), ref, **kw)
    rate = 0.3 * np.abs(np.diff(free.tau_cmd, axis=0)).max() / DT
    ctrl = RateLimited(ComputedTorquePD.for_robot(two_link, DT), rate, hedge=10.0)
    res = simulate(two_link, ctrl, ref, **kw)
    flags, offset = res.controller_states["rate_limited"], res.controller_states["hedge"]
    assert flags.any() and np.abs(offset).max() > 0
    # the offset moves only once the bound has bound (rows are recorded before their update)
    first_flag = np.flatnonzero(flags.any(axis=1))[0]
    assert not offset[: first_flag + 1].any() and offset[first_flag + 1 :].any()
    assert np.isfinite(offset).all() and set(np.unique(flags)) <= {0.0, 1.0}


def test_the_hedge_is_taken_at_the_measured_pose_of_a_model_with_a_continuous_joint(panda):
    """H^-1 at the measured q, not at the reference; a continuous joint through its (cos, sin)."""
    q = np.array(PANDA_HOME)
    z = np.zeros(panda.nv)
    h = Hedge(panda, 10.0, DT)
    d = np.zeros(panda.nv)
    d[1] = -2.0
    h.sent(np.zeros(panda.nv), d)
    qh, vh, _ = h.reference(q, q + 0.4, z, z)
    minv = pin.computeMinverse(panda.model, panda.model.createData(), q)
    np.testing.assert_allclose(vh, DT * minv @ d, rtol=1e-12)
    wheel = load_robot("double_pendulum")  # two continuous joints: nq = 4, nv = 2
    assert wheel.nq == 4 and wheel.nv == 2
    hw = Hedge(wheel, 10.0, DT)
    hw.sent(np.zeros(wheel.nv), np.ones(wheel.nv))
    qw = np.full(wheel.nv, 0.7)
    _, vw, _ = hw.reference(qw, qw, np.zeros(wheel.nv), np.zeros(wheel.nv))
    expect = pin.computeMinverse(wheel.model, wheel.model.createData(), wheel.configuration(qw))
    np.testing.assert_allclose(vw, DT * expect @ np.ones(wheel.nv), rtol=1e-12)


def test_the_hedge_survives_pickling_and_reset(two_link):
    ctrl = RateLimited(ComputedTorquePD.for_robot(two_link, DT), 800.0, hedge=7.5)
    back = pickle.loads(pickle.dumps(ctrl))
    assert back.hedge == 7.5 and back.rate == 800.0 and "hedge=7.5" in repr(back)
    assert [n for n, _ in back.state_layout()] == ["rate_limited", "hedge"]
    obs = ObserverCompensated(
        ComputedTorquePD.for_robot(two_link, DT), 50.0, command_rate=700.0, hedge=5.0
    )
    again = pickle.loads(pickle.dumps(obs))
    assert again.hedge == 5.0 and again.command_rate == 700.0
    with pytest.raises(AttributeError):
        again.hedge = 1.0
    q, z = np.array([0.3, 0.5]), np.zeros(2)
    for wrapper in (ctrl, obs):
        for _ in range(20):
            wrapper.update(q, z, q + 0.5, z, z)
        h = wrapper._hedge
        assert np.abs(h.offset).max() > 0 and h._de.any() and h._deficit.any()
        wrapper.reset()
        assert not (h.offset.any() or h._de.any() or h._deficit.any())
    h.offset[:] = 1.0  # a copy: the offset is not changed through it
    assert not h.offset.any()


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), True, "10", 100.5])
def test_a_bad_hedge_is_refused_by_name(two_link, bad):
    with pytest.raises(GainError, match="^gain hedge = "):
        RateLimited(ComputedTorquePD.for_robot(two_link, DT), 800.0, hedge=bad)
    with pytest.raises(GainError, match="^gain hedge = "):
        Hedge(two_link, bad, DT)


def test_the_largest_hedge_is_a_tenth_of_the_sampling_rate(two_link):
    assert RateLimited(ComputedTorquePD.for_robot(two_link, DT), 800.0, hedge=100.0).hedge == 100.0


def test_a_hedge_needs_a_bound_to_hedge(two_link):
    with pytest.raises(GainError, match="^gain hedge = .*command_rate"):
        ObserverCompensated(ComputedTorquePD.for_robot(two_link, DT), 50.0, hedge=10.0)
    with pytest.raises(GainError, match="^gain hedge = .*command_rate"):
        assemble(ComputedTorquePD.for_robot(two_link, DT), hedge=10.0)


# the per-joint DSMC tuned by the benchmark at source 1fdecff026c9 (docs/benchmark/presets.json
# of that run), and one of its test faults that it lost to the elbow's speed reflex
_DSMC_1FDECFF = {
    "omega": 2.5615167466457924,
    "rho": 0.004371186309670869,
    "beta": 0.6797722499244911,
    "K0": 0.1347661698542346,
    "layer": 4.077663324864378,
}
_ELBOW = Case("panda", "faithful", 3, 0.5, 1.75, 44, "test", 13, 2, 2020)


def test_hedging_removes_the_elbow_reflex_that_the_bound_alone_trips():
    """The bound alone: the command slews between 0 and 87 N m until joint 4 passes
    2.175 rad/s, the tracking error under 0.05 rad. Hedged: recovered, no reflex."""
    spec = family("DSMC per joint").spec(_DSMC_1FDECFF)
    assert spec.hedge == 10.0
    bare, hedged = (
        run_scenario(_ELBOW.spec(s, JUDGING, HEALTHY_FROM))
        for s in (dataclasses.replace(spec, hedge=None), spec)
    )
    assert bare["feasible"] and bare["status"] == "aborted" and bare["reflex"] == "velocity_limit"
    assert hedged["status"] == "ok" and hedged["recovered"] and hedged["reflex"] == ""
    assert hedged["worst_motion"] < 0.05
