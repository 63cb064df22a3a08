"""A controller's own torque-rate bound (``ftc_pin.control.rate``), alone and with the observer.

The bound is libfranka's ``limitRate`` applied by the controller itself: each
joint's command moves by at most ``rate dt`` from the one sent the period
before. These tests check the clamp's mathematics, that the observer sees the
bound command (so the bound is not taken for a fault), and that against a
Franka's rules the bound prevents the torque-rate reflex that the same
command without it trips.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from ftc_pin import (
    ComputedTorquePD,
    LossOfEffectiveness,
    MinimumJerkPath,
    SafetyLimits,
    Step,
    simulate,
)
from ftc_pin.active import ObserverCompensated
from ftc_pin.control.base import Controller
from ftc_pin.control.rate import RateLimited, Slew
from ftc_pin.exceptions import GainError
from ftc_pin.studies.panda import PANDA_HOME

DT = 1e-3


class _StepUp(Controller):
    """Gravity at the measured pose, plus ``size`` N m on joint 1 from ``at`` seconds on."""

    def __init__(self, robot, dt, size=5.0, at=0.05):
        super().__init__(robot, dt)
        self.size, self.at = size, at

    def update(self, q, v, q_ref, v_ref, a_ref):
        tau = self.robot.gravity_torque(q)
        if self.time >= self.at:
            tau[0] += self.size
        self._steps += 1
        return tau


def test_the_clamp_moves_each_joint_at_most_rate_dt_from_the_held_or_the_last_command():
    s = Slew(100.0, DT, 3)  # 0.1 N m per period
    first = s(np.array([5.0, -5.0, 0.0]))
    np.testing.assert_array_equal(first, [5.0, -5.0, 0.0])  # nothing to be continuous with
    assert not s.limited.any()
    out = s(np.array([6.0, -5.05, -1.0]))
    np.testing.assert_allclose(out, [5.1, -5.05, -0.1])
    np.testing.assert_array_equal(s.limited, [True, False, True])
    s.reset()
    held = np.array([1.0, 2.0, 3.05])
    np.testing.assert_allclose(s(np.array([2.0, 2.0, 3.0]), held), [1.1, 2.0, 3.0])
    np.testing.assert_array_equal(s.limited, [True, False, False])
    # after the first call the held command is ignored: the last output counts
    np.testing.assert_allclose(s(np.array([2.0, 2.0, 3.0]), held), [1.2, 2.0, 3.0])


def test_the_first_command_of_a_run_is_bound_from_the_gravity_that_holds_the_arm(panda):
    """A Franka holds zero wire torque (its own gravity) before the loop: the first
    command may differ from g(q_0) by at most rate dt."""
    q = np.array(PANDA_HOME)
    ctrl = RateLimited(_StepUp(panda, DT, 3.0, at=0.0), 800.0)
    z = np.zeros(panda.nv)
    tau = ctrl.update(q, z, q, z, z)
    g = panda.gravity_torque(q)
    np.testing.assert_allclose(tau - g, [0.8, 0, 0, 0, 0, 0, 0], atol=1e-12)
    ctrl.reset()  # and again after a reset
    np.testing.assert_allclose(ctrl.update(q, z, q, z, z) - g, [0.8, 0, 0, 0, 0, 0, 0], atol=1e-12)
    obs = ObserverCompensated(_StepUp(panda, DT, 3.0, at=0.0), 50.0, command_rate=800.0)
    np.testing.assert_allclose(obs.update(q, z, q, z, z) - g, [0.8, 0, 0, 0, 0, 0, 0], atol=1e-9)


def test_a_bound_that_never_binds_changes_nothing(two_link):
    ref = MinimumJerkPath(np.array([[0.3, 0.5], [0.5, 0.7]]), 1.0)
    q0, v0, _ = ref.evaluate(0.0)
    kw = dict(duration=1.5, dt=DT, q0=q0, v0=v0, progress=False)
    free = simulate(two_link, ComputedTorquePD.for_robot(two_link, DT), ref, **kw)
    fast = max(np.abs(np.diff(free.tau_cmd, axis=0)).max() / DT, 1.0)
    ctrl = RateLimited(ComputedTorquePD.for_robot(two_link, DT), 10 * fast)
    bound = simulate(two_link, ctrl, ref, **kw)
    np.testing.assert_array_equal(bound.tau_cmd, free.tau_cmd)
    assert not bound.controller_states["rate_limited"].any()


def test_a_binding_bound_holds_its_rate_and_records_where_it_bound(two_link):
    """A 0.6 loss at 0.5 s: the unbounded law's command changes fast; the bound one moves at
    its rate.

    A row of the recorded states is written before its period's update, so the
    flags of command k are in row k + 1, and command k's change is
    tau_k - tau_k-1.
    """
    ref = MinimumJerkPath(np.array([[0.3, 0.5], [0.5, 0.7]]), 1.0)
    q0, v0, _ = ref.evaluate(0.0)
    kw = dict(
        duration=1.5,
        dt=DT,
        q0=q0,
        v0=v0,
        progress=False,
        faults=[LossOfEffectiveness("joint1", schedule=Step(0.5), factor=0.4)],
    )
    free = simulate(two_link, ComputedTorquePD.for_robot(two_link, DT), ref, **kw)
    rate = 0.5 * np.abs(np.diff(free.tau_cmd, axis=0)).max() / DT
    ctrl = RateLimited(ComputedTorquePD.for_robot(two_link, DT), rate)
    bound = simulate(two_link, ctrl, ref, **kw)
    step = np.abs(np.diff(bound.tau_cmd, axis=0))  # step[k - 1]: command k's change
    assert step.max() <= rate * DT * (1 + 1e-12)
    flags = bound.controller_states["rate_limited"][2:] > 0  # command k's flags, k >= 1
    assert 0 < flags.sum() < 0.2 * flags.size  # it binds, after the onset only
    assert bound.t[np.flatnonzero(flags.any(axis=1))[0] + 1] >= 0.5
    # a flagged joint moved by exactly the bound; an unflagged one by less
    np.testing.assert_allclose(step[:-1][flags], rate * DT, rtol=1e-9)
    assert (step[:-1][~flags] < rate * DT).all()
    # and the arm ends where the unbound law takes it
    np.testing.assert_allclose(bound.z[-1], free.z[-1], atol=1e-6)


def test_the_observer_is_told_the_bound_command_so_the_bound_is_no_fault(two_link):
    """Healthy arm, a bound that binds on the start transient: the residual stays near 0.

    Were the clamp outside the observer, the observer would be told the
    unbound torque and read the clamp's cut as a loss (a residual the size of
    the cut).
    """
    ref = MinimumJerkPath(np.array([[0.3, 0.5], [0.9, 1.2]]), 0.6)
    q0, v0, _ = ref.evaluate(0.0)
    kw = dict(duration=1.0, dt=DT, q0=q0, v0=v0, progress=False)
    free = simulate(two_link, ComputedTorquePD.for_robot(two_link, DT), ref, **kw)
    rate = 0.2 * np.abs(np.diff(free.tau_cmd, axis=0)).max() / DT
    ctrl = ObserverCompensated(ComputedTorquePD.for_robot(two_link, DT), 50.0, command_rate=rate)
    res = simulate(two_link, ctrl, ref, **kw)
    flags = res.controller_states["rate_limited"]
    assert flags.any()
    assert np.abs(np.diff(res.tau_cmd, axis=0)).max() <= rate * DT * (1 + 1e-12)
    # the residual explains the true mismatch, here none: numerical noise only
    cut = np.abs(np.diff(free.tau_cmd, axis=0)).max()
    assert np.abs(res.controller_states["residual"]).max() < 1e-3 * cut


def test_a_bound_prevents_the_franka_torque_rate_reflex_that_the_same_step_trips(panda):
    """A 3 N m step on joint 1: unbounded, the Franka's rules stop at the step (1160 N m/s
    after the 100 Hz filter); bound at 800 N m/s, the run goes on and reaches the step."""
    q = np.array(PANDA_HOME)
    ref = MinimumJerkPath(np.stack([q, q]), 1.0)
    kw = dict(
        duration=0.08,
        dt=DT,
        q0=q,
        v0=np.zeros(panda.nv),
        progress=False,
        safety=SafetyLimits.franka(),
        robot_gravity=True,
    )
    free = simulate(panda, _StepUp(panda, DT, 3.0), ref, **kw)
    trip = free.safety.first()
    assert free.stopped and trip is not None and trip.rule == "torque_rate"
    assert trip.joint == "panda_joint1" and abs(trip.t - 0.05) < 2.5 * DT
    ctrl = RateLimited(_StepUp(panda, DT, 3.0), 800.0)
    res = simulate(panda, ctrl, ref, **kw)
    assert not res.stopped and res.safety.first() is None
    extra = res.tau_cmd[:, 0] - np.array([panda.gravity_torque(x)[0] for x in res.q])
    assert extra[-1] == pytest.approx(3.0, abs=0.05)  # reached at 0.053 s
    assert res.controller_states["rate_limited"][:, 0].sum() == 3  # 0.8 + 0.8 + 0.8 + 0.6


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), True, "800", None])
def test_a_bad_rate_is_refused_by_name(two_link, bad):
    with pytest.raises(GainError, match="^gain rate = "):
        RateLimited(ComputedTorquePD.for_robot(two_link, DT), bad)
    with pytest.raises(GainError, match="^gain rate = "):
        Slew(bad, DT, 2)


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), False])
def test_a_bad_command_rate_is_refused_by_name(two_link, bad):
    with pytest.raises(GainError, match="^gain command_rate = "):
        ObserverCompensated(ComputedTorquePD.for_robot(two_link, DT), 50.0, command_rate=bad)


def test_an_observer_controller_is_bound_through_its_own_command_rate(two_link):
    inner = ObserverCompensated(ComputedTorquePD.for_robot(two_link, DT), 50.0)
    with pytest.raises(GainError, match="command_rate"):
        RateLimited(inner, 800.0)
    with pytest.raises(GainError, match="inner"):
        RateLimited("ctc", 800.0)


def test_the_bounds_survive_pickling_and_are_read_only(two_link):
    ctrl = RateLimited(ComputedTorquePD.for_robot(two_link, DT), 800.0)
    back = pickle.loads(pickle.dumps(ctrl))
    assert isinstance(back, RateLimited) and back.rate == 800.0
    with pytest.raises(AttributeError):
        back.rate = 10.0
    obs = ObserverCompensated(ComputedTorquePD.for_robot(two_link, DT), 50.0, command_rate=700.0)
    again = pickle.loads(pickle.dumps(obs))
    assert again.command_rate == 700.0 and again.rate_limit is None
    names = [n for n, _ in again.state_layout()]
    assert names[-2:] == ["residual", "rate_limited"]
    with pytest.raises(AttributeError):
        again.command_rate = 1.0


def test_both_observer_bounds_write_their_own_states(two_link):
    """rate_limit and command_rate together: residual, compensation, flags, in that order."""
    ctrl = ObserverCompensated(
        ComputedTorquePD.for_robot(two_link, DT), 50.0, rate_limit=30.0, command_rate=2000.0
    )
    assert [n for n, _ in ctrl.state_layout()] == ["residual", "compensation", "rate_limited"]
    n = two_link.nv
    q, z = np.array([0.3, 0.5]), np.zeros(n)
    out = np.full(3 * n, np.nan)
    seen = False
    for _ in range(40):  # a reference step: the command and the residual move
        ctrl.update(q, z, q + 0.2, z, z)
        q = q + 0.001
        ctrl.state_vector(out)
        np.testing.assert_array_equal(out[:n], ctrl.residual)
        np.testing.assert_array_equal(out[n : 2 * n], ctrl.compensation)
        np.testing.assert_array_equal(out[2 * n :], ctrl._slew.limited)
        seen |= bool(out[2 * n :].any())
    assert seen and np.abs(ctrl.residual).max() > 0
    assert "command_rate=2000" in repr(ctrl) and "rate_limit=30" in repr(ctrl)
