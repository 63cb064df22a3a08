"""Fault diagnosis: the momentum observer against closed forms, the payload model, the
estimator and the kind classification on synthetic signals, detection in closed loop, metrics."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import ftc_pin
from ftc_pin import Controller
from ftc_pin.diagnosis import (
    Detection,
    DetectorSettings,
    LowPass,
    MomentumObserver,
    PayloadObserver,
    PayloadRegressor,
    ResidualSettings,
    calibrate_thresholds,
    diagnose,
    filter_response,
    fit_fault,
    fit_payload,
    loe_estimate,
    persistent_level,
    replay,
    sliding_loe_estimate,
    step_response,
)
from ftc_pin.diagnosis import metrics as dm
from ftc_pin.diagnosis.estimate import E_MIN
from ftc_pin.exceptions import GainError
from ftc_pin.plant import franka_like
from ftc_pin.plant.actuators import ActuatorChain
from ftc_pin.robot.model import Robot
from ftc_pin.studies.panda import PANDA_WAYPOINTS

DT = 1e-3


class _Zero(Controller):
    """No torque: the arm moves freely under gravity."""

    def update(self, q, v, q_ref, v_ref, a_ref):
        self._steps += 1
        return np.zeros(self._n)


def _ctc(robot, kp=400.0, kd=40.0):
    return ftc_pin.ComputedTorquePD(robot, ftc_pin.CTCGains(kp, kd), DT, clip_to_effort=True)


@pytest.fixture(scope="module")
def panda_path():
    ref = ftc_pin.MinimumJerkPath(PANDA_WAYPOINTS, 1.0)
    q0, v0, _ = ref.evaluate(0.0)
    return ref, q0, v0


def _panda_run(panda, panda_path, duration, faults=(), **kw):
    ref, q0, v0 = panda_path
    return ftc_pin.simulate(
        panda, _ctc(panda), ref, duration=duration, dt=DT, q0=q0, v0=v0, faults=faults, **kw
    )


def _trapezoid_bound(obs: MomentumObserver, res, sub: int = 8) -> np.ndarray:
    """The largest per-period error of the observer's only approximation, per joint [N m].

    The held torque is integrated exactly and p = H v is exact at the samples;
    what remains is the trapezoidal rule on n = C^T v - G - F over each period,
    eps_k = (int n dt - (n_k + n_{k+1}) dt / 2) / dt. It is computed here
    independently: each period is re-integrated from the recorded state under
    its held torque (RK4 on ``sub`` steps) and n is integrated by Simpson's rule.
    The residual is eps through (1 + K dt) r_k = r_{k-1} + K dt eps_{k-1}, a
    convex combination, so |r_k| <= max |eps| (plus any unexplained torque's response).
    """
    robot = obs.robot
    h = res.dt / sub

    def acc(q, v, tau):
        return robot.forward_dynamics(q, v, tau - robot.friction(v))

    nterm = [obs.momentum_terms(q, v)[1] for q, v in zip(res.q, res.v)]
    worst = np.zeros(robot.nv)
    for k in range(len(res.t) - 1):
        q, v, tau = res.q[k], res.v[k], res.tau_applied[k]
        ns = [nterm[k]]
        for _ in range(sub):
            k1q, k1v = v, acc(q, v, tau)
            k2q, k2v = v + h / 2 * k1v, acc(q + h / 2 * k1q, v + h / 2 * k1v, tau)
            k3q, k3v = v + h / 2 * k2v, acc(q + h / 2 * k2q, v + h / 2 * k2v, tau)
            k4q, k4v = v + h * k3v, acc(q + h * k3q, v + h * k3v, tau)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            ns.append(obs.momentum_terms(q, v)[1])
        w = np.ones(sub + 1)
        w[1:-1:2], w[2:-1:2] = 4.0, 2.0
        integral = h / 3 * (w @ np.array(ns))
        eps = integral / res.dt - 0.5 * (nterm[k] + nterm[k + 1])
        worst = np.maximum(worst, np.abs(eps))
    return worst


# ------------------------------------------------------------------ observer: closed forms
@pytest.mark.parametrize("which", ["two_link", "panda"])
def test_residual_is_zero_on_the_nominal_plant_in_free_motion(which, two_link, panda, panda_path):
    if which == "two_link":
        robot = two_link
        res = ftc_pin.simulate(
            robot, _Zero(robot, DT), ftc_pin.Sinusoid.paper(), duration=1.0, dt=DT
        )
    else:
        robot = panda
        res = _panda_run(panda, panda_path, 1.0)
    obs = MomentumObserver(robot, DT, 50.0)
    r = obs.run(res.q_meas, res.v_meas, res.tau_cmd)["residual"]
    bound = _trapezoid_bound(obs, res)
    assert np.all(np.abs(r).max(axis=0) <= bound * (1 + 1e-6) + 1e-12)
    assert np.abs(r).max() < 1e-4  # and that bound is small: N m


@pytest.mark.parametrize("gain", [50.0, 5000.0])  # K dt = 0.05 and 5 (explicit Euler diverges)
def test_step_bias_gives_the_exact_discrete_first_order_response(gain, panda, panda_path):
    b, joint, t0 = 2.0, 1, 0.3
    res = _panda_run(
        panda, panda_path, 0.6, faults=(ftc_pin.BiasActuator(joint, ftc_pin.Step(t0), bias=b),)
    )
    obs = MomentumObserver(panda, DT, gain)
    r = obs.run(res.q_meas, res.v_meas, res.tau_cmd)["residual"]
    k0 = int(round(t0 / DT))
    m = np.maximum(np.arange(len(r)) - k0, 0)
    expected = b * step_response(gain, DT, m)  # b (1 - (1 + K dt)^-m), 0 before the step
    bound = _trapezoid_bound(obs, res)
    assert np.abs(r[:, joint] - expected).max() <= bound[joint] * (1 + 1e-6) + 1e-12
    others = np.delete(np.abs(r), joint, axis=1).max(axis=0)
    assert np.all(others <= np.delete(bound, joint) * (1 + 1e-6) + 1e-12)
    # the discrete response tends to the continuous one as dt -> 0
    assert step_response(gain, 1e-7, 10**5) == pytest.approx(1 - math.exp(-gain * 0.01), abs=1e-3)


def test_per_joint_gain_and_loss_of_effectiveness_closed_form(two_link):
    e, joint, t0 = 0.4, 0, 0.5
    gains = (30.0, 80.0)
    res = ftc_pin.simulate(
        two_link,
        ftc_pin.ComputedTorquePD(two_link, ftc_pin.CTCGains.two_link(), DT),
        ftc_pin.Sinusoid.paper(),
        duration=1.5,
        dt=DT,
        faults=(ftc_pin.LossOfEffectiveness(joint, ftc_pin.Step(t0), factor=e),),
    )
    obs = MomentumObserver(two_link, DT, gains)
    out = obs.run(res.q_meas, res.v_meas, res.tau_cmd)
    k0 = int(round(t0 / DT))
    u = np.where(np.arange(len(res.t)) >= k0, res.tau_cmd[:, joint], 0.0)
    since_onset = filter_response(u, DT, gains[joint], 1.0, 0)
    bound = _trapezoid_bound(obs, res)
    # exactly (e - 1) times the commanded torque through the observer's recursion
    assert (
        np.abs(out["residual"][:, joint] - (e - 1) * since_onset).max()
        <= bound[0] * (1 + 1e-6) + 1e-12
    )
    # and (e - 1) tau_f of the running filter once the onset transient is gone (5 / K)
    late = slice(k0 + int(5 / gains[joint] / DT), None)
    tf = out["filtered_torque"][late, joint]
    assert np.abs(out["residual"][late, joint] - (e - 1) * tf).max() < 1e-2 * np.abs(tf).max()
    assert np.abs(out["residual"][:, 1]).max() <= bound[1] * (1 + 1e-6) + 1e-12


def test_observer_inputs_and_reset(panda):
    with pytest.raises(GainError):
        MomentumObserver(panda, DT, -1.0)
    with pytest.raises(GainError):
        MomentumObserver(panda, DT, (1.0, 2.0))
    obs = MomentumObserver(panda, DT, 10.0)
    q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
    obs.update(q, np.zeros(7), np.ones(7))
    r = obs.update(q, np.zeros(7), np.ones(7))
    assert r[0] != 0.0 and obs.samples == 2
    r[0] = 99.0  # a copy
    assert obs.residual[0] != 99.0
    obs.reset()
    assert obs.samples == 0 and not obs.residual.any()


def test_low_pass_closed_forms():
    lp = LowPass(DT, 40.0, 1)
    y = np.array([lp.update(np.array(1.0)) for _ in range(100)])
    k = np.arange(100)
    assert np.allclose(y, 1 - (1 + 40.0 * DT) ** -(k + 1.0), atol=1e-14)
    # filter_response: the observer's recursion (one period late) then the stages
    u = np.ones(50)
    f = filter_response(u, DT, 40.0, 40.0, 0)
    assert np.allclose(f, step_response(40.0, DT, k[:50]), atol=1e-14)
    with pytest.raises(GainError):
        LowPass(DT, 1.0, -1)


def test_sensor_match_recursion_and_effect(panda, panda_path):
    from ftc_pin.diagnosis import SensorMatch
    from ftc_pin.plant import Sensors

    assert SensorMatch(None, DT).identity and SensorMatch(Sensors(), DT).identity
    sens = Sensors(velocity="finite_difference", velocity_cutoff=100.0)
    m = SensorMatch(sens, DT, start="zero")
    alpha = 1 - math.exp(-2 * math.pi * 100.0 * DT)
    x = np.sin(np.arange(30.0))
    y, prev, want = 0.0, 0.0, []
    for xi in x:  # y_k = y_{k-1} + alpha ((x_k + x_{k-1}) / 2 - y_{k-1})
        y += alpha * (0.5 * (xi + prev) - y)
        prev = xi
        want.append(y)
    assert np.allclose([m.update(xi) for xi in x], want, atol=1e-15)
    # on a noise-free filtered finite difference, matching its lag shrinks the residual
    res = _panda_run(panda, panda_path, 1.5, sensors=sens)
    worst = [
        np.abs(replay(panda, DT, res.q_meas, res.v_meas, res.tau_cmd, st)["residual"][50:]).max()
        for st in (ResidualSettings(50.0, 50.0, 0), ResidualSettings(50.0, 50.0, 0, sensors=sens))
    ]
    assert worst[1] < worst[0] / 3


# ------------------------------------------------------------------ payload
def _heavier(robot: Robot, extra: pin.Inertia) -> Robot:
    model = robot.model.copy()
    last = model.njoints - 1
    model.inertias[last] = model.inertias[last] + extra
    return Robot(model, name=robot.name, urdf_path=robot.urdf_path, package_dirs=())


def test_payload_regressor_is_the_inertia_difference(panda, rng):
    extra = pin.Inertia(1.5, np.array([0.02, -0.01, 0.2]), np.diag([0.01, 0.02, 0.005]))
    pi = extra.toDynamicParameters()
    plant = _heavier(panda, extra)
    reg = PayloadRegressor(panda)
    for _ in range(3):
        q = pin.randomConfiguration(panda.model)
        v = rng.normal(size=7)
        P, B = reg.terms(q, v)
        dp = (plant.mass_matrix(q) - panda.mass_matrix(q)) @ v
        dn = (plant.coriolis_matrix(q, v) - panda.coriolis_matrix(q, v)).T @ v - (
            plant.gravity_torque(q) - panda.gravity_torque(q)
        )
        assert np.allclose(P @ pi, dp, atol=1e-12)
        assert np.allclose(B @ pi, dn, atol=1e-12)


def test_payload_residual_is_predicted_and_fitted(panda, panda_path):
    extra = pin.Inertia(1.0, np.array([0.0, 0.0, 0.15]), np.zeros((3, 3)))
    pi = np.asarray(extra.toDynamicParameters())
    res = _panda_run(panda, panda_path, 1.5, plant=_heavier(panda, extra))
    out = replay(
        panda, DT, res.q_meas, res.v_meas, res.tau_cmd, ResidualSettings(50.0, 50.0, 0, None, 6)
    )
    assert np.abs(out["residual"]).max() > 1.0  # the payload loads the arm by N m
    assert np.abs(out["residual"] - out["phi"] @ pi).max() < 1e-3
    fitted = fit_payload([out["residual"]], [out["phi"]])
    assert fitted[:4] == pytest.approx(pi[:4], abs=1e-3)  # mass [kg], first moment [kg m]
    # with pi known, the compensated residual is LP(r - Phi pi): zero to the same bound
    comp = replay(
        panda, DT, res.q_meas, res.v_meas, res.tau_cmd, ResidualSettings(50.0, 50.0, 2, None, 6, pi)
    )
    assert np.abs(comp["residual"]).max() < 1e-3
    vec = PayloadObserver(panda, DT, 50.0, pi=pi)
    last = [vec.update(q, v) for q, v in zip(res.q_meas, res.v_meas)][-1]
    assert np.allclose(last, out["phi"][-1] @ pi, atol=1e-9)


# ------------------------------------------------------------------ estimation
def _regressor(n: int = 400) -> np.ndarray:
    t = np.arange(n) * DT
    return 5.0 + 8.0 * np.sin(2 * np.pi * 1.5 * t) + 3.0 * t


def test_loe_estimate_is_unbiased_within_its_standard_error_white_noise():
    x = _regressor()
    e, sigma = 0.6, 0.3
    rng = np.random.default_rng(1)
    errs, stds = [], []
    for _ in range(300):
        r = (e - 1) * x + sigma * rng.normal(size=x.size)
        est, sd = loe_estimate(r, x)
        errs.append(est - e)
        stds.append(sd)
    errs, stds = np.array(errs), np.array(stds)
    assert np.mean(stds) == pytest.approx(sigma / np.sqrt(x @ x), rel=0.1)  # the closed form
    assert abs(np.mean(errs)) < 3 * np.std(errs) / np.sqrt(len(errs))  # unbiased
    assert 0.9 <= np.mean(np.abs(errs) <= 2 * stds) <= 0.99  # ~95 % within 2 SE


def test_standard_error_accounts_for_correlated_noise():
    x = _regressor(1000)
    e, rho = 0.5, 0.95
    rng = np.random.default_rng(2)
    errs, stds, naive = [], [], []
    for _ in range(200):
        w = rng.normal(size=x.size) * 0.1
        noise = np.zeros_like(w)
        for k in range(1, w.size):
            noise[k] = rho * noise[k - 1] + w[k]
        r = (e - 1) * x + noise
        est, sd = loe_estimate(r, x)
        res = r - (est - 1) * x
        naive.append(np.sqrt(res @ res / (x.size - 1) / (x @ x)))
        errs.append(est - e)
        stds.append(sd)
    errs, stds, naive = np.abs(errs), np.array(stds), np.array(naive)
    assert np.mean(errs <= 2 * naive) < 0.6  # the white-noise formula is far too confident
    assert np.mean(errs <= 2 * stds) >= 0.85  # the AR(1) correction restores the coverage


def test_estimate_is_clipped_and_sliding_agrees_with_a_window():
    x = _regressor()
    est, _ = loe_estimate(-2.0 * x, x)  # e = -1: clipped to the bound of (0, 1]
    assert est == E_MIN
    est, _ = loe_estimate(0.5 * x, x)  # a "gain" of 1.5 is not a loss
    assert est == 1.0
    rng = np.random.default_rng(3)
    R = np.column_stack([(0.7 - 1) * x + 0.1 * rng.normal(size=x.size), -0.2 * x])
    X = np.column_stack([x, x])
    se, ss = sliding_loe_estimate(R, X, 100)
    for k in (99, 250, 399):
        we, ws = loe_estimate(R[k - 99 : k + 1], X[k - 99 : k + 1])
        assert np.allclose(se[k], we) and np.allclose(ss[k], ws, atol=1e-6)  # cumsum round-off


def test_kind_classification_on_synthetic_signals():
    n = 300
    rng = np.random.default_rng(4)
    tau = _regressor(n)
    T = filter_response(tau, DT, 50.0, 50.0, 2)  # the regressor from the onset on
    S = filter_response(np.ones(n), DT, 50.0, 50.0, 2)
    moving = np.linspace(0.0, 0.1, n)
    noise = 0.02 * rng.normal(size=n)
    loe = fit_fault(-0.6 * T + noise, T, moving, step=S)
    assert loe.kind == "loss_of_effectiveness" and loe.estimate == pytest.approx(0.4, abs=3e-3)
    stuck = fit_fault(3.0 * S - T + noise, T, moving, step=S)
    assert stuck.kind == "stuck" and stuck.estimate == pytest.approx(3.0, abs=1e-2)
    bias = fit_fault(2.0 * S + noise, T, moving, step=S)
    assert bias.kind == "bias" and bias.estimate == pytest.approx(2.0, abs=1e-2)
    still = 0.3 + 1e-4 * rng.normal(size=n)  # encoder noise only
    assert fit_fault(5.0 * S - T, T, still, step=S).kind == "locked"
    junk = fit_fault(rng.normal(size=n), T, moving, step=S)
    assert junk.kind == "unknown" and junk.explained < 0.8
    # stuck at zero is a total loss: reported as stuck, not as e ~ 0
    assert fit_fault(-T + noise, T, moving, step=S).kind == "stuck"


# ------------------------------------------------------------------ thresholds
def test_persistent_level_and_max_calibration():
    r = np.zeros((20, 2))
    r[5:8, 0] = [3.0, 5.0, 4.0]  # three samples over 2.9
    r[10, 1] = -9.0  # one sample: a persistence of 2 ignores it
    lv = persistent_level(r, 2)
    assert lv.shape == (19, 2)
    assert lv[:, 0].max() == 4.0 and lv[:, 1].max() == 0.0
    th = calibrate_thresholds([r, 0.5 * r], 1.0, DT, margin=1.5, persistence=3)
    assert th.values == pytest.approx((4.5, 0.0)) and th.healthy_time == pytest.approx(0.036)
    assert "3/T per hour" in th.guarantee()


def test_floor_and_speed_scaling(panda, panda_path):
    r = np.full((100, 7), 0.01)
    th = calibrate_thresholds([r], 1.0, DT, margin=1.0, floor=[0.0] * 6 + [0.5])
    assert th.values[0] == pytest.approx(0.01) and th.values[6] == 0.5
    res = _panda_run(panda, panda_path, 0.5)
    speed = 0.5 * np.abs(res.v_meas).max()  # half the run's top speed
    th = calibrate_thresholds([r], 1.0, DT, speeds=[np.full((100, 7), speed)])
    assert th.speed == pytest.approx(speed)
    d = diagnose(res, 50.0, th)
    scale = np.maximum(1.0, np.abs(res.v_meas).max(axis=1) / speed)
    assert np.allclose(d.normalised * th.array() * scale[:, None], d.residual)
    assert scale.max() == pytest.approx(2.0)


def test_gumbel_calibration_formula():
    rng = np.random.default_rng(5)
    r = rng.normal(size=(20000, 2))
    th = calibrate_thresholds([r], 0.7, DT, method="gumbel", margin=1.0, persistence=1, block=0.1)
    blocks = np.abs(r).reshape(-1, 100, 2).max(axis=1)
    beta = blocks.std(axis=0, ddof=1) * np.sqrt(6) / np.pi
    mu = blocks.mean(axis=0) - 0.5772156649015329 * beta
    p = 0.7 * 0.1 / (3600 * 2)
    assert th.array() == pytest.approx(np.maximum(mu - beta * np.log(-np.log1p(-p)), 4.0), rel=1e-9)
    with pytest.raises(GainError):
        calibrate_thresholds([r], 1.0, DT, method="quantile")


# ------------------------------------------------------------------ closed loop, one run per kind
@pytest.mark.parametrize(
    ("fault", "kind", "value"),
    [
        (
            ftc_pin.LossOfEffectiveness(1, ftc_pin.Step(0.5), factor=0.5),
            "loss_of_effectiveness",
            0.5,
        ),
        (ftc_pin.StuckActuator(3, ftc_pin.Step(0.5), value=-10.0), "stuck", -10.0),
        (ftc_pin.BiasActuator(2, ftc_pin.Step(0.5), bias=3.0), "bias", 3.0),
    ],
)
def test_closed_loop_detection_isolation_and_kind(fault, kind, value, panda, panda_path):
    res = _panda_run(panda, panda_path, 0.9, faults=(fault,))
    d = diagnose(res, 50.0, np.full(7, 0.05), settings=ResidualSettings(filter_stages=2))
    ev = d.events[0]
    assert ev.joints == (fault.joint,) and len(d.events) == 1
    assert 0.0 < ev.time - 0.5 < 0.02
    assert ev.kind == kind and ev.estimate[0] == pytest.approx(value, rel=1e-3)
    assert ev.onset[0] == pytest.approx(0.5, abs=2e-3) and ev.decided >= ev.time + 0.15 - 1e-9
    assert d.first_detection(fault.joint) == ev.time and d.detected_joints() == (fault.joint,)
    assert d.first_detections() == {panda.joint_names[fault.joint]: ev.time}
    assert "detected at" in d.summary() and set(d.series()) >= {"t", "residual", "estimate"}


def test_online_diagnoser_matches_the_offline_replay(panda, panda_path):
    from ftc_pin.diagnosis import Diagnoser

    fault = ftc_pin.LossOfEffectiveness(1, ftc_pin.Step(0.5), factor=0.5)
    res = _panda_run(panda, panda_path, 1.5, faults=(fault,))
    diag = Diagnoser(panda, DT, np.full(7, 0.05), ResidualSettings(filter_stages=2))
    decided, live = [], []
    for k in range(len(res.t)):
        decided += diag.update(res.q_meas[k], res.v_meas[k], res.tau_cmd[k])
        if k in (540, 700, 1500):  # detected but not decided; decided; long after
            live.append(diag.estimate(1))
    assert diag.estimate(0) == (1.0, 0.0)  # a healthy joint
    assert [ev.joints for ev in decided] == [(1,)]
    assert decided[0] == diagnose(res, 50.0, np.full(7, 0.05)).events[0]
    for e, sd in live:
        assert e == pytest.approx(0.5, abs=max(3 * sd, 2e-3))


def test_closed_loop_locked_joint(two_link):
    res = ftc_pin.simulate(
        two_link,
        ftc_pin.ComputedTorquePD(two_link, ftc_pin.CTCGains.two_link(), DT),
        ftc_pin.Sinusoid.paper(),
        duration=1.4,
        dt=DT,
        faults=(ftc_pin.LockedJoint(1, ftc_pin.Step(1.0)),),
    )
    d = diagnose(res, 50.0, np.full(2, 0.05))
    ev = next(ev for ev in d.events if 1 in ev.joints)
    assert ev.kinds[ev.joints.index(1)] == "locked"
    assert 0.0 < ev.time - 1.0 < 0.02


def test_realistic_plant_detects_and_estimates_the_applied_loss(panda, panda_path):
    pre = franka_like(7)
    plant_kw = {"actuators": pre.actuators, "sensors": pre.sensors}
    settings = ResidualSettings(50.0, 50.0, 2, drive=pre.actuators, sensors=pre.sensors)
    healthy = _panda_run(panda, panda_path, 1.5, **plant_kw)
    out = replay(panda, DT, healthy.q_meas, healthy.v_meas, healthy.tau_cmd, settings)
    th = calibrate_thresholds([out["residual"]], 1.0, DT, margin=2.0, skip=0.1, settings=settings)
    fault = ftc_pin.LossOfEffectiveness(3, ftc_pin.Step(1.0), factor=0.5)
    res = _panda_run(panda, panda_path, 1.5, faults=(fault,), **plant_kw)
    d = diagnose(res, None, th, detector=DetectorSettings(decision_window=0.2))
    ev = d.events[0]
    assert ev.joints == (3,) and dm.detection_delay(ev.time, 1.0) < 0.05
    assert ev.kind == "loss_of_effectiveness"
    # the truth: what the drive applied against what a healthy drive would have applied
    chain = ActuatorChain(pre.actuators, 7, DT, panda.effort_limit)
    drive = np.array([chain.step(t.copy(), None).copy() for t in res.tau_cmd])
    w = slice(1000, 1200)
    truth = dm.realised_effectiveness(res.tau_applied[w, 3], drive[w, 3])
    assert ev.estimate[0] == pytest.approx(truth, abs=max(3 * ev.std[0], 0.02))


def test_diagnoser_rejects_bad_thresholds_and_gain_mismatch(panda, panda_path):
    res = _panda_run(panda, panda_path, 0.05)
    with pytest.raises(GainError):
        diagnose(res, 50.0, np.full(6, 0.05))
    th = calibrate_thresholds([np.ones((50, 7))], 1.0, DT, settings=ResidualSettings(gain=20.0))
    with pytest.raises(GainError):
        diagnose(res, 50.0, th)
    assert diagnose(res, 20.0, th).events == ()


# ------------------------------------------------------------------ metrics
def test_metrics_closed_forms():
    assert dm.detection_delay(3.04, 3.0) == pytest.approx(0.04)
    assert dm.detection_delay(None, 3.0) == math.inf
    assert dm.isolation_correct((1,), [1]) and not dm.isolation_correct((1, 2), (1,))
    assert dm.isolation_accuracy([(1,), None, (2, 3), (0,)], [(1,), (1,), (3, 2), (1,)]) == 0.5
    assert math.isnan(dm.isolation_accuracy([], []))
    assert dm.false_alarms([0.5, 2.0, 4.0], onset=3.0) == 2
    assert dm.false_alarms([0.5, 2.0]) == 2
    assert dm.false_alarms_per_hour(2, 1800.0) == 4.0
    assert dm.false_alarm_rate_bound(0, 1.0) == pytest.approx(-math.log(0.05))  # ~3 per hour
    assert dm.false_alarm_rate_bound(0, 2.0, 0.9) == pytest.approx(math.log(10) / 2)
    assert dm.false_alarm_rate_bound(1, 1.0) == pytest.approx(4.7439, abs=1e-3)  # chi2 table
    assert dm.estimation_error([0.49, np.nan], 0.5) == pytest.approx([-0.01, np.nan], nan_ok=True)
    assert dm.realised_effectiveness([1.0, 2.0], [2.0, 4.0]) == pytest.approx(0.5)
    assert math.isnan(dm.realised_effectiveness([1.0], [0.0]))


def test_detection_describe():
    ev = Detection(3.04, (1,), "loss_of_effectiveness", (0.49,), (0.02,), ("panda_joint2",))
    assert ev.describe() == (
        "detected at 3.040 s: panda_joint2: loss_of_effectiveness, e^ = 0.49 +- 0.02"
    )
