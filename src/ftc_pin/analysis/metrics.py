"""Metrics on sampled signals: pure functions of arrays, with closed-form definitions.

:class:`~ftc_pin.sim.result.SimulationResult` applies them to a run (its
methods pick the joint, the window and the fault onset); they are defined here
on plain arrays so that each can be checked on signals whose answer is known.
Definitions (used everywhere in ftc_pin, the Table 1 reproduction included):

**Settling time** from ``t[0]``: the time until the signal is inside its band
at every later sample, to the end of the run; 0 if it never leaves; ``inf``
if the last sample is outside, or if the final stretch inside lasts less than
``min_hold``. The **fault-tolerance time** of joint i (Table 1,
"position/speed tracking") is the settling time from the fault onset of
``|z_i| <= position_band and |z_i'| <= speed_band``.

**Torque-reconvergence time** (Table 1, "control torque"): the reference is
periodic with period P; the torque's steady profile is its last full period
in the run, extended periodically. The torque, smoothed by a centred moving
average of ``width`` samples (to look through the switching), reconverges
when its distance to that profile stays below ``band_fraction`` times the
profile's peak |tau| to the end. The last ``width`` samples see a truncated
window and are left out; the first ``width // 2`` see one too and give no
verdict (each sample still enters the full windows that follow them).

**RMS** and **max** error, **chattering** (total variation per second) and
**energy** (the integral of tau^2, rectangle rule under the zero-order hold).
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import FaultError

__all__ = [
    "DEFAULT_POSITION_BAND",
    "DEFAULT_SPEED_BAND",
    "chattering",
    "energy",
    "in_bands",
    "max_abs",
    "moving_average",
    "rms",
    "settling_index",
    "settling_time",
    "torque_reconvergence_time",
    "window",
]

#: |z_i| band of the fault-tolerance time [rad]
DEFAULT_POSITION_BAND = 0.02
#: |z_i'| band of the fault-tolerance time [rad/s]
DEFAULT_SPEED_BAND = 0.1


def window(t: np.ndarray, t0: float, t1: float) -> slice:
    """The samples of ``t`` inside [t0, t1] (a 1e-12 s tolerance at both ends).

    Raises:
        FaultError: the window holds no sample.
    """
    i0 = int(np.searchsorted(t, t0 - 1e-12))
    i1 = int(np.searchsorted(t, t1 + 1e-12, side="right"))
    if i1 - i0 < 1:
        raise FaultError(f"window [{t0}, {t1}] s holds no sample (run is {t[-1]:.6g} s)")
    return slice(i0, i1)


def in_bands(z: np.ndarray, z_dot: np.ndarray, position_band: float, speed_band: float):
    """|z| <= position_band and |z'| <= speed_band, sample by sample (bool array)."""
    return (np.abs(z) <= position_band) & (np.abs(z_dot) <= speed_band)


def settling_index(ok: np.ndarray) -> int | None:
    """Index of the first sample of the final all-True stretch; None if the last is False."""
    ok = np.asarray(ok, dtype=bool)
    if ok.size == 0 or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return 0 if bad.size == 0 else int(bad[-1]) + 1


def settling_time(t: np.ndarray, ok: np.ndarray, *, min_hold: float = 0.0) -> float:
    """Time from ``t[0]`` [s] until ``ok`` holds to the end (module docstring); inf if never.

    Args:
        t: sample times [s], increasing.
        ok: whether the signal is in its band at each sample.
        min_hold: the final stretch inside must last at least this long [s].
    """
    k = settling_index(ok)
    if k is None or t[-1] - t[k] < min_hold:
        return math.inf
    return float(t[k] - t[0])


def moving_average(x: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over ``width`` samples, truncated at both ends."""
    x = np.asarray(x, dtype=float)
    if width <= 1:
        return x.copy()
    c = np.concatenate(([0.0], np.cumsum(x)))
    n = x.size
    half = width // 2
    lo = np.maximum(np.arange(n) - half, 0)
    hi = np.minimum(np.arange(n) + width - half, n)
    return (c[hi] - c[lo]) / (hi - lo)


def torque_reconvergence_time(
    t: np.ndarray,
    tau: np.ndarray,
    *,
    period: float,
    start: float,
    band_fraction: float = 0.1,
    smoothing: float = 0.1,
) -> float:
    """Torque-reconvergence time after ``start`` [s] (module docstring).

    Args:
        t: sample times [s], uniform.
        tau: the torque of one joint at those samples [N m].
        period: the reference period P [s].
        start: the instant it is measured from [s] (e.g. the fault onset).
        band_fraction: band as a fraction of the steady profile's peak |tau|.
        smoothing: moving-average width [s].

    Raises:
        FaultError: the run is shorter than two periods after ``start`` plus the window.
    """
    p = math.nan if period is None else float(period)
    if not (p > 0 and math.isfinite(p)):  # also refuses NaN
        raise FaultError("torque_reconvergence_time needs the period of a periodic reference")
    dt = float(t[1] - t[0])
    per = int(round(p / dt))
    width = max(1, int(round(smoothing / dt)))
    avg = moving_average(tau, width)
    end = avg.size - width
    if end - per < 0 or t[end - 1] - start < 2 * p:
        raise FaultError(
            "the run must last at least two reference periods after the start "
            "(plus the smoothing window)"
        )
    profile = avg[end - per : end]
    # align the profile with absolute time: sample k matches profile[(k - (end - per)) % per]
    idx = (np.arange(end) - end) % per
    dev = np.abs(avg[:end] - profile[idx])
    band = band_fraction * max(float(np.abs(profile).max()), 1e-12)
    ok = dev <= band
    ok[: width // 2] = True  # truncated windows at the start as well: no verdict there
    i0 = int(np.searchsorted(t, start - 1e-12))
    return settling_time(t[i0:end], ok[i0:])


def rms(x: np.ndarray) -> np.ndarray:
    """Root mean square along the first axis."""
    return np.sqrt(np.mean(np.asarray(x, dtype=float) ** 2, axis=0))


def max_abs(x: np.ndarray) -> np.ndarray:
    """Largest |x| along the first axis."""
    return np.abs(x).max(axis=0)


def chattering(t: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Total variation of ``tau`` per second along the first axis [unit of tau / s]."""
    if len(t) < 2:
        return np.zeros(np.shape(tau)[1:])
    return np.abs(np.diff(tau, axis=0)).sum(axis=0) / float(t[-1] - t[0])


def energy(tau: np.ndarray, dt: float) -> np.ndarray:
    """Integral of tau^2 under a zero-order hold, along the first axis [unit^2 s]."""
    return (np.asarray(tau, dtype=float) ** 2).sum(axis=0) * dt
