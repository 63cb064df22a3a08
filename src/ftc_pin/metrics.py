"""Metrics of a :class:`~ftc_pin.simulate.SimulationResult`.

Definitions (applied everywhere in ftc_pin, including the Table 1 reproduction):

**Fault-tolerance time** of joint i (Table 1, "position/speed tracking"): the
time after the fault onset t_f until |z_i| <= ``position_band`` and
|z_i'| <= ``speed_band`` hold at every sample from then to the end of the run.
It is 0 when the bands are never left after the fault, and ``inf`` when they
are not re-entered for good before the end. Separate position-only and
speed-only times are available with the other band set to ``inf``.

**Torque-reconvergence time** of joint i (Table 1, "control torque"): the
reference is periodic with period P; the torque's steady profile is its last
full period in the run, extended periodically. The torque, smoothed by a centred
moving average over ``smoothing`` seconds (default 0.1 s, to look through the
switching at the control rate), reconverges
when its distance to that profile stays below ``band_fraction`` times the
profile's peak |tau_i| from then to the end. Measured from the fault onset.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .exceptions import FaultError

if TYPE_CHECKING:  # pragma: no cover
    from .simulate import SimulationResult

__all__ = [
    "DEFAULT_POSITION_BAND",
    "DEFAULT_SPEED_BAND",
    "chattering_index",
    "control_energy",
    "fault_tolerance_time",
    "max_error",
    "rms_error",
    "settling_time",
    "torque_reconvergence_time",
]

#: |z_i| band of the fault-tolerance time [rad]
DEFAULT_POSITION_BAND = 0.02
#: |z_i'| band of the fault-tolerance time [rad/s]
DEFAULT_SPEED_BAND = 0.1


def _window(result: SimulationResult, t0: float, t1: float) -> slice:
    t = result.t
    i0 = int(np.searchsorted(t, t0 - 1e-12, side="left"))
    i1 = int(np.searchsorted(t, t1 + 1e-12, side="right"))
    if i1 - i0 < 1:
        raise FaultError(f"window [{t0}, {t1}] s holds no sample (run is {t[-1]:.6g} s)")
    return slice(i0, i1)


def _last_exit(ok: np.ndarray) -> int | None:
    """Index of the first sample of the final all-True stretch, or None if the last is False."""
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return 0 if bad.size == 0 else int(bad[-1]) + 1


def settling_time(
    result: SimulationResult,
    joint: int | str,
    *,
    start: float = 0.0,
    position_band: float = DEFAULT_POSITION_BAND,
    speed_band: float = DEFAULT_SPEED_BAND,
    min_hold: float = 0.0,
) -> float:
    """Time after ``start`` [s] until joint errors enter the bands for good (inf if never).

    ``min_hold`` [s]: the final stretch inside the bands must last at least this
    long before the end of the run to count (a run that only touches the bands
    in its last samples has not recovered).
    """
    i = result.joint(joint)
    w = _window(result, start, math.inf)
    ok = (np.abs(result.z[w, i]) <= position_band) & (np.abs(result.z_dot[w, i]) <= speed_band)
    k = _last_exit(ok)
    if k is None:
        return math.inf
    t = result.t[w]
    if t[-1] - t[k] < min_hold:
        return math.inf
    return float(t[k] - t[0]) if k > 0 else 0.0


def fault_tolerance_time(
    result: SimulationResult,
    joint: int | str,
    *,
    position_band: float = DEFAULT_POSITION_BAND,
    speed_band: float = DEFAULT_SPEED_BAND,
) -> float:
    """Fault-tolerance time of a joint [s] (module docstring); raises without a fault."""
    onset = result.fault_onset
    if onset is None:
        raise FaultError("the run has no fault: a fault-tolerance time is undefined")
    return settling_time(
        result, joint, start=onset, position_band=position_band, speed_band=speed_band
    )


def _moving_average(x: np.ndarray, width: int) -> np.ndarray:
    if width <= 1:
        return x.astype(float, copy=True)
    c = np.cumsum(np.concatenate(([0.0], x)))
    out = np.empty_like(x, dtype=float)
    half = width // 2
    n = x.size
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + width - half, 0, n)
    out[:] = (c[hi] - c[lo]) / (hi - lo)
    return out


def torque_reconvergence_time(
    result: SimulationResult,
    joint: int | str,
    *,
    period: float | None = None,
    band_fraction: float = 0.1,
    smoothing: float = 0.1,
    start: float | None = None,
) -> float:
    """Torque-reconvergence time of a joint after the fault [s] (module docstring).

    Args:
        start: measure from this time [s] instead of the fault onset (a run
            without fault needs it: e.g. 0 for the convergence from the start).
        period: the reference period P [s]; the run's reference period when omitted.
        band_fraction: band as a fraction of the steady profile's peak |tau|.
        smoothing: moving-average width [s] applied before comparing.
    """
    onset = result.fault_onset if start is None else float(start)
    if onset is None:
        raise FaultError("the run has no fault: a torque-reconvergence time is undefined")
    if period is None:
        period = result.reference.period
    if not period or not math.isfinite(float(period)):
        raise FaultError("torque_reconvergence_time needs the period of a periodic reference")
    i = result.joint(joint)
    dt = result.dt
    per = int(round(float(period) / dt))
    width = max(1, int(round(smoothing / dt)))
    tau = _moving_average(result.tau_cmd[:, i], width)
    # the last `width` samples see a truncated window: leave them out
    end = tau.size - width
    if end - per < 0 or result.t[end - 1] - onset < 2 * float(period):
        raise FaultError(
            "the run must last at least two reference periods after the fault "
            "(plus the smoothing window)"
        )
    profile = tau[end - per : end]
    # align the profile with absolute time: sample k matches profile[(k - (end - per)) % per]
    idx = (np.arange(end) - (end - per)) % per
    dev = np.abs(tau[:end] - profile[idx])
    band = band_fraction * max(float(np.abs(profile).max()), 1e-12)
    i0 = int(np.searchsorted(result.t, onset - 1e-12))
    k = _last_exit(dev[i0:] <= band)
    if k is None:  # pragma: no cover - the last period matches itself
        return math.inf
    return float(result.t[i0 + k] - result.t[i0]) if k > 0 else 0.0


def rms_error(result: SimulationResult, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
    """RMS of q - q_ref per joint over [t0, t1] [rad]."""
    w = _window(result, t0, t1)
    return np.sqrt(np.mean(result.z[w] ** 2, axis=0))


def max_error(result: SimulationResult, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
    """Largest |q - q_ref| per joint over [t0, t1] [rad]."""
    w = _window(result, t0, t1)
    return np.abs(result.z[w]).max(axis=0)


def chattering_index(result: SimulationResult, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
    """Total variation of the commanded torque per second, per joint [N m / s]."""
    w = _window(result, t0, t1)
    tau = result.tau_cmd[w]
    span = max(result.t[w][-1] - result.t[w][0], result.dt)
    return np.abs(np.diff(tau, axis=0)).sum(axis=0) / span


def control_energy(result: SimulationResult, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
    """Integral of tau_cmd^2 over [t0, t1] per joint (rectangle rule, ZOH) [N^2 m^2 s]."""
    w = _window(result, t0, t1)
    return (result.tau_cmd[w] ** 2).sum(axis=0) * result.dt
