"""The residual's online learning (ftc_pin.diagnosis.learning): the Kalman filter's
mathematics, its basis, freezing, validation, and one closed-loop detection under
a payload and friction the model lacks."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import ftc_pin
from ftc_pin.diagnosis import (
    Diagnoser,
    Learning,
    LowPass,
    OnlineModel,
    ResidualSettings,
    SensorMatch,
    calibrate_thresholds,
    diagnose,
    filter_response,
    replay,
)
from ftc_pin.diagnosis import metrics as dm
from ftc_pin.exceptions import GainError
from ftc_pin.plant import Sensors
from ftc_pin.plant.model import payload_at
from ftc_pin.studies.panda import PANDA_WAYPOINTS

DT = 1e-3
N = 7


def _model(learning: Learning, gain: float = 50.0, stages: int = 2) -> OnlineModel:
    return OnlineModel(N, 0, learning, DT, np.full(N, gain), LowPass(DT, 50.0, stages))


def _speeds(steps: int, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(steps) * DT
    f = rng.uniform(0.5, 2.0, N)
    return 0.8 * np.sin(2 * np.pi * f * t[:, None] + rng.uniform(0, 6, N))


def _filtered_basis(model: OnlineModel, v: np.ndarray, sensors=None) -> np.ndarray:
    """The basis as the observer sees a state term: the trapezoidal mean of b over each
    period, through the velocity measurement's match, the observer's response and the
    post-filter (filter_response, fed the matched means as held torques)."""
    b = np.array([model.basis(x) for x in v])  # (steps, nv, 3)
    mean = 0.5 * (b[:-1] + b[1:])  # period j: (b_j + b_{j+1}) / 2
    if sensors is not None:
        match = SensorMatch(sensors, DT)  # from the first mean, as PayloadObserver's
        mean = np.array([match.update(x) for x in mean])
    held = np.concatenate((mean, mean[-1:]))  # the last row is never used
    return filter_response(held, DT, 50.0, 50.0, 2, None)


@pytest.mark.parametrize(
    "sensors", [None, Sensors(velocity="finite_difference", velocity_cutoff=20.0)]
)
def test_basis_runs_through_the_observer_response_and_the_post_filter(rng, sensors):
    """r~ = F(b) theta exactly: with theta known, the innovation is zero at every sample."""
    quiet = Learning(process_noise=1e-30, initial_variance=1e-30)  # theta stays where set
    m = OnlineModel(
        N, 0, quiet, DT, np.full(N, 50.0), LowPass(DT, 50.0, 2), SensorMatch(sensors, DT)
    )
    v = _speeds(300, rng)
    fb = _filtered_basis(m, v, sensors)
    theta = rng.normal(size=(N, 3))
    r = np.einsum("kij,ij->ki", fb, theta)
    m.theta = theta.ravel().copy()
    e = np.array([m.update(r[k], None, v[k]) for k in range(len(v))])
    assert np.abs(r).max() > 0.1  # a signal, not zeros
    assert np.allclose(e, 0.0, atol=1e-12)
    got = m._A.reshape(N, N, 3)[np.arange(N), np.arange(N)]  # each joint's own block
    assert np.allclose(got, fb[-1], atol=1e-12)
    assert not m._A[~np.kron(np.eye(N, dtype=bool), np.ones(3, dtype=bool))].any()


def test_kalman_filter_without_drift_is_ridge_regression(rng):
    """With q -> 0 the random-walk filter is recursive least squares: theta_N is the
    ridge solution (sum A^T R^-1 A + P0^-1)^-1 sum A^T R^-1 r~."""
    s = Learning(process_noise=1e-30, measurement_noise=0.1, initial_variance=2.0)
    m = _model(s)
    v = _speeds(400, rng)
    fb = _filtered_basis(m, v)
    theta = rng.normal(size=(N, 3))
    r = np.einsum("kij,ij->ki", fb, theta) + 0.1 * rng.normal(size=(len(v), N))
    for k in range(len(v)):
        m.update(r[k], None, v[k])
    p = 3 * N
    lhs = np.eye(p) / 2.0
    rhs = np.zeros(p)
    for k in range(len(v)):
        A = np.zeros((N, p))
        for i in range(N):
            A[i, 3 * i : 3 * i + 3] = fb[k, i]
        lhs += A.T @ A / 0.01
        rhs += A.T @ r[k] / 0.01
    assert np.allclose(m.theta, np.linalg.solve(lhs, rhs), rtol=1e-6, atol=1e-8)


def test_one_update_is_the_textbook_random_walk_kalman_step(rng):
    s = Learning(process_noise=0.03, measurement_noise=0.2, initial_variance=0.5)
    m = _model(s)
    v = _speeds(2, rng)
    m.update(np.zeros(N), None, v[0])  # A = 0 (the filtered basis starts at 0): P = P0 + q
    P = np.eye(3 * N) * (0.5 + 0.03)
    r = rng.normal(size=N)
    e = m.update(r, None, v[1])
    A = m._A.copy()
    assert np.allclose(e, r)  # theta was 0
    S = A @ P @ A.T + 0.04 * np.eye(N)
    K = P @ A.T @ np.linalg.inv(S)
    assert np.allclose(m.theta, K @ r, atol=1e-12)
    assert np.allclose(m._P, (np.eye(3 * N) - K @ A) @ P + 0.03 * np.eye(3 * N), atol=1e-12)


def test_a_step_shows_whole_in_the_innovation_and_freezing_keeps_theta(rng):
    v = _speeds(600, rng)
    a, b = _model(Learning()), _model(Learning())
    r = 0.3 * np.sin(np.arange(len(v)) * DT)[:, None] * np.ones(N)
    step = np.zeros(N)
    step[2] = 0.7
    for k in range(400):
        assert np.array_equal(a.update(r[k], None, v[k]), b.update(r[k], None, v[k]))
    ea = a.update(r[400] + step, None, v[400])
    eb = b.update(r[400], None, v[400])
    # the same theta_{k-1}: the innovations differ by the step, exactly
    assert np.allclose(ea - eb, step, atol=1e-15)
    a.freeze()
    theta = a.theta.copy()
    for k in range(401, 420):
        e = a.update(r[k] + step, None, v[k])
        assert np.array_equal(a.theta, theta)
        assert np.allclose(e, r[k] + step - a._A @ theta, atol=1e-15)
    a.reset()
    assert not a.frozen and not a.theta.any()


def test_freezing_joints_holds_them_and_the_payload(rng):
    """freeze(joints): those joints' terms and a payload's held; the others learned by
    the filter restricted to them."""
    s = Learning()
    m = OnlineModel(N, 10, s, DT, np.full(N, 50.0), LowPass(DT, 50.0, 2))
    v = _speeds(300, rng)
    phi = rng.normal(size=(300, N, 10)) * 0.1
    r = 0.2 * np.sin(np.arange(300) * DT * 5.0)[:, None] * np.ones(N)
    for k in range(200):
        m.update(r[k], phi[k], v[k])
    m.freeze([2])
    held = np.zeros(m.size, dtype=bool)
    held[:10] = True
    held[10 + 6 : 10 + 9] = True
    assert np.array_equal(m.learning, ~held)
    P = m._P.copy()
    before = m.theta.copy()
    e = m.update(r[200], phi[200], v[200])
    A = m._A.copy()
    assert np.allclose(e, r[200] - A @ before, atol=1e-15)
    assert np.array_equal(m.theta[held], before[held])
    free = np.flatnonzero(~held)
    Pf = P[np.ix_(free, free)]
    Af = A[:, free]
    K = Pf @ Af.T @ np.linalg.inv(Af @ Pf @ Af.T + s.measurement_noise**2 * np.eye(N))
    assert np.allclose(m.theta[free], before[free] + K @ e, atol=1e-12)
    m.freeze()  # everything
    theta = m.theta.copy()
    m.update(r[201], phi[201], v[201])
    assert np.array_equal(m.theta, theta) and not m.learning.any()


def test_learning_settings_are_checked_and_pickle():
    for key, bad in (
        ("friction_speed", 0.0),
        ("process_noise", -1.0),
        ("measurement_noise", float("nan")),
        ("initial_variance", "big"),
        ("payload", 1),
    ):
        with pytest.raises(GainError, match=f"learning.{key}"):
            Learning(**{key: bad})
    with pytest.raises(GainError, match="learn"):
        ResidualSettings(learn="yes")  # type: ignore[arg-type]
    s = ResidualSettings(learn=Learning(friction_speed=0.2))
    assert pickle.loads(pickle.dumps(s)) == s
    with pytest.raises(GainError) as info:
        Learning(process_noise=0)
    again = pickle.loads(pickle.dumps(info.value))
    assert str(again) == str(info.value)
    th = calibrate_thresholds([np.ones((50, N))], 1.0, DT, settings=s)
    assert pickle.loads(pickle.dumps(th)) == th


@pytest.fixture(scope="module")
def mismatched(panda):
    """A Panda carrying a mass the model lacks, with the identified friction, under a CTC-PD."""
    ref = ftc_pin.MinimumJerkPath(PANDA_WAYPOINTS, 1.0)
    q0, v0, _ = ref.evaluate(0.0)

    def run(mass, faults=()):
        plant = payload_at(panda, "panda_link7", mass, com=(0.0, 0.0, 0.1))
        ctrl = ftc_pin.ComputedTorquePD(panda, ftc_pin.CTCGains(400.0, 40.0), DT)
        return ftc_pin.simulate(
            panda,
            ctrl,
            ref,
            duration=2.5,
            dt=DT,
            q0=q0,
            v0=v0,
            plant=plant,
            disturbance=ftc_pin.SigmoidFriction.panda(),
            faults=faults,
            progress=False,
        )

    return run


def _first_right(d, joint: int, onset: float) -> bool:
    """The first event comes after the onset, within 50 ms, and names only ``joint``."""
    if not d.events:
        return False
    ev = d.events[0]
    return ev.joints == (joint,) and 0.0 <= dm.detection_delay(ev.time, onset) < 0.05


def test_learned_residual_detects_a_loss_the_fixed_one_misplaces(panda, mismatched):
    """Calibrated on a healthy run with 0.8 kg, judged with 1.2 kg: the fixed residual,
    whose thresholds must pass the whole payload, detects the loss after more than 50 ms
    (59 ms), the learned one within 50 ms (10 ms), each on the faulted joint first."""
    healthy = mismatched(0.8)
    fixed = ResidualSettings(50.0, 50.0, 2)
    learned = ResidualSettings(50.0, 50.0, 2, learn=Learning())
    k0 = 500
    r_fixed = replay(panda, DT, healthy.q, healthy.v, healthy.tau_cmd, fixed)["residual"]
    out = replay(panda, DT, healthy.q, healthy.v, healthy.tau_cmd, learned)
    assert np.array_equal(out["filtered"], r_fixed)  # learning only subtracts
    # the payload and the friction: N m in the fixed residual, learned away
    assert np.abs(r_fixed[k0:]).max() > 1.0
    ratio = np.abs(out["residual"][k0:]).max(axis=0) / np.abs(r_fixed[k0:]).max(axis=0)
    assert (ratio < 0.05).all()
    th = {
        name: calibrate_thresholds([res], 1.0, DT, margin=2.0, skip=0.5, settings=settings)
        for name, res, settings in (
            ("fixed", r_fixed, fixed),
            ("learned", out["residual"], learned),
        )
    }
    fault = ftc_pin.LossOfEffectiveness("panda_joint4", ftc_pin.Step(1.5), factor=0.6)
    res = mismatched(1.2, (fault,))
    assert _first_right(diagnose(res, None, th["learned"]), 3, 1.5)
    assert not _first_right(diagnose(res, None, th["fixed"]), 3, 1.5)
    # the detector froze the learning at its first firing
    diag = Diagnoser(panda, DT, th["learned"])
    for k in range(res.t.size):
        diag.update(res.q[k], res.v[k], res.tau_cmd[k])
        if diag.events or diag._pending:
            break
    learner = diag.generator.learner
    assert learner is not None and learner.frozen
    held = np.zeros(learner.size, dtype=bool)
    held[:10] = True  # the payload's parameters
    held[10 + 9 : 10 + 12] = True  # joint 4's terms
    assert np.array_equal(learner.learning, ~held)  # the other joints go on learning
