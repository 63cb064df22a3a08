"""The metrics of ftc_pin.analysis.metrics and SimulationResult on synthetic signals whose
answer is known in closed form (the definitions are the module docstring of metrics.py).

Every expected value below is derived from the signal's formula: a settling time is the
first sample at or after the analytic crossing (so it is within one sample of it), an RMS
is a sum of sin^2 over whole periods, etc. No number is copied from a run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_pin import (
    FaultError,
    LossOfEffectiveness,
    Ramp,
    SimulationResult,
    Sinusoid,
    Step,
    StuckActuator,
    load_robot,
)
from ftc_pin.analysis import metrics as m

# --------------------------------------------------------------------------- helpers

DT = 1e-3


def grid(duration: float, dt: float = DT, t0: float = 0.0) -> np.ndarray:
    """Sample times t0 + k dt, k = 0..N, as the simulator makes them."""
    return t0 + np.arange(int(round(duration / dt)) + 1) * dt


def first_at_or_after(t: np.ndarray, t_star: float) -> float:
    """The first sample time >= t_star: a settling time measured on samples."""
    return float(t[np.searchsorted(t, t_star)])


@pytest.fixture(scope="module")
def robot():
    return load_robot("two_link")


def make_result(robot, t, *, z, z_dot, tau=None, faults=(), reference=None):
    """A SimulationResult built by hand: q = q_ref + z, v = v_ref + z_dot (both joints)."""
    reference = Sinusoid.paper() if reference is None else reference
    qr, vr, ar = (np.ascontiguousarray(x) for x in reference.sample(t))
    n = t.size
    tau = np.zeros((n, 2)) if tau is None else tau
    return SimulationResult(
        robot=robot,
        t=t,
        q=qr + z,
        v=vr + z_dot,
        q_ref=qr,
        v_ref=vr,
        a_ref=ar,
        tau_cmd=tau,
        tau_applied=tau.copy(),
        fault_active=np.zeros((n, 2), dtype=bool),
        faults=tuple(faults),
        controller_states={},
        dt=float(t[1] - t[0]),
        substeps=1,
        integrator="rk4",
        reference=reference,
    )


# --------------------------------------------------------------------------- window


def test_window_includes_both_ends():
    t = grid(1.0, 0.125)  # exact binary samples 0, 0.125, ..., 1
    assert m.window(t, 0.25, 0.5) == slice(2, 5)  # 0.25, 0.375, 0.5
    assert m.window(t, 0.0, math.inf) == slice(0, t.size)
    assert m.window(t, 0.3, 0.4) == slice(3, 4)  # only 0.375
    assert m.window(t, 1.0, 1.0) == slice(8, 9)  # a single sample is a window
    assert m.window(t, -1.0, 0.0) == slice(0, 1)


def test_window_tolerance_is_1e_12_s_at_both_ends():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert m.window(t, 1.0 + 0.5e-12, 2.0 - 0.5e-12) == slice(1, 3)
    assert m.window(t, 1.0 + 2e-12, 3.0) == slice(2, 4)
    assert m.window(t, 0.0, 2.0 - 2e-12) == slice(0, 2)
    # a sample lying exactly at t1 + 1e-12 is still inside the tolerance
    t = np.array([0.0, 1e-12, 1.0])
    assert m.window(t, 0.0, 0.0) == slice(0, 2)


@pytest.mark.parametrize("t0, t1", [(0.26, 0.37), (2.0, 3.0), (-3.0, -1.0), (0.5, 0.25)])
def test_empty_window_raises(t0, t1):
    t = grid(1.0, 0.25)
    with pytest.raises(FaultError, match=r"window \[.*\] s holds no sample \(run is 1 s\)"):
        m.window(t, t0, t1)


# --------------------------------------------------------------------------- in_bands


def test_in_bands_is_inclusive_symmetric_and_needs_both():
    pb, sb = 0.02, 0.1
    z = np.array([0.02, -0.02, 0.0200001, -0.0200001, 0.0, 0.0, 0.0, 0.0])
    zd = np.array([0.0, 0.0, 0.0, 0.0, 0.1, -0.1, 0.1000001, -0.1000001])
    np.testing.assert_array_equal(
        m.in_bands(z, zd, pb, sb), [True, True, False, False, True, True, False, False]
    )
    # position inside and speed outside (or the reverse) is outside
    assert not m.in_bands(np.array([0.0]), np.array([1.0]), pb, sb)[0]
    assert not m.in_bands(np.array([1.0]), np.array([0.0]), pb, sb)[0]
    assert m.in_bands(np.array([5.0]), np.array([5.0]), math.inf, math.inf)[0]


# --------------------------------------------------------------------------- settling_index


@pytest.mark.parametrize(
    "ok, expected",
    [
        ([], None),
        ([False], None),
        ([True], 0),
        ([True, True, True], 0),
        ([True, True, False], None),
        ([False, True, True], 1),
        ([True, False, True, True], 2),
        ([False, False, False, True], 3),
        ([1, 0, 1, 1], 2),  # any truthy array is read as bool
        (np.array([2.0, 0.0, 3.0]), 2),
    ],
)
def test_settling_index(ok, expected):
    assert m.settling_index(ok) == expected


# --------------------------------------------------------------------------- settling_time


@pytest.mark.parametrize("tau, A, band", [(0.5, 1.0, 0.02), (0.2, 0.3, 0.01), (1.0, 2.0, 0.1)])
def test_settling_time_of_an_exponential(tau, A, band):
    """z = A exp(-t/tau) enters |z| <= b at tau ln(A/b) and stays: the first sample after."""
    t = grid(5.0)
    z = A * np.exp(-t / tau)
    t_star = tau * math.log(A / band)
    ts = m.settling_time(t, np.abs(z) <= band)
    assert t_star <= ts < t_star + DT
    assert ts == first_at_or_after(t, t_star)


def test_settling_time_is_measured_from_the_first_sample():
    """On a run starting at t0, the same signal gives the same time (not t0 + time)."""
    t = grid(5.0, t0=3.0)
    z = np.exp(-(t - 3.0) / 0.5)
    ts = m.settling_time(t, np.abs(z) <= 0.02)
    t_star = 0.5 * math.log(50.0)
    assert t_star - 1e-9 <= ts < t_star + DT + 1e-9


def test_signal_that_leaves_the_band_again_settles_after_its_last_exit():
    t = grid(4.0)
    z = np.exp(-t / 0.2)  # inside |z| <= 0.02 from 0.2 ln 50 = 0.78 s
    bump = (t >= 2.0) & (t < 2.5)  # then out again on [2, 2.5)
    z[bump] = 0.05
    ok = np.abs(z) <= 0.02
    assert m.settling_time(t, ok) == t[np.flatnonzero(bump)[-1] + 1] == pytest.approx(2.5)
    # a band that holds everything: 0 (never leaves)
    assert m.settling_time(t, np.abs(z) <= 1.0) == 0.0
    # last sample outside: never settles
    z[-1] = 1.0
    assert m.settling_time(t, np.abs(z) <= 0.02) == math.inf


def test_min_hold_just_above_and_below_the_final_stretch():
    t = grid(10.0, 0.25)  # exact binary times
    ok = t >= 6.0  # final stretch [6, 10]: 4 s long
    assert m.settling_time(t, ok) == 6.0  # default min_hold = 0
    assert m.settling_time(t, ok, min_hold=4.0 - 0.125) == 6.0
    assert m.settling_time(t, ok, min_hold=4.0) == 6.0  # exactly the stretch: counts
    assert m.settling_time(t, ok, min_hold=4.0 + 0.125) == math.inf
    # a stretch of a single last sample lasts 0 s
    ok = t >= 10.0
    assert m.settling_time(t, ok) == 10.0
    assert m.settling_time(t, ok, min_hold=1e-9) == math.inf
    assert m.settling_time(t, np.zeros(t.size, dtype=bool)) == math.inf


# --------------------------------------------------------------------------- moving_average


def centred_average(x, width):
    """The definition: mean of x[k - width//2 : k - width//2 + width], cut to the array."""
    n, half = len(x), width // 2
    return np.array([np.mean(x[max(0, k - half) : min(n, k - half + width)]) for k in range(n)])


@pytest.mark.parametrize("width", [2, 3, 4, 7, 10, 25, 40])
def test_moving_average_is_the_centred_truncated_mean(rng, width):
    x = rng.normal(size=25)
    np.testing.assert_allclose(m.moving_average(x, width), centred_average(x, width), rtol=1e-12)


def test_moving_average_of_a_line():
    """Odd width 2h+1: the mean of a line is the line away from the edges; edge truncation."""
    x = np.arange(20.0)
    out = m.moving_average(x, 5)
    np.testing.assert_allclose(out[2:-2], x[2:-2], rtol=1e-14)
    assert out[0] == pytest.approx(1.0)  # mean of 0, 1, 2
    assert out[-1] == pytest.approx(18.0)  # mean of 17, 18, 19
    # even width 2h: the window is [k - h, k + h), the mean is k - 1/2
    np.testing.assert_allclose(m.moving_average(x, 4)[2:-2], x[2:-2] - 0.5, rtol=1e-14)


@pytest.mark.parametrize("width", [1, 0, -3])
def test_moving_average_width_one_or_less_is_an_exact_float_copy(width):
    # 1e16 + 1 - 1e16 is 0 in floating point: a cumulative-sum average would lose the 1
    x = np.array([1e16, 1.0, -1e16, 3.0])
    out = m.moving_average(x, width)
    np.testing.assert_array_equal(out, x)
    assert out is not x
    ints = m.moving_average([1, 2, 3], width)
    assert ints.dtype == np.float64
    np.testing.assert_array_equal(ints, [1.0, 2.0, 3.0])


# --------------------------------------------------------------------------- torque

PERIOD_MESSAGE = "torque_reconvergence_time needs the period of a periodic reference"
SHORT_MESSAGE = (
    r"the run must last at least two reference periods after the start "
    r"\(plus the smoothing window\)"
)


def periodic_torque(t, period, amplitude=10.0):
    return amplitude * np.sin(2.0 * math.pi * t / period)


def test_torque_reconverges_after_a_step_deviation_ends():
    """tau = P(t) + D for t < t_c, P periodic: the smoothed deviation is D m / w, m the
    samples of the window before t_c; with D > band w it is in the band exactly when the
    window holds no sample before t_c, i.e. from sample k_c + w//2 on."""
    t = grid(7.3)  # end = N + 1 - w is not a multiple of half a period (tests the phase)
    period, start, k_c = 2.0, 1.0, 3000  # t_c = 3 s
    tau = periodic_torque(t, period)
    tau[:k_c] += 1000.0
    w = 100  # default smoothing 0.1 s
    got = m.torque_reconvergence_time(t, tau, period=period, start=start)
    assert got == t[k_c + w // 2] - t[1000] == pytest.approx(2.05)


def test_torque_reconvergence_with_inexact_period_and_window():
    """0.7 / 1e-3 and 0.35 / 1e-3 are 699.99.. and 349.99.. in floating point: the period
    and the window are rounded (700, 350 samples), not truncated."""
    t = grid(6.0)
    period, k_c = 0.7, 2500
    tau = periodic_torque(t, period)
    tau[:k_c] -= 1000.0
    got = m.torque_reconvergence_time(t, tau, period=period, start=0.0, smoothing=0.35)
    assert got == t[k_c + 350 // 2]


def test_torque_reconvergence_on_a_shifted_time_axis():
    """dt is read from t[1] - t[0], not from t[1]."""
    t = grid(7.3, t0=5.0)
    tau = periodic_torque(t - 5.0, 2.0)
    tau[:3000] += 1000.0
    got = m.torque_reconvergence_time(t, tau, period=2.0, start=t[1000])
    assert got == pytest.approx(2.05, abs=1e-9)


def test_torque_without_smoothing_reconverges_at_the_first_clean_sample():
    t = grid(7.0)
    tau = periodic_torque(t, 2.0)
    tau[:2345] += 50.0
    got = m.torque_reconvergence_time(t, tau, period=2.0, start=0.5, smoothing=0.0)
    assert got == t[2345] - t[500]
    got = m.torque_reconvergence_time(t, tau, period=2.0, start=0.5, smoothing=1e-3)
    assert got == t[2345] - t[500]


def test_torque_band_is_inclusive_and_scaled_by_the_profile_peak():
    """Integer torques, peak 10, band 0.1 x 10 = 1 exactly: a deviation of exactly 1 is
    inside; 1.5 is outside (and inside a band of 0.2 x 10 = 2)."""
    dt = 0.125
    t = grid(10.0, dt)
    profile = np.array([0.0, 5.0, 10.0, 5.0, 0.0, -5.0, -10.0, -5.0])  # period 1 s
    tau = profile[np.arange(t.size) % 8]
    on = tau.copy()
    on[t < 4.0] += 1.0
    assert m.torque_reconvergence_time(t, on, period=1.0, start=0.0, smoothing=0.0) == 0.0
    off = tau.copy()
    off[t < 4.0] += 1.5
    assert m.torque_reconvergence_time(t, off, period=1.0, start=0.0, smoothing=0.0) == 4.0
    got = m.torque_reconvergence_time(
        t, off, period=1.0, start=0.0, smoothing=0.0, band_fraction=0.2
    )
    assert got == 0.0


def test_torque_that_converges_to_zero_uses_a_tiny_band():
    """A zero steady profile: the band is band_fraction x 1e-12, so any deviation counts."""
    t = grid(6.0)
    tau = np.zeros(t.size)
    tau[:1500] = 1e-3
    got = m.torque_reconvergence_time(t, tau, period=2.0, start=0.0, smoothing=0.0)
    assert got == t[1500]


@pytest.mark.parametrize("start", [0.0, 0.01, 0.049, 0.05, 1.0])
def test_a_periodic_torque_has_reconverged_from_any_start(start):
    """Its distance to its own steady profile is 0 everywhere: 0, from the first samples on
    too, although their smoothing window is truncated (metrics.py used to count those
    samples as out of the band: 34 ms for this signal from start = 0)."""
    t = grid(6.0)
    assert m.torque_reconvergence_time(t, periodic_torque(t, 0.5), period=0.5, start=start) == 0


def test_torque_measured_after_it_has_reconverged_is_zero():
    t = grid(8.0)
    tau = periodic_torque(t, 2.0)
    tau[:1000] += 100.0
    assert m.torque_reconvergence_time(t, tau, period=2.0, start=2.0) == 0.0


@pytest.mark.parametrize("period", [None, 0.0, -2.0, math.nan, math.inf])
def test_torque_needs_a_positive_finite_period(period):
    t = grid(8.0)
    with pytest.raises(FaultError, match=f"^{PERIOD_MESSAGE}$"):
        m.torque_reconvergence_time(t, np.ones(t.size), period=period, start=0.0)


def test_torque_accepts_a_period_below_one_second():
    t = grid(3.0)
    tau = periodic_torque(t, 0.5)
    assert m.torque_reconvergence_time(t, tau, period=0.5, start=0.0) == 0.0


def test_torque_needs_two_periods_after_the_start_plus_the_window():
    """dt = 1/8 s, period 1 s, window 2 samples: the last usable sample is N - 2, which
    must be >= start + 2 periods."""
    dt, period = 0.125, 1.0
    ok_t = np.arange(19) * dt  # end - 1 = 16: t = 2.0 = start + 2 P exactly
    tau = np.ones(ok_t.size)
    assert m.torque_reconvergence_time(ok_t, tau, period=period, start=0.0, smoothing=0.25) == 0
    short = ok_t[:-1]
    with pytest.raises(FaultError, match=f"^{SHORT_MESSAGE}$"):
        m.torque_reconvergence_time(short, tau[:-1], period=period, start=0.0, smoothing=0.25)


def test_torque_needs_one_full_period_for_the_profile():
    """With a start before the run, the run still needs one period for the steady profile:
    exactly one period (plus the window) is enough, one sample less is not."""
    dt, period = 0.125, 1.0
    t = np.arange(10) * dt  # 10 samples, window 2: end = 8 = one period
    tau = np.ones(t.size)
    assert m.torque_reconvergence_time(t, tau, period=period, start=-5.0, smoothing=0.25) == 0
    with pytest.raises(FaultError, match=f"^{SHORT_MESSAGE}$"):
        m.torque_reconvergence_time(t[:-1], tau[:-1], period=period, start=-5.0, smoothing=0.25)


# --------------------------------------------------------------------------- rms, max


def test_rms_of_sines_over_whole_periods():
    """sum of sin^2 over N samples of whole periods is N / 2: RMS = A / sqrt(2)."""
    t = np.arange(2000) * DT  # 2 s: two periods of 1 Hz, four of 2 Hz
    x = np.column_stack((3.0 * np.sin(2 * math.pi * t), 0.5 * np.sin(4 * math.pi * t + 1.0)))
    np.testing.assert_allclose(m.rms(x), [3.0 / math.sqrt(2), 0.5 / math.sqrt(2)], rtol=1e-12)
    np.testing.assert_allclose(m.rms(np.full((7, 1), -2.0)), [2.0], rtol=1e-15)
    # computed in floating point: int8 squares would overflow
    assert m.rms(np.array([100, -100], dtype=np.int8)) == 100.0


def test_max_abs_takes_the_largest_magnitude_per_column():
    x = np.array([[1.0, -0.5], [-3.0, 0.25], [2.0, 0.4]])
    np.testing.assert_array_equal(m.max_abs(x), [3.0, 0.5])


# --------------------------------------------------------------------------- chattering


def test_chattering_of_a_square_wave():
    """+-a switching every p samples: each switch varies by 2a, M switches over the span."""
    a, p, n = 4.0, 10, 101  # 100 intervals of dt
    k = np.arange(n)
    sq = np.where((k // p) % 2 == 0, a, -a)
    switches = np.count_nonzero(np.diff(sq))
    assert switches == (n - 1) // p
    t = np.arange(n) * DT
    tau = np.column_stack((sq, 0.5 * sq, np.zeros(n)))
    span = t[-1] - t[0]
    np.testing.assert_allclose(
        m.chattering(t, tau), [2 * a * switches / span, a * switches / span, 0.0], rtol=1e-12
    )
    # a ramp varies by its total rise
    ramp = np.linspace(0.0, 3.0, n)[:, None]
    np.testing.assert_allclose(m.chattering(t + 7.0, ramp), [3.0 / span], rtol=1e-9)


def test_chattering_on_two_samples_and_on_one():
    t = np.array([0.0, 0.5])
    np.testing.assert_allclose(m.chattering(t, np.array([[0.0, 1.0], [1.0, -1.0]])), [2.0, 4.0])
    one = m.chattering(np.array([0.3]), np.array([[5.0, 6.0]]))
    assert one.shape == (2,)
    np.testing.assert_array_equal(one, 0.0)
    none = m.chattering(np.array([]), np.zeros((0, 3)))
    np.testing.assert_array_equal(none, np.zeros(3))


# --------------------------------------------------------------------------- energy


def test_energy_of_a_constant():
    """N samples of c held dt each: N c^2 dt."""
    tau = np.column_stack((np.full(400, 3.0), np.full(400, -0.5)))
    np.testing.assert_allclose(m.energy(tau, 0.25), [400 * 9.0 * 0.25, 400 * 0.25 * 0.25])
    assert m.energy(np.array([100, 100], dtype=np.int8), 1.0) == 20000.0


# =========================================================================== SimulationResult


def exponential_error(t, onset, amplitude, tau):
    """z = 0 before the onset, A exp(-(t - onset) / tau) after; z' its derivative."""
    s = np.clip(t - onset, 0.0, None)
    z = np.where(t >= onset, amplitude * np.exp(-s / tau), 0.0)
    zd = np.where(t >= onset, -amplitude / tau * np.exp(-s / tau), 0.0)
    return z, zd


@pytest.mark.parametrize("tau", [0.5, 0.1])
def test_result_settling_time_respects_both_bands(robot, tau):
    """|z| <= 0.02 from tau ln(A / 0.02); |z'| <= 0.1 from tau ln(A / (0.1 tau)). With
    tau = 0.5 the position band is the later one, with tau = 0.1 the speed band."""
    t = grid(5.0)
    A = 1.0
    z1, zd1 = exponential_error(t, 0.0, A, tau)
    z = np.column_stack((np.zeros_like(t), z1))
    zd = np.column_stack((np.zeros_like(t), zd1))
    res = make_result(robot, t, z=z, z_dot=zd)
    t_pos = tau * math.log(A / 0.02)
    t_spd = tau * math.log(A / (0.1 * tau))
    expected = max(t_pos, t_spd)
    got = res.settling_time(1)
    assert expected - 1e-9 <= got < expected + DT + 1e-9
    assert res.settling_time("joint2") == got
    assert res.settling_time(1, speed_band=math.inf) == pytest.approx(t_pos, abs=DT)
    assert res.settling_time(1, position_band=math.inf) == pytest.approx(t_spd, abs=DT)
    assert res.settling_time(0) == 0.0  # joint 1 never leaves


def test_result_speed_band_violated_while_position_band_is_not(robot):
    """z = a sin(w t) on [0, T0) with a = 0.01 < 0.02 but a w = 0.2 > 0.1, then 0."""
    t = grid(3.0)
    a, w = 0.01, 20.0
    T0 = 10 * math.pi / w  # 1.5708 s, a whole number of half periods
    on = t < T0
    z1 = np.where(on, a * np.sin(w * t), 0.0)
    zd1 = np.where(on, a * w * np.cos(w * t), 0.0)  # |z'| = 0.2 just before T0
    res = make_result(
        robot, t, z=np.column_stack((z1, z1)), z_dot=np.column_stack((zd1, np.zeros_like(t)))
    )
    assert res.settling_time(0, speed_band=math.inf) == 0.0  # position alone: never out
    assert res.settling_time(0) == first_at_or_after(t, T0)  # the speed band decides
    assert res.settling_time(0, speed_band=0.3) == 0.0  # a speed band above a w
    assert res.settling_time(1) == 0.0  # same position error, no speed error


def test_result_settling_time_from_a_start(robot):
    t = grid(4.0)
    z1, zd1 = exponential_error(t, 1.0, 1.0, 0.5)
    z1[t < 1.0] = 1.0  # out of the band before the start: not counted from the start
    res = make_result(robot, t, z=np.column_stack((z1, z1)), z_dot=np.column_stack((zd1, zd1)))
    t_star = 0.5 * math.log(50.0)
    got = res.settling_time(0, start=1.0)
    assert t_star - 1e-9 <= got < t_star + DT + 1e-9
    assert res.settling_time(0, start=0.0) == pytest.approx(1.0 + got, abs=1e-9)


def test_result_fault_tolerance_time_from_the_earliest_onset(robot):
    """Two faults with onsets 2.0 s (step) and 1.5 s (ramp): measured from 1.5 s."""
    t = grid(6.0)
    onset, A, tau = 1.5, 0.5, 0.4
    z1, zd1 = exponential_error(t, onset, A, tau)
    z0 = np.where(t < onset, 0.3, 0.0)  # joint 1 out of its band only before the fault
    faults = [
        LossOfEffectiveness("joint2", schedule=Step(2.0), factor=0.5),
        StuckActuator("joint1", schedule=Ramp(1.5, 1.0), value=0.0),
    ]
    res = make_result(
        robot,
        t,
        z=np.column_stack((z0, z1)),
        z_dot=np.column_stack((np.zeros_like(t), zd1)),
        faults=faults,
    )
    assert res.fault_onset == 1.5
    expected = max(tau * math.log(A / 0.02), tau * math.log(A / (0.1 * tau)))
    got = res.fault_tolerance_time("joint2")
    assert expected - 1e-9 <= got < expected + DT + 1e-9
    assert res.fault_tolerance_time(0) == 0.0
    # wider bands, passed through
    assert res.fault_tolerance_time(1, position_band=0.05, speed_band=1.0) == pytest.approx(
        max(tau * math.log(A / 0.05), tau * math.log(A / (1.0 * tau))), abs=DT
    )
    # min_hold: the final stretch lasts 6 - (1.5 + got) s
    stretch = 6.0 - (onset + got)
    assert res.fault_tolerance_time(1, min_hold=stretch - DT / 2) == got
    assert res.fault_tolerance_time(1, min_hold=stretch + DT / 2) == math.inf
    assert res.settling_time(1, start=onset, min_hold=stretch + DT / 2) == math.inf


def test_result_without_fault_has_no_fault_times(robot):
    t = grid(5.0)
    res = make_result(robot, t, z=np.zeros((t.size, 2)), z_dot=np.zeros((t.size, 2)))
    assert res.fault_onset is None and res.faulted_joints() == ()
    with pytest.raises(FaultError, match="no fault: a fault-tolerance time is undefined"):
        res.fault_tolerance_time(0)
    with pytest.raises(FaultError, match="no fault: a torque-reconvergence time is undefined"):
        res.torque_reconvergence_time(0)


def test_result_torque_reconvergence_uses_the_reference_period_and_the_onset(robot):
    """Reference period 2 s (Sinusoid.paper()); joint 2's torque = 10 sin(pi t) + 1000 on
    [0, 4 s); fault at 2 s: reconverged from sample 4000 + 50 (window 100), 2.05 s after."""
    t = grid(9.0)
    tau = np.zeros((t.size, 2))
    tau[:, 1] = periodic_torque(t, 2.0)
    tau[:4000, 1] += 1000.0
    tau[:, 0] = periodic_torque(t, 2.0, 3.0)  # joint 1 is periodic throughout
    res = make_result(
        robot,
        t,
        z=np.zeros((t.size, 2)),
        z_dot=np.zeros((t.size, 2)),
        tau=tau,
        faults=[LossOfEffectiveness("joint2", schedule=Step(2.0), factor=0.5)],
    )
    assert res.reference.period == 2.0
    assert res.torque_reconvergence_time("joint2") == t[4050] - t[2000]
    assert res.torque_reconvergence_time(0) == 0.0
    # start overrides the onset; smoothing and band are passed through
    assert res.torque_reconvergence_time(1, start=1.0) == t[4050] - t[1000]
    assert res.torque_reconvergence_time(1, smoothing=0.0) == t[4000] - t[2000]
    # a wrong period (0.5 s, which 10 sin(pi t) does not have) never reconverges
    assert res.torque_reconvergence_time(1, period=0.5) > 2.05
    # a huge band holds the step deviation too
    assert res.torque_reconvergence_time(1, band_fraction=1000.0) == 0.0


def test_result_torque_reconvergence_without_start_or_period(robot):
    t = grid(6.0)
    flat = Sinusoid(0.0, 0.0, n=2)  # not periodic: period None
    res = make_result(
        robot, t, z=np.zeros((t.size, 2)), z_dot=np.zeros((t.size, 2)), reference=flat
    )
    assert flat.period is None
    with pytest.raises(FaultError, match=f"^{PERIOD_MESSAGE}$"):
        res.torque_reconvergence_time(0, start=0.0)
    assert res.torque_reconvergence_time(0, start=0.0, period=2.0) == 0.0


def test_result_rms_max_chattering_energy_over_windows(robot):
    """z_i = A_i sin(pi t + pi/4): over [0, 2k] the N + 1 samples hold whole periods plus
    one sample where sin^2 = 1/2, so the mean of sin^2 is exactly 1/2: RMS = A / sqrt 2."""
    t = grid(6.0)
    s = np.sin(math.pi * t + math.pi / 4)
    z = np.column_stack((0.3 * s, 0.1 * s))
    z[t > 4.0, 0] += 1.0  # only after 4 s
    k = np.arange(t.size)
    sq = np.where((k // 250) % 2 == 0, 2.0, -2.0)  # switches every 0.25 s
    tau = np.column_stack((sq, np.full(t.size, 3.0)))
    res = make_result(robot, t, z=z, z_dot=np.zeros_like(z), tau=tau)
    np.testing.assert_allclose(
        res.rms_error(0.0, 4.0), [0.3 / math.sqrt(2), 0.1 / math.sqrt(2)], rtol=1e-12
    )
    np.testing.assert_allclose(res.rms_error(2.0, 4.0), res.rms_error(0.0, 4.0), rtol=1e-12)
    assert res.rms_error()[0] > 0.3  # the whole run includes the offset after 4 s
    np.testing.assert_allclose(res.max_error(0.0, 4.0), [0.3, 0.1], rtol=1e-6)
    assert res.max_error()[0] == pytest.approx(1.3, rel=1e-6)
    # chattering: 2 x 2 N m per switch, 8 switches in [0, 2] s (at 0.25, 0.5, ..., 2.0)
    np.testing.assert_allclose(res.chattering_index(0.0, 2.0), [4.0 * 8 / 2.0, 0.0])
    np.testing.assert_allclose(res.chattering_index(), [4.0 * 24 / 6.0, 0.0])
    assert res.window(1.0, 2.0) == slice(1000, 2001)
    # energy: the samples held over [t0, t1), each for dt
    np.testing.assert_allclose(res.control_energy(1.0, 2.0), [1000 * 4.0 * DT, 1000 * 9.0 * DT])


def test_result_energy_of_a_constant_is_c2_times_the_duration(robot):
    """Under the zero-order hold a constant c over [t0, t1] has energy c^2 (t1 - t0)."""
    t = grid(2.0, 0.125)
    tau = np.full((t.size, 2), 3.0)
    res = make_result(robot, t, z=np.zeros((t.size, 2)), z_dot=np.zeros((t.size, 2)), tau=tau)
    np.testing.assert_allclose(res.control_energy(0.5, 1.5), [9.0, 9.0])


def test_chattering_of_two_samples_is_their_change_over_their_span():
    t = np.array([0.0, 0.5])
    tau = np.array([[1.0, -2.0], [2.0, 2.0]])
    np.testing.assert_allclose(m.chattering(t, tau), [2.0, 8.0])
    np.testing.assert_array_equal(m.chattering(t[:1], tau[:1]), [0.0, 0.0])
