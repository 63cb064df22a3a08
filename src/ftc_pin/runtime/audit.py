"""The safety layer's rules over a whole recorded run at once (its record mode).

For a run whose commands the layer did not change, :func:`audit` gives the
trips that :meth:`SafetyLayer.filter <ftc_pin.runtime.safety.SafetyLayer.filter>`
and :meth:`~ftc_pin.runtime.safety.SafetyLayer.check_state` record period by
period (``tests/test_safety.py`` checks it), at no cost to the tick.
"""

from __future__ import annotations

import math

import numpy as np

from .safety import SafetyLayer, SafetyReport, Trip, _first_of_each

__all__ = ["audit"]


def audit(
    layer: SafetyLayer, t: np.ndarray, q: np.ndarray, v: np.ndarray, tau: np.ndarray
) -> SafetyReport:
    """The same rules over a recorded run (measured q, v and the wire torque), at once.

    For a run whose commands the layer did not change (record mode), this
    gives the trips that :meth:`filter` and :meth:`check_state` record
    period by period (``tests/test_safety.py`` checks it).
    """
    lim = layer.limits
    trips: list[Trip] = []
    N, n = tau.shape
    if layer.gain != 1.0:  # what libfranka's low-pass would have made of the wire command
        tau = _lowpass(tau, layer.held, layer.gain)

    def first(rule: str, mask: np.ndarray, values: np.ndarray, limit: np.ndarray, why):
        rows = np.flatnonzero(mask.any(axis=1))
        if rows.size:
            k = int(rows[0])
            i = int(np.flatnonzero(mask[k])[0])
            L = np.broadcast_to(limit, values.shape)[k, i]
            trips.append(
                Trip(
                    float(t[k]),
                    k,
                    rule,
                    layer.names[i],
                    float(values[k, i]),
                    float(L),
                    why(values[k, i], L),
                )
            )

    bad_rows = np.flatnonzero(~(np.isfinite(q) & np.isfinite(v)).all(axis=1))
    if bad_rows.size:
        k = int(bad_rows[0])
        trips.append(
            Trip(
                float(t[k]),
                k,
                "non_finite",
                "",
                math.nan,
                0.0,
                "the measured state is not finite",
            )
        )
    if lim.watchdog_periods is not None and N > 1:
        gap = np.diff(t) / layer.dt
        bad = np.flatnonzero(gap > lim.watchdog_periods + 0.5)
        if bad.size:
            k = int(bad[0]) + 1
            trips.append(
                Trip(
                    float(t[k]),
                    k,
                    "watchdog",
                    "",
                    float(gap[k - 1]),
                    float(lim.watchdog_periods),
                    f"{gap[k - 1]:.1f} periods since the last reading",
                )
            )
    first(
        "position_limit",
        (q < layer.lower) | (q > layer.upper),
        q,
        np.where(q < layer.lower, layer.lower, layer.upper),
        lambda x, L: f"q = {x:.4f} rad is past {L:.4f} rad (margin included)",
    )
    first(
        "velocity_limit",
        np.abs(v) > layer.vmax,
        v,
        layer.vmax,
        lambda x, L: f"|v| = {abs(x):.3f} rad/s > {L:.3f} rad/s",
    )
    clip = np.zeros((N, n), dtype=bool)
    if lim.torque != "off":
        clip = np.abs(tau) > layer.effort
        if lim.torque == "stop":
            first(
                "torque_range",
                clip,
                tau,
                layer.effort,
                lambda x, L: f"|tau| = {abs(x):.3g} N m > {L:.3g} N m",
            )
    rate = np.zeros((N, n), dtype=bool)
    if lim.torque_rate != "off" and (N > 1 or layer.held is not None):
        step = np.zeros((N, n))
        step[1:] = np.diff(tau, axis=0)
        if layer.held is not None:
            step[0] = tau[0] - layer.held
        rate = np.abs(step) > layer.max_step * (1.0 + 1e-9)
        rates = step / layer.dt
        if lim.torque_rate == "stop":
            first(
                "torque_rate",
                rate,
                rates,
                layer.max_step / layer.dt,
                lambda x, L: f"{abs(x):.3g} N m/s > {L:.3g} N m/s",
            )
        elif lim.chatter_periods is not None:
            any_row = rate.any(axis=1)
            k, count = _first_window(any_row, lim.chatter_periods, layer.chatter_need)
            if k >= 0:
                i = int(np.argmax(np.abs(step[k]) / layer.max_step))
                trips.append(
                    Trip(
                        float(t[k]),
                        k,
                        "chattering",
                        layer.names[i],
                        float(rates[k, i]),
                        float(layer.max_step[i] / layer.dt),
                        f"rate-limited in {count} of the last {lim.chatter_periods} "
                        f"periods (asked {abs(rates[k, i]):.3g} N m/s)",
                    )
                )
    return SafetyReport(lim.mode, lim, _first_of_each(trips), rate, clip, False)


def _lowpass(tau: np.ndarray, held: np.ndarray | None, gain: float) -> np.ndarray:
    """libfranka's lowpassFilter along a run, as :meth:`SafetyLayer.filter` applies it."""
    out = np.empty_like(tau)
    last = held
    for k in range(tau.shape[0]):
        out[k] = tau[k] if last is None else gain * tau[k] + (1.0 - gain) * last
        last = out[k]
    return out


def _first_window(mask: np.ndarray, window: int, need: int) -> tuple[int, int]:
    """First index where ``mask`` holds in >= ``need`` of the last ``window`` samples (or -1)."""
    c = np.cumsum(np.concatenate(([0], mask.astype(np.int64))))
    k = np.arange(mask.size)
    counts = c[k + 1] - c[np.maximum(k + 1 - window, 0)]
    hit = np.flatnonzero(mask & (counts >= need))
    if not hit.size:
        return -1, 0
    return int(hit[0]), int(counts[hit[0]])
