"""Integrators of the plant over one control period: RK4 and semi-implicit Euler.

The torque is held over the period (zero-order hold); ``accel(t, q, v)`` gives
the plant's accelerations. The stage arithmetic is one scalar-loop kernel,
compiled by numba where it is installed and plain Python otherwise
(:mod:`ftc_pin._jit`), so there is one implementation whichever runs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

from .._jit import jit

__all__ = ["INTEGRATORS", "Integrator", "Stepper"]

Integrator = Literal["rk4", "semi_implicit_euler"]
#: the integrators :func:`ftc_pin.simulate` accepts
INTEGRATORS = ("rk4", "semi_implicit_euler")

Accel = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@jit
def _stage(q, v, vk, ak, c, q_out, v_out):
    """q_out = q + c vk, v_out = v + c ak (one RK4 stage from the step's start q, v)."""
    for i in range(q.shape[0]):
        q_out[i] = q[i] + c * vk[i]
        v_out[i] = v[i] + c * ak[i]


@jit
def _combine(q, v, v2, v3, v4, a1, a2, a3, a4, h6, q_out, v_out):
    """q_out = q + h/6 (v + 2 v2 + 2 v3 + v4), v_out = v + h/6 (a1 + 2 a2 + 2 a3 + a4)."""
    for i in range(q.shape[0]):
        q_out[i] = q[i] + h6 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        v_out[i] = v[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])


@jit
def _euler(q, v, a, h, q_out, v_out):
    """Semi-implicit Euler: v_out = v + h a, then q_out = q + h v_out."""
    for i in range(q.shape[0]):
        v_out[i] = v[i] + h * a[i]
        q_out[i] = q[i] + h * v_out[i]


class Stepper:
    """Advances (q, v) by ``h`` [s] with the chosen integrator; new arrays each step."""

    def __init__(self, integrator: Integrator, n: int) -> None:
        self.integrator = integrator
        self._rk4 = integrator == "rk4"
        self._buf = [np.empty(n) for _ in range(6)]

    def step(
        self, accel: Accel, t: float, q: np.ndarray, v: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at t + h from (q, v) at t; the inputs are not changed."""
        q_out = np.empty_like(q)
        v_out = np.empty_like(v)
        if not self._rk4:
            _euler(q, v, accel(t, q, v), h, q_out, v_out)
            return q_out, v_out
        q2, v2, q3, v3, q4, v4 = self._buf
        h2 = 0.5 * h
        a1 = accel(t, q, v)
        _stage(q, v, v, a1, h2, q2, v2)
        a2 = accel(t + h2, q2, v2)
        _stage(q, v, v2, a2, h2, q3, v3)
        a3 = accel(t + h2, q3, v3)
        _stage(q, v, v3, a3, h, q4, v4)
        a4 = accel(t + h, q4, v4)
        _combine(q, v, v2, v3, v4, a1, a2, a3, a4, h / 6.0, q_out, v_out)
        return q_out, v_out
