"""for_robot on every controller and arm; new baselines; oracle; bootstrap; benchmark sets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_pin import (
    AdaptiveDSMC,
    BiasActuator,
    ComputedTorquePD,
    ComputedTorquePID,
    Controller,
    LockedJoint,
    LossOfEffectiveness,
    MinimumJerkPath,
    PIDGains,
    SlidingModeControl,
    Step,
    StuckActuator,
    SuperTwistingSMC,
    load_robot,
    simulate,
)
from ftc_pin.active import ObserverCompensated
from ftc_pin.analysis.feasibility import check_feasible, required_torque
from ftc_pin.analysis.stats import bootstrap
from ftc_pin.control.workspace import design, workspace_stats
from ftc_pin.robot.data import example_robot_data_dir
from ftc_pin.studies.benchmark.cases import cases, model_of

DT = 1e-3
KINDS = [
    ComputedTorquePD,
    ComputedTorquePID,
    SlidingModeControl,
    SuperTwistingSMC,
    lambda r, dt: AdaptiveDSMC.for_robot(r, dt, law="paper"),
    lambda r, dt: AdaptiveDSMC.for_robot(r, dt, law="per_joint"),
]
IDS = ["pd", "pid", "smc", "sta", "dsmc-paper", "dsmc-per-joint"]


def _path(robot):
    lo = np.where(np.isfinite(robot.lower_position_limit), robot.lower_position_limit, -np.pi)
    hi = np.where(np.isfinite(robot.upper_position_limit), robot.upper_position_limit, np.pi)
    mid, amp = 0.5 * (lo + hi), np.minimum(0.1 * (hi - lo), 0.3)
    return MinimumJerkPath(np.array([mid, mid + amp, mid - amp, mid]), 1.0)


def _erd(rel):
    return str(example_robot_data_dir() / "example-robot-data" / "robots" / rel)


ARMS = {
    "two_link": lambda: load_robot("two_link", gravity=9.8),
    "panda": lambda: load_robot("panda"),
    "ur5": lambda: load_robot("ur5"),
    "ur10": lambda: load_robot("ur10"),
    "kinova": lambda: load_robot(_erd("kinova_description/robots/kinova.urdf")),
}


@pytest.fixture(scope="module", params=list(ARMS))
def arm(request):
    return ARMS[request.param]()


@pytest.mark.parametrize("make", KINDS, ids=IDS)
def test_for_robot_tracks_inside_the_limits_at_1khz(arm, make):
    """Healthy tracking of a path inside the limits: |z| <= 0.01 rad and |tau| <= effort."""
    ctrl = make.for_robot(arm, DT) if isinstance(make, type) else make(arm, DT)
    ref = _path(arm)
    q0, v0, _ = ref.evaluate(0.0)
    res = simulate(arm, ctrl, ref, duration=3.0, dt=DT, q0=q0, v0=v0, progress=False)
    assert res.max_error().max() <= 0.01
    assert np.all(np.abs(res.tau_cmd) <= arm.effort_limit * (1 + 1e-12))


def test_design_respects_the_period_the_effort_and_the_latency(panda):
    d = design(panda, DT)
    st = workspace_stats(panda)
    assert np.all(d.omega * DT <= 0.1 + 1e-12)
    # an error of 0.05 rad asks at most for the effort limit: kp h e_sat <= tau_max
    assert np.all(d.omega**2 * np.asarray(st.h_max) * 0.05 <= panda.effort_limit * (1 + 1e-9))
    slow = design(panda, DT, latency=0.01)
    assert np.all(slow.omega <= 0.2 / 0.01 + 1e-12)
    np.testing.assert_allclose(d.layer, 2 * DT * np.asarray(st.minv_max) * d.robust)


def test_pid_integral_removes_a_constant_bias_that_a_pd_leaves(two_link):
    ref = MinimumJerkPath(np.array([[0.2, 0.3], [0.2, 0.3]]), 1.0)
    q0, v0, _ = ref.evaluate(0.0)
    bias = [BiasActuator("joint2", schedule=Step(0.0), bias=-30.0)]
    pd = simulate(
        two_link,
        ComputedTorquePD.for_robot(two_link, DT),
        ref,
        duration=3.0,
        dt=DT,
        q0=q0,
        v0=v0,
        faults=bias,
        progress=False,
    )
    pid = simulate(
        two_link,
        ComputedTorquePID.for_robot(two_link, DT),
        ref,
        duration=3.0,
        dt=DT,
        q0=q0,
        v0=v0,
        faults=bias,
        progress=False,
    )
    # the PD's steady error is b / (kp h) with h the joint's inertia; the PID's tends to 0
    assert pd.max_error(2.5)[1] > 10 * pid.max_error(2.5)[1]
    assert pid.max_error(2.5)[1] < 1e-4


def test_pid_anti_windup_freezes_the_integral_while_clipped(two_link):
    gains = PIDGains(kp=100.0, kd=20.0, ki=100.0)
    ctrl = ComputedTorquePID(two_link, gains, DT, clip_to_effort=True)
    far = np.array([3.0, 3.0])  # a huge error: the torque clips at once
    z = np.zeros(2)
    for _ in range(50):
        ctrl.update(z, z, far, z, z)
    out = np.empty(2)
    ctrl.state_vector(out)
    np.testing.assert_array_equal(out, 0.0)  # never integrated while pushing the clip


def test_super_twisting_is_continuous_in_s(two_link):
    ctrl = SuperTwistingSMC.for_robot(two_link, DT)
    z = np.zeros(2)
    a = ctrl.update(z + 1e-9, z, z, z, z)
    ctrl.reset()
    b = ctrl.update(z - 1e-9, z, z, z, z)
    # S = +-l 1e-9 on each side: the torques differ by H 2 k1 sqrt(l 1e-9) (w is 0 at reset),
    # where a first-order SMC would jump by 2 k whatever |S|
    H = two_link.mass_matrix(z)
    jump = 2 * np.asarray(ctrl.gains.k1) * np.sqrt(np.asarray(ctrl.gains.l) * 1e-9)
    np.testing.assert_allclose(a - b, H @ (-jump), rtol=1e-6, atol=1e-12)


def test_feasibility_oracle_against_the_torque_the_reference_needs(panda):
    ref = MinimumJerkPath(
        np.array([[0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8], [0.3, 0.0, 0.2, -1.6, 0.3, 2.0, 1.0]]), 1.0
    )
    t = np.linspace(0.0, 1.0, 11)
    need = required_torque(panda, ref, t)
    qd, vd, ad = ref.sample(t)
    np.testing.assert_allclose(need[3], panda.rnea(qd[3], vd[3], ad[3]) + panda.friction(vd[3]))
    j = 1  # the shoulder carries gravity
    peak = np.abs(need[:, j]).max()
    e_ok = min(1.0, 1.2 * peak / (0.8 * panda.effort_limit[j]))
    e_bad = 0.9 * peak / (0.8 * panda.effort_limit[j])
    name = panda.joint_names[j]
    good = check_feasible(panda, ref, [LossOfEffectiveness(name, factor=e_ok)], 1.0)
    bad = check_feasible(panda, ref, [LossOfEffectiveness(name, factor=e_bad)], 1.0)
    assert good.recoverable and not bad.recoverable and name in bad.reason
    assert not check_feasible(panda, ref, [LockedJoint(name)], 1.0).recoverable
    assert not check_feasible(panda, ref, [StuckActuator(name, value=0.0)], 1.0).recoverable


def test_bootstrap_interval_of_a_rate():
    x = np.array([1.0] * 15 + [0.0] * 5)
    est = bootstrap(x, seed=1)
    assert est.value == 0.75 and est.low < 0.75 < est.high
    # the binomial standard error is sqrt(p (1 - p) / n) = 0.097: the 95 % width is about 4 of them
    assert 0.25 < est.high - est.low < 0.5
    assert bootstrap(x, seed=1) == est
    assert math.isnan(bootstrap(np.array([])).value)


class _Zero(Controller):
    def update(self, q, v, q_ref, v_ref, a_ref):
        self._steps += 1
        return np.zeros(self._n)


def compensated_run(two_link, rate_limit=None):
    """CTC-PD + observer on the two-link arm, a 0.4 loss on joint 1 at 1 s (3 s run)."""
    ref = MinimumJerkPath(np.array([[0.3, 0.5], [0.3, 0.5]]), 1.0)
    q0, v0, _ = ref.evaluate(0.0)
    ctrl = ObserverCompensated(
        ComputedTorquePD.for_robot(two_link, DT), 50.0, rate_limit=rate_limit
    )
    res = simulate(
        two_link,
        ctrl,
        ref,
        duration=3.0,
        dt=DT,
        q0=q0,
        v0=v0,
        progress=False,
        faults=[LossOfEffectiveness("joint1", schedule=Step(1.0), factor=0.4)],
    )
    return ctrl, res


def test_observer_compensation_restores_the_nominal_torque_after_a_loss(two_link):
    """With e on a joint the compensated command settles at tau_nom / e (module doc)."""
    e = 0.4
    _, res = compensated_run(two_link)
    q0 = res.q[0]
    nominal = two_link.gravity_torque(q0)[0]  # at rest on the path, tau_nom -> G
    np.testing.assert_allclose(res.tau_cmd[-1, 0], nominal / e, rtol=1e-3)
    np.testing.assert_allclose(res.tau_applied[-1, 0], nominal, rtol=1e-3)
    assert res.max_error(2.5).max() < 1e-4


def test_benchmark_training_and_test_sets_are_disjoint():
    """Disjoint in every coordinate a tuner could overfit: path, payload, spread, factor,
    onset and noise seed (the joints overlap on purpose: the test faults every joint)."""
    for robot in ("two_link", "panda"):
        train = cases(robot, "ideal", "train")
        test = cases(robot, "ideal", "test")
        for coord in ("path", "seed"):
            assert {getattr(c, coord) for c in train}.isdisjoint(
                {getattr(c, coord) for c in test}
            ), coord
        for coord in ("factor", "onset"):
            assert {getattr(c, coord) for c in train if c.joint is not None}.isdisjoint(
                {getattr(c, coord) for c in test if c.joint is not None}
            ), coord
        assert {c.joint for c in test if c.joint is not None} == set(range(model_of(robot).nv))
