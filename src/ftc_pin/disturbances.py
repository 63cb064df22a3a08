"""External disturbance torques tau_d(t, q, v) added to the plant."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._jit import jit
from .exceptions import FaultError

__all__ = [
    "Disturbance",
    "DisturbanceSum",
    "FunctionDisturbance",
    "GAZ_2019_PANDA_FRICTION",
    "SigmoidFriction",
    "SinusoidalVelocityDisturbance",
]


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
    """The paper's tau_d = amplitude * sin(q') per joint (amplitude 0.2 N m).

    ``amplitude`` is one value for every joint [N m], or one per joint (a
    sequence, stored as a tuple): a light wrist cannot take the torque a shoulder
    shrugs off.
    """

    amplitude: float | tuple[float, ...] = 0.2

    def __post_init__(self) -> None:
        raw = self.amplitude
        per_joint = isinstance(raw, (tuple, list, np.ndarray))
        items = list(raw) if per_joint else [raw]  # type: ignore[arg-type]
        values = [_real(x) for x in items]  # NaN for a bool, a string, a nested sequence
        if not values or any(not math.isfinite(x) or x < 0.0 for x in values):
            raise FaultError(
                f"amplitude = {raw!r}: expected a finite value >= 0 N m, or one per joint"
            )
        a = tuple(values) if per_joint else values[0]
        object.__setattr__(self, "amplitude", a)
        arr = np.array(a, dtype=float)
        arr.setflags(write=False)
        object.__setattr__(self, "_a", arr)

    def amplitudes(self, n: int) -> np.ndarray:
        """The amplitude of each of ``n`` joints [N m] (a fresh array).

        Raises:
            FaultError: a per-joint amplitude of another length.
        """
        a = self._a  # type: ignore[attr-defined]
        if a.ndim and a.shape != (n,):
            raise FaultError(
                f"amplitude = {self.amplitude!r} has {a.size} values for an arm of {n} joints"
            )
        return np.broadcast_to(a, (n,)).copy()

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        a = self._a  # type: ignore[attr-defined]
        if a.ndim and np.shape(v)[-1:] != a.shape:
            self.amplitudes(np.shape(v)[-1] if np.ndim(v) else 1)  # raises, naming both
        return (self.amplitude if not a.ndim else a) * np.sin(v)

    def bound(self) -> float:
        return float(np.max(self._a))  # type: ignore[attr-defined]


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


#: the Panda's identified joint friction (Gaz, Cognetti, Oliva, Robuffo Giordano, De Luca,
#: "Dynamic Identification of the Franka Emika Panda Robot With Retrieval of Feasible
#: Parameters Using Penalty-Based Optimization", IEEE RA-L 4(4), 2019), phi_1, phi_2, phi_3
#: per joint, as published with the paper's model (FrankaEmikaPandaDynModel, franka_model.h)
GAZ_2019_PANDA_FRICTION = (
    (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489),
    (5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336),
    (0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526),
)


def _row(name: str, x: object) -> tuple[float, ...]:
    try:
        arr = np.atleast_1d(np.asarray(x, dtype=float))
    except (TypeError, ValueError):
        raise FaultError(f"{name} = {x!r}: expected one finite number per joint") from None
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise FaultError(f"{name} = {x!r}: expected one finite number per joint")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class SigmoidFriction(Disturbance):
    """Joint friction of the sigmoid form identified for the Panda (Gaz et al. 2019).

    The friction torque of joint i at speed v_i is

        tau_f,i = phi_1,i / (1 + exp(-phi_2,i (v_i + phi_3,i)))
                  - phi_1,i / (1 + exp(-phi_2,i phi_3,i))

    (zero at rest); the plant feels ``-tau_f`` (a drag), so as a
    :class:`Disturbance` this returns ``-tau_f``. :meth:`panda` gives the
    identified Panda's (:data:`GAZ_2019_PANDA_FRICTION`).

    Attributes:
        phi1 [N m], phi2 [s/rad], phi3 [rad/s]: one value per joint.
    """

    phi1: tuple[float, ...]
    phi2: tuple[float, ...]
    phi3: tuple[float, ...]

    def __post_init__(self) -> None:
        rows = [_row(n, getattr(self, n)) for n in ("phi1", "phi2", "phi3")]
        if len({len(r) for r in rows}) != 1:
            raise FaultError(
                f"phi1, phi2, phi3 have {[len(r) for r in rows]} values: expected one per joint"
            )
        if min(rows[0]) < 0 or min(rows[1]) <= 0:
            raise FaultError(
                f"phi1 = {rows[0]}, phi2 = {rows[1]}: expected phi1 >= 0 N m and phi2 > 0 s/rad"
            )
        for name, r in zip(("phi1", "phi2", "phi3"), rows):
            object.__setattr__(self, name, r)
        p1, p2, p3 = (np.array(r) for r in rows)
        object.__setattr__(self, "_p", (p1, p2, p3, p1 / (1.0 + np.exp(-p2 * p3))))

    @classmethod
    def panda(cls) -> SigmoidFriction:
        """The identified Panda's friction (:data:`GAZ_2019_PANDA_FRICTION`)."""
        return cls(*GAZ_2019_PANDA_FRICTION)

    def torque(self, v: np.ndarray) -> np.ndarray:
        """The friction torque tau_f(v) [N m] (what a drive spends to overcome it)."""
        p1, p2, p3, c = self._p  # type: ignore[attr-defined]
        if np.shape(v) != p1.shape:
            raise FaultError(
                f"SigmoidFriction has {p1.size} joints; the arm's velocity has shape {np.shape(v)}"
            )
        out = np.empty(p1.shape)
        sigmoid_friction(np.asarray(v, dtype=float), p1, p2, p3, c, out)
        return out

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return -self.torque(v)

    def bound(self) -> float:
        p1, _, _, c = self._p  # type: ignore[attr-defined]
        return float(np.max(np.maximum(p1 - c, c)))


@dataclass(frozen=True)
class DisturbanceSum(Disturbance):
    """The sum of several disturbances (for example friction and an external torque)."""

    parts: tuple[Disturbance, ...]

    def __post_init__(self) -> None:
        parts = tuple(self.parts)
        if not parts or not all(isinstance(p, Disturbance) for p in parts):
            raise FaultError(f"DisturbanceSum needs Disturbance objects, got {self.parts!r}")
        object.__setattr__(self, "parts", parts)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        out = self.parts[0](t, q, v)
        for p in self.parts[1:]:
            out = out + p(t, q, v)
        return out

    def bound(self) -> float:
        return float(sum(p.bound() for p in self.parts))


@jit
def sigmoid(v, p1, p2, p3, c):
    """One joint's p1 / (1 + exp(-p2 (v + p3))) - c (the C library's exp, compiled or not).

    Past exp's range the exponential is inf (Python's math.exp would raise there).
    """
    x = -p2 * (v + p3)
    e = math.exp(x) if not x > 709.0 else math.inf
    return p1 / (1.0 + e) - c


@jit
def sigmoid_friction(v, p1, p2, p3, c, out):
    """out = :func:`sigmoid` per joint (:meth:`SigmoidFriction.torque`)."""
    for i in range(v.shape[0]):
        out[i] = sigmoid(v[i], p1[i], p2[i], p3[i], c[i])
