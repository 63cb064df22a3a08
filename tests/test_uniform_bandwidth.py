"""The uniform-bandwidth design and the rate-limited compensation.

Why per-joint bandwidths fail under a fault on coupled joints, and the two
parts that the benchmark's families use against the Panda's reflexes.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from ftc_pin import (
    ComputedTorquePD,
    LossOfEffectiveness,
    MinimumJerkPath,
    Step,
    simulate,
)
from ftc_pin.active import ObserverCompensated
from ftc_pin.control.workspace import design
from ftc_pin.exceptions import GainError
from ftc_pin.studies.panda import PANDA_HOME

from .test_for_robot_and_baselines import compensated_run

DT = 1e-3
LATENCY = 4.6e-3  # the faithful Panda's loop latency (benchmark cases)


def _state_matrix(panda, omega, joint, e, zeta=1.0):
    """[[0, I], [-M Kp, -M Kd]] with M = H^-1 E H: the computed-torque error dynamics
    z'' + M (Kd z' + Kp z) = forcing under a loss e on ``joint``, H held at home."""
    n = panda.nv
    H = panda.mass_matrix(PANDA_HOME)
    E = np.eye(n)
    E[joint, joint] = e
    M = np.linalg.solve(H, E @ H)
    Kp, Kd = np.diag(omega**2), np.diag(2 * zeta * omega)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-M @ Kp, -M @ Kd]])


def _growth(A):
    return float(np.linalg.eigvals(A).real.max())


def test_uniform_design_gives_every_joint_the_smallest_bandwidth(panda):
    per = design(panda, DT, latency=LATENCY)
    uni = design(panda, DT, latency=LATENCY, bandwidth="uniform")
    assert np.ptp(per.omega) > 10.0  # the Panda's joints differ
    np.testing.assert_array_equal(uni.omega, np.full(panda.nv, per.omega.min()))
    np.testing.assert_array_equal(uni.layer, per.layer)  # only the bandwidth changes


@pytest.mark.parametrize(("joint", "e"), [(2, 0.2), (2, 0.5), (2, 0.75), (3, 0.2)])
def test_per_joint_bandwidths_are_unstable_under_a_loss_on_coupled_joints(panda, joint, e):
    """At the Panda's home pose joints 1 and 3 are almost coaxial: with per-joint
    bandwidths the error dynamics have an eigenvalue in the right half-plane (losses on
    joint 3 up to e = 0.78, on joint 4 up to 0.32); with the uniform one they decouple
    into s^2 + 2 zeta omega e_i s + omega^2 e_i, stable, with the roots of each."""
    per = design(panda, DT, latency=LATENCY).omega
    uni = design(panda, DT, latency=LATENCY, bandwidth="uniform").omega
    assert _growth(_state_matrix(panda, per, joint, e)) > 0
    lam = np.linalg.eigvals(_state_matrix(panda, uni, joint, e))
    w = uni[0]
    gains = np.ones(panda.nv)
    gains[joint] = e
    expect = np.concatenate([np.roots([1.0, 2 * w * g, w**2 * g]) for g in gains])
    np.testing.assert_allclose(np.sort_complex(lam), np.sort_complex(expect), rtol=1e-6)
    assert lam.real.max() < 0


def test_healthy_and_mild_losses_are_stable_with_per_joint_bandwidths_too(panda):
    per = design(panda, DT, latency=LATENCY).omega
    assert _growth(_state_matrix(panda, per, 2, 1.0)) < 0
    assert _growth(_state_matrix(panda, per, 2, 0.85)) < 0
    assert _growth(_state_matrix(panda, per, 3, 0.5)) < 0


def test_uniform_bandwidth_keeps_a_computed_torque_loop_stable_after_the_loss(panda):
    """The same fault in closed loop (no compensation): the per-joint design runs away on
    joints 1 and 3 (tens of rad), the uniform one keeps a bounded error."""
    lo = np.asarray(PANDA_HOME)
    ref = MinimumJerkPath(np.array([lo, lo + 0.2, lo]), 1.5)
    q0, v0, _ = ref.evaluate(0.0)
    fault = [LossOfEffectiveness("panda_joint3", schedule=Step(0.5), factor=0.35)]
    worst = {}
    for kind in ("per_joint", "uniform"):
        ctrl = ComputedTorquePD.for_robot(panda, DT, latency=LATENCY, bandwidth=kind)
        res = simulate(
            panda, ctrl, ref, duration=3.0, dt=DT, q0=q0, v0=v0, faults=fault, progress=False
        )
        worst[kind] = float(np.abs(res.z).max())
    assert worst["uniform"] < 0.3
    assert worst["per_joint"] > 5.0


@pytest.mark.parametrize("bad", ["equal", None, np.array(["uniform"]), 1.0])
def test_an_unknown_bandwidth_is_refused_by_name(panda, bad):
    with pytest.raises(GainError, match="bandwidth"):
        design(panda, DT, bandwidth=bad)


def _run_compensated(two_link, rate_limit):
    return compensated_run(two_link, rate_limit)


def test_rate_limited_compensation_changes_at_most_its_rate_and_still_compensates(two_link):
    rate = 20.0
    _, res = _run_compensated(two_link, rate)
    _, free = _run_compensated(two_link, None)
    c = res.controller_states["compensation"]
    r = free.controller_states["residual"]
    assert "compensation" not in free.controller_states
    # the compensation moves at most rate * dt per period, and the limit binds after the
    # onset (the free residual jumps faster)
    assert np.abs(np.diff(c, axis=0)).max() <= rate * DT * (1 + 1e-12)
    assert np.abs(np.diff(r, axis=0)).max() > 2 * rate * DT
    # and the loop settles at the same compensated torque, tau_nom / e
    nominal = two_link.gravity_torque(res.q[-1])[0]
    np.testing.assert_allclose(res.tau_cmd[-1, 0], nominal / 0.4, rtol=1e-3)
    np.testing.assert_allclose(res.tau_cmd[-1], free.tau_cmd[-1], rtol=5e-3)


def test_without_a_rate_limit_the_compensation_is_the_residual_of_the_period_before(two_link):
    ctrl, _ = _run_compensated(two_link, None)
    r = ctrl.residual
    q = np.array([0.3, 0.5])
    ctrl.compute(q, np.zeros(2), q, np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(ctrl.compensation, r)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.inf, np.nan, True, "fast"])
def test_a_bad_rate_limit_is_refused_by_name(two_link, bad):
    with pytest.raises(GainError, match="rate_limit"):
        ObserverCompensated(ComputedTorquePD.for_robot(two_link, DT), 50.0, rate_limit=bad)


def test_the_rate_limit_survives_pickling(two_link):
    ctrl = ObserverCompensated(ComputedTorquePD.for_robot(two_link, DT), 50.0, rate_limit=600.0)
    back = pickle.loads(pickle.dumps(ctrl))
    assert back.rate_limit == 600.0
    with pytest.raises(AttributeError):  # the state layout depends on it
        back.rate_limit = 10.0
