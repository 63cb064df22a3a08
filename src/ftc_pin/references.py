"""Reference trajectories: position, velocity and acceleration at time t."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .exceptions import FaultError

__all__ = [
    "FadeOut",
    "MinimumJerk",
    "MinimumJerkPath",
    "Reference",
    "Sinusoid",
    "Tabulated",
    "check_reference_limits",
]


#: the most joints a reference describes (a bound on what a typo can allocate)
MAX_JOINTS = 10_000


def _vec(name: str, x: float | Sequence[float], n: int | None = None) -> np.ndarray:
    if isinstance(x, (str, bytes, bool, Mapping)) or x is None:
        raise FaultError(f"{name} = {x!r}: expected a number or a list of numbers")
    try:
        arr = np.atleast_1d(np.asarray(x, dtype=float))
    except (TypeError, ValueError):
        raise FaultError(f"{name} = {x!r}: expected a number or a list of numbers") from None
    if arr.ndim != 1 or (n is not None and arr.size not in (1, n)):
        raise FaultError(f"{name} has shape {np.shape(x)}; expected a scalar or {n} values")
    if not np.all(np.isfinite(arr)):
        raise FaultError(f"{name} = {x!r}: expected finite values")
    return arr


def _is_real(x: object) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


class Reference:
    """Base class: ``evaluate(t) -> (q_d, q_d', q_d'')``, each of size ``n``."""

    n: int

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference at every time in ``t`` (shape (N,)): three arrays of shape (N, n).

        Subclasses override this with a vectorised form; the simulator samples
        the whole reference once before the run.
        """
        rows = [self.evaluate(float(tk)) for tk in t]
        return tuple(np.array([r[i] for r in rows]).reshape(len(t), self.n) for i in range(3))

    @property
    def period(self) -> float | None:
        """The period [s] if the reference is periodic, else None."""
        return None


@dataclass(frozen=True, init=False)
class Sinusoid(Reference):
    """q_d,i(t) = offset_i + amplitude_i sin(2 pi frequency_i t + phase_i).

    Args:
        amplitude: [rad] per joint (or one value).
        frequency: [Hz] per joint (or one value).
        phase: [rad] per joint (or one value).
        offset: [rad] per joint (or one value).
        n: number of joints (deduced from the longest argument when omitted).
    """

    amplitude: np.ndarray
    frequency: np.ndarray
    phase: np.ndarray
    offset: np.ndarray
    n: int

    def __init__(
        self,
        amplitude: float | Sequence[float],
        frequency: float | Sequence[float],
        phase: float | Sequence[float] = 0.0,
        offset: float | Sequence[float] = 0.0,
        n: int | None = None,
    ) -> None:
        args = {"amplitude": amplitude, "frequency": frequency, "phase": phase, "offset": offset}
        arrs = {k: _vec(k, v) for k, v in args.items()}
        if n is not None and (
            isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_JOINTS
        ):
            raise FaultError(f"Sinusoid n = {n!r}: expected a whole number in [1, {MAX_JOINTS}]")
        size = int(n) if n is not None else max(a.size for a in arrs.values())
        for k, a in arrs.items():
            if a.size not in (1, size):
                raise FaultError(f"Sinusoid {k} has {a.size} values; expected 1 or {size}")
            a = np.broadcast_to(a, (size,)).copy()
            a.setflags(write=False)
            object.__setattr__(self, k, a)
        if np.any(self.frequency < 0):
            raise FaultError(f"Sinusoid frequency = {frequency!r}: expected values >= 0 Hz")
        object.__setattr__(self, "n", int(size))
        object.__setattr__(self, "_w", 2.0 * math.pi * self.frequency)

    @classmethod
    def paper(cls) -> Sinusoid:
        """The paper's q_d1 = 0.7 sin(pi t), q_d2 = sin(pi t) [rad]."""
        return cls(amplitude=(0.7, 1.0), frequency=0.5)

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = self._w  # type: ignore[attr-defined]
        arg = w * t + self.phase
        s = np.sin(arg)
        c = np.cos(arg)
        a = self.amplitude
        return self.offset + a * s, a * w * c, -a * w * w * s

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.evaluate(np.asarray(t, dtype=float)[:, None])  # type: ignore[arg-type]

    @property
    def period(self) -> float | None:
        f = self.frequency[self.frequency > 0]
        if f.size == 0:
            return None
        periods = 1.0 / f
        base = periods.max()
        ratios = base / periods
        if np.allclose(ratios, np.round(ratios)):
            return float(base)
        return None


@dataclass(frozen=True, init=False)
class MinimumJerk(Reference):
    """Quintic (minimum-jerk) point-to-point motion from ``start`` to ``goal``.

    Rest to rest: zero velocity and acceleration at both ends; holds ``start``
    before ``t0`` and ``goal`` after ``t0 + duration``.

    Args:
        start, goal: joint positions [rad or m].
        duration: motion time [s] > 0.
        t0: start time [s].
    """

    start: np.ndarray
    goal: np.ndarray
    duration: float
    t0: float
    n: int

    def __init__(
        self,
        start: Sequence[float],
        goal: Sequence[float],
        duration: float,
        t0: float = 0.0,
    ) -> None:
        s = _vec("start", start)
        g = _vec("goal", goal)
        if s.shape != g.shape:
            raise FaultError(f"start has {s.size} values and goal {g.size}; expected the same")
        if not (_is_real(duration) and math.isfinite(duration) and duration > 0):
            raise FaultError(f"duration = {duration!r}: expected a duration > 0 s")
        if not (_is_real(t0) and math.isfinite(t0)):
            raise FaultError(f"t0 = {t0!r}: expected a finite time")
        s.setflags(write=False)
        g.setflags(write=False)
        object.__setattr__(self, "start", s)
        object.__setattr__(self, "goal", g)
        object.__setattr__(self, "duration", float(duration))
        object.__setattr__(self, "t0", float(t0))
        object.__setattr__(self, "n", int(s.size))

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.duration
        tau = np.clip((t - self.t0) / T, 0.0, 1.0)
        d = self.goal - self.start
        p = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        dp = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
        ddp = (60 * tau - 180 * tau**2 + 120 * tau**3) / (T * T)
        return self.start + d * p, d * dp, d * ddp

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.evaluate(np.asarray(t, dtype=float)[:, None])  # type: ignore[arg-type]

    def peak_velocity(self) -> np.ndarray:
        """Largest |q_d'| per joint [rad/s]: 1.875 |goal - start| / duration."""
        return 1.875 * np.abs(self.goal - self.start) / self.duration

    def peak_acceleration(self) -> np.ndarray:
        """Largest |q_d''| per joint [rad/s^2]: 5.7735 |goal - start| / duration^2."""
        return 10.0 / math.sqrt(3.0) * np.abs(self.goal - self.start) / self.duration**2


@dataclass(frozen=True, init=False)
class MinimumJerkPath(Reference):
    """Rest-to-rest minimum-jerk segments through waypoints, each ``segment`` seconds long.

    Args:
        waypoints: shape (m, n), m >= 2 joint positions [rad or m], visited in order.
        segment: duration of each segment [s] (one value, or m - 1 values).
        t0: start time [s]; the path holds the first waypoint before and the last after.
    """

    waypoints: np.ndarray
    times: np.ndarray
    n: int

    def __init__(
        self,
        waypoints: Sequence[Sequence[float]],
        segment: float | Sequence[float],
        t0: float = 0.0,
    ) -> None:
        try:
            w = np.asarray(waypoints, dtype=float)
        except (TypeError, ValueError):  # ragged rows, or entries that are not numbers
            try:
                lengths = f" (their lengths: {[len(x) for x in waypoints]})"  # type: ignore[arg-type]
            except TypeError:
                lengths = ""
            shown = repr(waypoints)
            shown = shown if len(shown) <= 120 else shown[:117] + "..."
            raise FaultError(
                f"waypoints = {shown}: expected (m >= 2, n) finite joint positions, every "
                f"waypoint a list of the same n numbers{lengths}"
            ) from None
        if w.ndim != 2 or w.shape[0] < 2 or not np.all(np.isfinite(w)):
            raise FaultError(
                f"waypoints has shape {w.shape}; expected (m >= 2, n) finite joint positions"
            )
        seg = np.broadcast_to(np.asarray(segment, dtype=float), (w.shape[0] - 1,)).copy()
        if not np.all(np.isfinite(seg)) or np.any(seg <= 0):
            raise FaultError(f"segment = {segment!r}: expected durations > 0 s")
        times = float(t0) + np.concatenate(([0.0], np.cumsum(seg)))
        w.setflags(write=False)
        times.setflags(write=False)
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "n", int(w.shape[1]))

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        T = (self.times[k + 1] - self.times[k])[:, None]
        s = np.clip((t - self.times[k])[:, None] / T, 0.0, 1.0)
        d = self.waypoints[k + 1] - self.waypoints[k]
        p = 10 * s**3 - 15 * s**4 + 6 * s**5
        dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
        ddp = (60 * s - 180 * s**2 + 120 * s**3) / (T * T)
        return self.waypoints[k] + d * p, d * dp, d * ddp

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, v, a = self.sample(np.array([t]))
        return q[0], v[0], a[0]

    @property
    def duration(self) -> float:
        return float(self.times[-1])


class Tabulated(Reference):
    """A reference given by samples (a recorded run's), linear between them.

    Args:
        t: sample times [s], increasing, shape (N,).
        q, v, a: positions, velocities, accelerations, shape (N, n).
        period: the period [s] of the reference it was sampled from, if periodic.
    """

    def __init__(
        self,
        t: np.ndarray,
        q: np.ndarray,
        v: np.ndarray,
        a: np.ndarray,
        period: float | None = None,
    ) -> None:
        t = np.asarray(t, dtype=float)
        arrs = [np.asarray(x, dtype=float) for x in (q, v, a)]
        if t.ndim != 1 or t.size < 1 or np.any(np.diff(t) <= 0):
            raise FaultError("Tabulated: t must be increasing sample times")
        for name, x in zip("qva", arrs):
            if x.ndim != 2 or x.shape[0] != t.size or not np.all(np.isfinite(x)):
                raise FaultError(f"Tabulated: {name} has shape {x.shape}; expected ({t.size}, n)")
        self.t, self.q, self.v, self.a = t, *arrs
        self.n = int(arrs[0].shape[1])
        self._period = None if period is None else float(period)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        k = np.searchsorted(self.t, t)
        exact = (k < self.t.size) & (self.t[np.minimum(k, self.t.size - 1)] == t)
        if exact.all():
            return self.q[k].copy(), self.v[k].copy(), self.a[k].copy()
        return tuple(
            np.column_stack([np.interp(t, self.t, x[:, j]) for j in range(self.n)])
            for x in (self.q, self.v, self.a)
        )

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, v, a = self.sample(np.array([t]))
        return q[0], v[0], a[0]

    @property
    def period(self) -> float | None:
        return self._period


@dataclass(frozen=True, init=False)
class FadeOut(Reference):
    """A moving reference brought smoothly to rest: ``c + s(t) (r(t) - c)``.

    ``s`` is 1 until ``start``, falls to 0 as a quintic (minimum-jerk) blend over
    ``duration`` and stays 0 after: the arm moves with ``reference`` (for example
    a :class:`Sinusoid` about ``center``) until ``start``, then comes to rest at
    ``center`` with continuous velocity and acceleration, and holds it.

    Args:
        reference: the moving reference r(t).
        center: the rest position c [rad] per joint (or one value).
        start: when the fade begins [s] (the motion at full amplitude ends).
        duration: how long the fade takes [s], > 0.

    Attributes:
        rest_from: ``start + duration``, from when q_d is constant.
    """

    reference: Reference
    center: np.ndarray
    start: float
    duration: float
    n: int

    def __init__(
        self,
        reference: Reference,
        center: float | Sequence[float],
        start: float,
        duration: float,
    ) -> None:
        if not isinstance(reference, Reference):
            raise FaultError(f"FadeOut reference = {reference!r}: expected a Reference")
        c = _vec("center", center, reference.n)
        c = np.broadcast_to(c, (reference.n,)).copy()
        c.setflags(write=False)
        for name, x, lo in (("start", start, 0.0), ("duration", duration, 0.0)):
            if not _is_real(x) or not math.isfinite(float(x)) or float(x) < lo:
                raise FaultError(f"FadeOut {name} = {x!r}: expected a finite time >= 0 s")
        if float(duration) <= 0:
            raise FaultError(f"FadeOut duration = {duration!r}: expected a time > 0 s")
        object.__setattr__(self, "reference", reference)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "start", float(start))
        object.__setattr__(self, "duration", float(duration))
        object.__setattr__(self, "n", reference.n)

    @property
    def rest_from(self) -> float:
        return self.start + self.duration

    def _blend(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.duration
        tau = np.clip((t - self.start) / T, 0.0, 1.0)
        inside = (t > self.start) & (t < self.start + T)
        s = 1.0 - tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = np.where(inside, -30.0 * tau**2 * (1.0 - tau) ** 2 / T, 0.0)
        dds = np.where(inside, -60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T), 0.0)
        return s, ds, dds

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        r, dr, ddr = self.reference.sample(t)
        s, ds, dds = (x[:, None] for x in self._blend(t))
        d = r - self.center
        return self.center + s * d, ds * d + s * dr, dds * d + 2.0 * ds * dr + s * ddr

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, v, a = self.sample(np.array([float(t)]))
        return q[0], v[0], a[0]


def check_reference_limits(
    robot, reference: Reference, duration: float, *, samples: int = 2001
) -> None:
    """Raise :class:`FaultError` if the reference leaves the robot's position or velocity limits.

    The check samples [0, duration] and names the first joint and time at fault.
    """
    t = np.linspace(0.0, float(duration), samples)
    q, v, _ = reference.sample(t)
    q = np.broadcast_to(q, (samples, robot.nv))
    v = np.broadcast_to(v, (samples, robot.nv))
    for name, x, lo, hi in (
        ("position", q, robot.lower_position_limit, robot.upper_position_limit),
        ("velocity", v, -robot.velocity_limit, robot.velocity_limit),
    ):
        bad = (x < lo) | (x > hi)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise FaultError(
                f"the reference's {name} on joint {robot.joint_names[j]!r} is {x[k, j]:.4g} at "
                f"t = {t[k]:.3g} s, outside the limits [{lo[j]:.4g}, {hi[j]:.4g}]"
            )
