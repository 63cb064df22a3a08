"""External disturbance torques tau_d(t, q, v) added to the plant."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .exceptions import FaultError

__all__ = ["Disturbance", "FunctionDisturbance", "SinusoidalVelocityDisturbance"]


class Disturbance:
    """Base class: ``disturbance(t, q, v) -> tau_d`` [N m], size nv."""

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def bound(self) -> float:
        """An upper bound of ||tau_d||_inf [N m] if known (the paper's K), else inf."""
        return math.inf


def _real(x: object) -> float:
    """``x`` as a float, NaN for anything that is not a real number (refused by the caller)."""
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        return math.nan
    return float(x)


@dataclass(frozen=True)
class SinusoidalVelocityDisturbance(Disturbance):
    """The paper's tau_d = amplitude * sin(q') per joint (amplitude 0.2 N m)."""

    amplitude: float = 0.2

    def __post_init__(self) -> None:
        a = _real(self.amplitude)
        if not math.isfinite(a) or a < 0.0:
            raise FaultError(f"amplitude = {self.amplitude!r}: expected a finite value >= 0 N m")
        object.__setattr__(self, "amplitude", a)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.amplitude * np.sin(v)

    def bound(self) -> float:
        return self.amplitude


@dataclass(frozen=True)
class FunctionDisturbance(Disturbance):
    """A user function ``fn(t, q, v) -> tau_d``; its output is checked for size and NaN."""

    fn: Callable[[float, np.ndarray, np.ndarray], np.ndarray]

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise FaultError(f"FunctionDisturbance needs a callable, got {self.fn!r}")

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        out = np.asarray(self.fn(t, q, v), dtype=float)
        if out.shape != v.shape:
            raise FaultError(
                f"disturbance function returned shape {out.shape} at t = {t:.6g} s; "
                f"expected {v.shape}"
            )
        if not np.all(np.isfinite(out)):
            raise FaultError(f"disturbance function returned a non-finite torque at t = {t:.6g} s")
        return out
