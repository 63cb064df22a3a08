"""The safety layer's per-period arithmetic as two scalar loops (compiled with numba if present).

:class:`~ftc_pin.runtime.safety.SafetyLayer` calls them once per period; the
rules, their trips and their records stay in Python. One source runs compiled
or as plain Python (:mod:`ftc_pin._jit`).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit

__all__ = ["check_state", "filter_command", "lowpass"]


@jit
def check_state(
    q: np.ndarray, v: np.ndarray, lower: np.ndarray, upper: np.ndarray, vmax: np.ndarray
) -> tuple[int, int, int]:
    """(non-finite, first joint past a position limit, first joint past its speed); -1: none."""
    bad, pos, vel = -1, -1, -1
    for i in range(q.shape[0]):
        if not (math.isfinite(q[i]) and math.isfinite(v[i])):
            if bad < 0:
                bad = i
            continue
        if pos < 0 and (q[i] < lower[i] or q[i] > upper[i]):
            pos = i
        if vel < 0 and abs(v[i]) > vmax[i]:
            vel = i
    return bad, pos, vel


@jit
def lowpass(tau: np.ndarray, last: np.ndarray, gain: float, out: np.ndarray) -> None:
    """out = gain tau + (1 - gain) last: libfranka's lowpassFilter, numpy's operations."""
    c = 1.0 - gain
    for i in range(tau.shape[0]):
        out[i] = gain * tau[i] + c * last[i]


@jit
def filter_command(
    tau: np.ndarray,
    last: np.ndarray,
    has_last: bool,
    max_step: np.ndarray,
    effort: np.ndarray,
    clip: bool,
    limit: bool,
    check_rate: bool,
    out: np.ndarray,
    over: np.ndarray,
    bind: np.ndarray,
) -> tuple[int, int, int]:
    """One command through the range and rate rules; writes ``out``, ``over``, ``bind``.

    ``clip``: clip to ``effort``; ``limit``: libfranka's limitRate from ``last``
    (only when ``has_last``); ``check_rate``: compute ``bind`` at all.

    Returns:
        (first non-finite joint, first joint past its effort, the joint asking the
        largest multiple of its rate limit when the limit binds); -1: none.
    """
    n = tau.shape[0]
    for i in range(n):
        if not math.isfinite(tau[i]):
            return i, -1, -1
    first_over = -1
    for i in range(n):
        x = tau[i]
        over[i] = abs(x) > effort[i]
        if over[i]:
            if first_over < 0:
                first_over = i
            if clip:
                x = min(max(x, -effort[i]), effort[i])
        out[i] = x
    worst = -1
    if check_rate and has_last:
        any_bind = False
        ratio = -1.0
        for i in range(n):
            step = out[i] - last[i]
            bind[i] = abs(step) > max_step[i] * (1.0 + 1e-9)
            any_bind = any_bind or bind[i]
            r = abs(step) / max_step[i]
            if r > ratio:
                ratio = r
                worst = i
        if not any_bind:
            return -1, first_over, -1
        if limit:
            for i in range(n):
                if bind[i]:
                    step = out[i] - last[i]
                    out[i] = last[i] + min(max(step, -max_step[i]), max_step[i])
    else:
        for i in range(n):
            bind[i] = False
    return -1, first_over, worst
