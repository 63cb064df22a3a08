"""The fast path gives the same bits as the reference path, kernel by kernel and run by run.

The plant's stages, the engine's fused RK4, the friction and the observer's recursion are
scalar-loop kernels (:mod:`ftc_pin._jit`): numba compiles them, and the same source runs
as plain Python without it. Each is also held to the numpy expression it replaced (the
reference path that stays in the code: the engine's general path, the observer's matched
path, one noise draw per period), with no tolerance: the same IEEE operations in the same
order give the same bits, NaN, infinities and signed zeros included.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftc_pin import (
    DimensionError,
    DisturbanceSum,
    FaultError,
    SigmoidFriction,
    SinusoidalVelocityDisturbance,
)
from ftc_pin._jit import python_function
from ftc_pin.diagnosis.observer import MomentumObserver
from ftc_pin.disturbances import GAZ_2019_PANDA_FRICTION
from ftc_pin.plant import PlantChange, franka_like, make_plant
from ftc_pin.plant.engine import PinocchioEngine
from ftc_pin.plant.integrators import joint_input, stage_input
from ftc_pin.plant.stages import Lag, Quantisation, RateLimit, Saturation, SensorNoise
from ftc_pin.plant.stages.lag import lag
from ftc_pin.plant.stages.noise import add_noise
from ftc_pin.plant.stages.quantisation import quantise
from ftc_pin.plant.stages.rate_limit import rate_limit
from ftc_pin.plant.stages.saturation import saturate
from ftc_pin.plant.stages.velocity import difference
from ftc_pin.robot.terms import DynamicsTerms, friction

#: values where a kernel and numpy could part: signed zeros, NaN, infinities, ties
SPECIAL = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 1.5, -2.5, 0.5, 1e-300])


def vectors(rng, n=16, special=0.5):
    """Random values, about ``special`` of them drawn from :data:`SPECIAL`, shuffled."""
    x = rng.normal(0.0, 3.0, n)
    pick = rng.uniform(size=n) < special
    x[pick] = rng.choice(SPECIAL, pick.sum())
    return x


def same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def same_but_nan_payload(a, b):
    """The same bits, except which NaN: with two NaN operands, which one an add returns
    is not specified (a compiler may swap a commutative operation's operands)."""
    a, b = np.asarray(a), np.asarray(b)
    na, nb = np.isnan(a), np.isnan(b)
    return bool(np.array_equal(na, nb)) and same(a[~na], b[~nb])


@pytest.mark.parametrize("seed", range(20))
@np.errstate(all="ignore")
def test_stage_kernels_equal_their_numpy_expressions(seed):
    rng = np.random.default_rng(seed)
    n = 16
    u, prev = vectors(rng), vectors(rng)
    rate, alpha, limit = np.abs(vectors(rng)), rng.uniform(0.0, 1.0, n), np.abs(vectors(rng))
    for kernel in (rate_limit, python_function(rate_limit)):
        out, flag = np.empty(n), np.empty(n, dtype=bool)
        kernel(u, prev, rate, out, flag)
        lo, hi = prev - rate, prev + rate
        assert same(out, np.clip(u, lo, hi)) and same(flag, (u < lo) | (u > hi))
    for kernel in (lag, python_function(lag)):
        out = np.empty(n)
        kernel(u, prev, alpha, out)
        assert same(out, prev + alpha * (u - prev))
    for kernel in (saturate, python_function(saturate)):
        out, over = np.full(n, 7.0), np.empty(n, dtype=bool)
        found = kernel(u, limit, out, over)
        assert same(over, np.abs(u) > limit) and found == bool(over.any())
        if found:
            assert same(out, np.clip(u, -limit, limit))
        inplace = u.copy()  # the observer wrapper clips in place
        kernel(inplace, limit, inplace, over)
        assert same(inplace, np.clip(u, -limit, limit) if found else u)
    res = np.where(rng.uniform(size=n) > 0.3, 2 * np.pi / 2**19, 0.0)
    q = rng.normal(0.0, 2.0, n)
    q[0] = 2.5 * res[0] if res[0] else q[0]  # a tie: half to even
    for kernel in (quantise, python_function(quantise)):
        out = np.empty(n)
        kernel(q, res, out)
        assert same(out, np.where(res > 0, np.round(q / np.where(res > 0, res, 1.0)) * res, q))
    filt, dt, a = vectors(rng), 1e-3, 0.47
    for kernel in (difference, python_function(difference)):
        out = np.empty(n)
        kernel(u, prev, filt, dt, a, out)
        assert same(out, filt + a * ((u - prev) / dt - filt))
    z, sigma = vectors(rng), np.abs(vectors(rng))
    for kernel in (add_noise, python_function(add_noise)):
        out = np.empty(n)
        kernel(u, z, sigma, out)
        assert same(out, u + z * sigma)


def test_the_c_library_sine_is_numpys_here():
    """The fused engine takes sin from the C library, the general path from numpy.

    They are the same function on this machine (so the paths give the same bits); a numpy
    whose SIMD sine differs by an ulp (numpy/numpy#23523) fails here, and the docs say so.
    """
    x = np.random.default_rng(0).uniform(-20.0, 20.0, 200_000)
    assert same(np.sin(x), np.array([math.sin(t) for t in x]))


NO_SIG = np.zeros((4, 9))


@pytest.mark.parametrize("seed", range(5))
@np.errstate(all="ignore")  # sin(inf) is NaN in both paths
def test_friction_and_joint_input_equal_the_general_path(seed):
    rng = np.random.default_rng(seed)
    v, tau = vectors(rng, 9), vectors(rng, 9, 0.2)
    d, c = np.abs(rng.normal(size=9)), np.abs(rng.normal(size=9))
    F = d * v + c * np.sign(v)
    for kernel in (friction, python_function(friction)):
        out = np.empty(9)
        kernel(v, d, c, out)
        assert same(out, F)
    for amp in (-1.0, 0.0, 0.2):
        for fr in (False, True):
            u = tau + amp * np.sin(v) if amp >= 0 else tau.copy()
            if fr:
                u = u - F
            for kernel in (joint_input, python_function(joint_input)):
                out = np.empty(9)
                kernel(tau, v, np.full(9, amp), NO_SIG, False, d, c, fr, out)
                assert same(out, u)
            q, vk, ak = rng.normal(size=9), rng.normal(size=9), rng.normal(size=9)
            for kernel in (stage_input, python_function(stage_input)):
                qo, vo, out = np.empty(9), np.empty(9), np.empty(9)
                kernel(
                    q, v, vk, ak, 0.3, qo, vo, tau, np.full(9, amp), NO_SIG, False, d, c, fr, out
                )
                v_stage = v + 0.3 * ak
                ref = tau + amp * np.sin(v_stage) if amp >= 0 else tau.copy()
                if fr:
                    ref = ref - (d * v_stage + c * np.sign(v_stage))
                assert same(qo, q + 0.3 * vk) and same(vo, v_stage) and same(out, ref)


@pytest.mark.parametrize("seed", range(3))
@np.errstate(all="ignore")
def test_sigmoid_friction_input_equals_the_general_path(seed):
    """The fused input with the sigmoid friction is the DisturbanceSum's, bit for bit."""
    rng = np.random.default_rng(seed)
    v, tau = vectors(rng, 9), vectors(rng, 9, 0.2)
    fric = SigmoidFriction(
        rng.uniform(0, 1.5, 9), rng.uniform(1, 20, 9), rng.uniform(-0.05, 0.05, 9)
    )
    p1, p2, p3, c0 = fric._p
    sig = np.array([p1, p2, p3, c0])
    d, c = np.abs(rng.normal(size=9)), np.abs(rng.normal(size=9))
    for amp, dist in (
        (-1.0, fric),
        (0.2, DisturbanceSum((fric, SinusoidalVelocityDisturbance(0.2)))),
    ):
        for fr in (False, True):
            u = tau + dist(0.0, v, v)
            if fr:
                u = u - (d * v + c * np.sign(v))
            for kernel in (joint_input, python_function(joint_input)):
                out = np.empty(9)
                kernel(tau, v, np.full(9, amp), sig, True, d, c, fr, out)
                assert same_but_nan_payload(out, u)


def test_sigmoid_friction_is_the_published_model():
    """Gaz et al. 2019: zero at rest, phi_1 - its rest value far forward, odd about -phi_3."""
    f = SigmoidFriction.panda()
    p1, p2, p3 = (np.array(x) for x in GAZ_2019_PANDA_FRICTION)
    assert np.all(f.torque(np.zeros(7)) == 0.0)
    c = p1 / (1 + np.exp(-p2 * p3))
    assert np.allclose(f.torque(np.full(7, 50.0)), p1 - c)
    assert np.allclose(f.torque(np.full(7, -50.0)), -c)
    v = np.linspace(-1, 1, 7)
    assert np.allclose(f.torque(v), p1 / (1 + np.exp(-p2 * (v + p3))) - c, rtol=1e-14)
    assert np.all(f(0.0, v, v) == -f.torque(v))  # the plant feels a drag


@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler"])
@pytest.mark.parametrize(
    "disturbance",
    [
        None,
        SinusoidalVelocityDisturbance(0.3),
        SinusoidalVelocityDisturbance((0.3, 0.0, 0.1, 0.2, 0.05, 0.01, 0.002)),
        SigmoidFriction.panda(),
        DisturbanceSum((SigmoidFriction.panda(), SinusoidalVelocityDisturbance(0.2))),
        DisturbanceSum(
            (SigmoidFriction.panda(), SinusoidalVelocityDisturbance((0.2, 0, 0.1, 0, 0.3, 0, 1)))
        ),
    ],
)
def test_fused_engine_equals_the_general_path(panda, integrator, disturbance):
    rng = np.random.default_rng(7)
    plant = make_plant(panda, PlantChange(damping=0.5, coulomb=0.2))  # friction on every joint
    for robot in (panda, plant):
        fused = PinocchioEngine(robot, disturbance, substeps=3, integrator=integrator)
        general = PinocchioEngine(robot, disturbance, substeps=3, integrator=integrator)
        general._fused = False
        assert fused._fused
        for _ in range(20):
            q, v, tau = rng.normal(size=7), rng.normal(size=7), rng.normal(0, 5, 7)
            v[0] = 0.0
            a = fused.advance(0.1, q, v, tau, 1e-3, None)
            b = general.advance(0.1, q, v, tau, 1e-3, None)
            assert same(a[0], b[0]) and same(a[1], b[1])


def test_observer_kernel_equals_the_matched_path(panda):
    rng = np.random.default_rng(3)
    drive = franka_like().actuators
    fast = MomentumObserver(panda, 1e-3, 40.0, drive=drive)
    slow = MomentumObserver(panda, 1e-3, 40.0, drive=drive)
    slow._plain = False
    assert fast._plain
    terms = DynamicsTerms(panda)
    for k in range(50):
        q, v, tau = rng.normal(size=7), rng.normal(size=7), rng.normal(0, 5, 7)
        shared = terms(q, v) if k % 2 else None
        assert same(fast.update(q, v, tau, terms=shared), slow.update(q, v, tau, terms=shared))
        assert same(fast.filtered_torque, slow.filtered_torque)


def test_noise_drawn_in_blocks_is_one_draw_per_period():
    qn, vn = np.full(7, 2e-5), np.full(7, 1e-3)
    st = SensorNoise(qn, vn, seed=11)
    rng = np.random.default_rng(11)
    q, v = np.linspace(-1, 1, 7), np.linspace(2, 3, 7)
    for _ in range(600):  # more than two blocks
        qa, va = st.step(0.0, q, v)
        assert same(qa, q + rng.normal(0.0, 1.0, 7) * qn)
        assert same(va, v + rng.normal(0.0, 1.0, 7) * vn)


def test_noise_of_one_signal_and_a_new_size():
    st = SensorNoise(np.zeros(3), np.full(3, 0.1), seed=2)  # velocity noise only
    rng = np.random.default_rng(2)
    q, v = np.zeros(3), np.ones(3)
    qa, va = st.step(0.0, q, v)
    assert qa is q and same(va, v + rng.normal(0.0, 1.0, 3) * 0.1)
    st = SensorNoise(np.array(1e-3), np.array(0.0), seed=2)  # one value for every joint
    assert st.step(0.0, np.zeros(3), v)[0].shape == (3,)
    assert st.step(0.0, np.zeros(5), np.ones(5))[0].shape == (5,)  # a new size: new draws


def test_a_per_joint_amplitude_of_the_wrong_length_is_refused_by_name(panda):
    """The engine falls back to the general path, whose call says what is wrong."""
    eng = PinocchioEngine(panda, SinusoidalVelocityDisturbance((0.2, 0.1)))
    assert not eng._fused
    with pytest.raises(FaultError, match="2 values for an arm of 7 joints"):
        eng.advance(0.0, np.zeros(7), np.zeros(7), np.zeros(7), 1e-3, None)


def test_per_joint_amplitudes_are_one_value_each():
    d = SinusoidalVelocityDisturbance([0.2, 0.0, 0.05])
    v = np.array([0.3, -1.0, 2.0])
    assert d.amplitude == (0.2, 0.0, 0.05) and d.bound() == 0.2
    assert same(d(0.0, v, v), np.array([0.2, 0.0, 0.05]) * np.sin(v))
    assert same(SinusoidalVelocityDisturbance(0.2)(0.0, v, v), 0.2 * np.sin(v))
    assert pickle.loads(pickle.dumps(d)) == d
    assert d(0.0, None, np.ones((4, 3))).shape == (4, 3)  # a batch of states
    with pytest.raises(FaultError, match=r"\(0.2, 0.0, 0.05\) has 3 values for an arm of 2"):
        d(0.0, None, np.ones(2))
    for bad in ([0.1, -0.1], [], [[0.1]], [0.1, math.nan], "0.2", [True, 0.2], [0.1, [0.2]]):
        with pytest.raises(FaultError, match="expected a finite value >= 0 N m, or one per joint"):
            SinusoidalVelocityDisturbance(bad)


def test_the_fused_engine_refuses_a_torque_of_the_wrong_size(panda):
    eng = PinocchioEngine(panda, SinusoidalVelocityDisturbance(0.2))
    with pytest.raises(DimensionError, match="tau"):
        eng.advance(0.0, np.zeros(7), np.zeros(7), np.zeros(3), 1e-3, None)


def test_stages_take_one_value_for_every_joint():
    u = np.array([5.0, -5.0, 0.1])
    assert same(RateLimit(np.array(1.0)).step(0.0, u), u)  # the first period passes
    assert same(Saturation(np.array(2.0)).step(0.0, u), np.array([2.0, -2.0, 0.1]))
    assert same(Lag(np.array(0.5)).step(0.0, u), u)
    assert same(Quantisation(np.array(0.3)).step(0.0, u, u)[0], np.round(u / 0.3) * 0.3)


#: one realistic run in a fresh process (its docstring says what it prints)
RUN = str(Path(__file__).with_name("realistic_run.py"))


def test_a_realistic_run_is_the_same_with_and_without_numba(compiled):
    """The whole realistic loop (law, observer, drive and sensor stages, fused RK4)."""
    out = {}
    for disable in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": disable}
        done = subprocess.run(
            [sys.executable, RUN], env=env, capture_output=True, text=True, timeout=300
        )
        assert done.returncode == 0, done.stderr
        got = json.loads(done.stdout.strip().splitlines()[-1])
        out[got["backend"]] = got["digest"]
    assert set(out) == {"numba", "python"}
    assert out["numba"] == out["python"]


@pytest.mark.parametrize("seed", range(5))
def test_the_loop_guards_decide_as_the_dot_products_did(seed):
    """_guards.below(x, b) is x @ x < b, also for NaN, infinities and overflow."""
    from ftc_pin._guards import below, both_below

    rng = np.random.default_rng(seed)
    specials = (np.nan, np.inf, -np.inf, 1e200, -0.0, 0.0)
    for _ in range(200):
        x = rng.normal(0, 10.0 ** rng.integers(-3, 8), 7)
        if rng.random() < 0.3:
            x[rng.integers(7)] = specials[rng.integers(len(specials))]
        y = rng.normal(0, 1e3, 7)
        with np.errstate(over="ignore", invalid="ignore"):
            xx, yy = x @ x, y @ y
            for bound in (1e24, 1e12, 1e2, float(xx) * 2 if np.isfinite(xx) else 1.0):
                want = bool(xx < bound)
                assert below(x, bound) == want
                assert both_below(y, bound, x, bound) == (want and bool(yy < bound))
                assert both_below(x, bound, y, bound) == (want and bool(yy < bound))


@pytest.mark.parametrize("seed", range(3))
def test_the_command_lowpass_is_numpys_expression(seed):
    """safety_kernels.lowpass is gain tau + (1 - gain) last, bit for bit."""
    from ftc_pin.runtime.safety_kernels import lowpass

    rng = np.random.default_rng(seed)
    for gain in (0.01, 0.3, 0.999, 0.4722688436205389):
        tau, last = rng.normal(0, 50, 7), rng.normal(0, 50, 7)
        tau[rng.integers(7)] = (np.nan, np.inf, -0.0)[rng.integers(3)]
        out = np.empty(7)
        lowpass(tau, last, gain, out)
        with np.errstate(invalid="ignore"):
            assert same(out, gain * tau + (1.0 - gain) * last)
