"""The loop's divergence guards: is a vector finite and within a bound? One compiled call.

``x @ x < bound2`` was the test (also False for NaN); on 7 numbers numpy's dot costs
more than a microsecond a call, and the loop makes three a period. These kernels
compute the same sum of squares as a scalar loop (:mod:`ftc_pin._jit`). They may
round it differently from numpy's dot in the last place, which moves the guard's
threshold (a speed of 1e6 rad/s, a position of 1e6 rad, a torque of 1e12 N m) by as
much: a run whose state crossed it within that rounding could be stopped one period
apart. No run of the tests, the benchmark or the campaigns comes near it.
"""

from __future__ import annotations

import numpy as np

from ._jit import jit

__all__ = ["below", "both_below"]


@jit
def below(x: np.ndarray, bound2: float) -> bool:
    """sum(x**2) < bound2: False for NaN, infinities and overflow."""
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    return s < bound2


@jit
def both_below(q: np.ndarray, q_bound2: float, v: np.ndarray, v_bound2: float) -> bool:
    """:func:`below` of ``q`` and of ``v``, in one call."""
    s = 0.0
    for i in range(v.shape[0]):
        s += v[i] * v[i]
    if not s < v_bound2:
        return False
    s = 0.0
    for i in range(q.shape[0]):
        s += q[i] * q[i]
    return s < q_bound2
