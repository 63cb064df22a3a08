"""Integrators of the plant over one control period: RK4 and semi-implicit Euler.

The torque is held over the period (zero-order hold); ``accel(t, q, v)`` gives
the plant's accelerations. The stage arithmetic is one scalar-loop kernel,
compiled by numba where it is installed and plain Python otherwise
(:mod:`ftc_pin._jit`), so there is one implementation whichever runs.

:func:`joint_input` and :func:`stage_input` are the plant engine's fused path
(:class:`~ftc_pin.plant.engine.PinocchioEngine`): the torque that enters ABA, tau +
(-tau_f(v) + A sin(v)) - (d v + c sgn v) (tau_f: the sigmoid friction of
:class:`~ftc_pin.SigmoidFriction`, when the plant has it), computed in the same
kernel as the RK4 stage that needs it, with the same operations in the same order as
the general path (a disturbance object and :meth:`~ftc_pin.Robot.friction`). The
sine is the C library's, compiled or not; the general path's is numpy's. The two
agree bit for bit where numpy's float64 sine is the C library's
(``tests/test_fast_path.py`` checks it on this machine); a numpy whose SIMD sine
differs by an ulp (numpy/numpy#23523, on some AVX-512 builds) would make the paths
differ by as much.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

import numpy as np

from .._jit import jit
from ..disturbances import sigmoid
from ..robot.terms import sign

__all__ = ["INTEGRATORS", "Integrator", "Stepper", "joint_input", "stage_input"]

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
def _sin(x):
    """The C library's sin; for a non-finite x, x - x: the NaN numpy and the C library give.

    (Python's math.sin raises there; x - x is x's NaN, or the processor's default NaN.)
    """
    return math.sin(x) if math.isfinite(x) else x - x


@jit
def _input(tau, v, amp, sig, i, has_sig, damping, coulomb, friction):
    """Joint i's tau + (-tau_f(v) + amp sin(v)) - (damping v + coulomb sgn v).

    amp: the sine's amplitude on joint i, < 0 for no sine; ``has_sig``: the
    sigmoid friction tau_f with the parameters ``sig[:, i]`` (phi_1, phi_2,
    phi_3, its value at rest); ``friction``: the
    URDF's. The order of the operations is the general path's: a
    :class:`~ftc_pin.DisturbanceSum` of the friction and the sine, added to tau,
    then ``- (damping * v + coulomb * sign(v))``.
    """
    x = tau
    if has_sig:
        d = -sigmoid(v, sig[0, i], sig[1, i], sig[2, i], sig[3, i])
        if amp >= 0.0:
            d = d + amp * _sin(v)
        x = x + d
    elif amp >= 0.0:
        x = x + amp * _sin(v)
    if friction:
        x = x - (damping * v + coulomb * sign(v))
    return x


@jit
def joint_input(tau, v, amp, sig, has_sig, damping, coulomb, friction, u):
    """u = the joint input of :func:`_input`, per joint (``amp``: one amplitude per joint)."""
    for i in range(v.shape[0]):
        u[i] = _input(tau[i], v[i], amp[i], sig, i, has_sig, damping[i], coulomb[i], friction)


@jit
def stage_input(
    q, v, vk, ak, c, q_out, v_out, tau, amp, sig, has_sig, damping, coulomb, friction, u
):
    """One RK4 stage (:func:`_stage`) and the joint input at its velocity (:func:`joint_input`)."""
    for i in range(q.shape[0]):
        q_out[i] = q[i] + c * vk[i]
        vi = v[i] + c * ak[i]
        v_out[i] = vi
        u[i] = _input(tau[i], vi, amp[i], sig, i, has_sig, damping[i], coulomb[i], friction)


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
