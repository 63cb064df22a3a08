"""The paper's claims on the bundled arm with the documented gains, and the same law on the
7-DOF Panda. These are the slowest tests of the suite (about 10 s each)."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_pin import (
    AdaptiveDSMC,
    DSMCGains,
    LossOfEffectiveness,
    Sinusoid,
    SinusoidalVelocityDisturbance,
    Step,
    simulate,
)
from ftc_pin.analysis.metrics import DEFAULT_POSITION_BAND, DEFAULT_SPEED_BAND
from ftc_pin.studies.paper.cases import TABLE1_CLAIMS
from ftc_pin.studies.paper.reproduce import ReproductionSettings, evaluate, run_paper_case

SETTINGS = ReproductionSettings()  # dt = 1e-4 s, the reproduction's step


@pytest.fixture(scope="module")
def case4():
    return run_paper_case(4, DSMCGains.two_link_tuned(), SETTINGS)


def test_documented_gains_meet_table1_case4(case4):
    """Case 4 (both links faulted at 10 s) holds the claims of both links' columns."""
    out = evaluate(case4, 4, "documented", SETTINGS)
    for j in (0, 1):
        for claim, measured in zip(TABLE1_CLAIMS[4][j], out.times[j]):
            assert measured <= claim, (j, claim, measured)


def test_documented_gains_track_before_the_fault(case4):
    """Case 1's claim on the first 10 s (identical in every case): tracking within 5 s."""
    k = (case4.t >= 5.0) & (case4.t < 10.0)
    assert np.abs(case4.z[k]).max() <= DEFAULT_POSITION_BAND
    assert np.abs(case4.z_dot[k]).max() <= DEFAULT_SPEED_BAND
    # the fault does knock link 2 out of its band: the claim is not vacuous
    assert np.abs(case4.z[case4.t > 10.0, 1]).max() > DEFAULT_POSITION_BAND


def test_printed_gains_do_not_track():
    """The printed gains (l = 0.001) miss case 1's claim, tracking within 5 s (NOTES.md): on
    the sliding surface z' = -l z decays with a time constant of 1/l = 1000 s."""
    res = run_paper_case(1, DSMCGains.paper(), ReproductionSettings(dt=1e-3), duration=10.0)
    assert res.max_error(5.0, 10.0).max() > DEFAULT_POSITION_BAND
    assert np.isinf(res.settling_time(0, start=0.0, speed_band=np.inf))


PANDA_HOME = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])


def test_paper_law_on_panda_recovers_from_half_effectiveness_on_joint2(panda):
    """The paper's scalar law on the 7-DOF Panda at a 50 kHz control rate (dt = 2e-5 s).

    Reference: 0.2 rad, 0.25 Hz sinusoids about a home pose; disturbance 0.2 sin(q');
    e = 0.5 on panda_joint2 from 1 s. Band: |z_i| <= 0.02 rad on every joint from 1.9 s
    after the fault to the end (3 s). At 1 kHz this law diverges (the Panda issue's work).
    """
    dt = 2e-5
    ref = Sinusoid(amplitude=0.2, frequency=0.25, offset=PANDA_HOME, n=7)
    ctrl = AdaptiveDSMC(panda, DSMCGains.two_link_tuned(), dt)
    res = simulate(
        panda,
        ctrl,
        ref,
        duration=3.0,
        dt=dt,
        faults=[LossOfEffectiveness("panda_joint2", schedule=Step(1.0), factor=0.5)],
        disturbance=SinusoidalVelocityDisturbance(0.2),
        q0=PANDA_HOME,
        v0=ref.evaluate(0.0)[1],
    )
    band = 0.02  # the band of the docstring
    assert res.max_error(0.5, 1.0).max() <= band  # tracks before the fault
    assert res.max_error(1.0, 2.0)[1] > band  # the fault bites: the recovery is not vacuous
    assert res.max_error(2.9, 3.0).max() <= band  # and is recovered
    xi = res.controller_states["xi_hat"]
    assert xi[-1] > xi[np.searchsorted(res.t, 1.0)]  # through the fault estimate


def test_documented_gains_track_without_fault_or_disturbance(two_link):
    """No fault, no disturbance: |z| <= 0.02 rad and |z'| <= 0.1 rad/s from 3 s to 6 s."""
    dt = 1e-4
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), dt)
    res = simulate(two_link, ctrl, Sinusoid.paper(), duration=6.0, dt=dt)
    k = res.t >= 3.0
    assert np.abs(res.z[k]).max() <= DEFAULT_POSITION_BAND
    assert np.abs(res.z_dot[k]).max() <= DEFAULT_SPEED_BAND
    # it did start off the reference (q'(0) = 0, q_d'(0) != 0): the claim is not vacuous
    assert np.abs(res.z[res.t < 1.0]).max() > DEFAULT_POSITION_BAND
