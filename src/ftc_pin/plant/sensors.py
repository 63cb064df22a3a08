"""Sensors: what the controller reads of the true state, once per control period.

Stages, in this order:

1. **position**: true q plus white Gaussian noise of standard deviation
   ``position_noise`` [rad], then quantised to the encoder ``resolution`` [rad]
   (rounded to the nearest multiple);
2. **velocity**, by ``velocity``:
   ``"measured"``: true v plus white noise ``velocity_noise`` [rad/s] (a drive's
   own velocity signal); ``"finite_difference"``: the way robot drivers make it,
   (q_k - q_{k-1}) / dt of the *measured* positions, low-pass filtered at
   ``velocity_cutoff`` [Hz] by a first-order filter discretised exactly,
   v_k = v_{k-1} + (1 - exp(-2 pi f_c dt)) (d_k - v_{k-1}) (no filter when None);
3. the **sensor faults** (:mod:`ftc_pin.faults.sensor`: bias, drift, freeze, dropout);
4. a **delay** of ``delay`` [s], a whole number of periods: the controller
   reads the measurement taken that long ago.

Noise comes from ``numpy.random.default_rng(seed)``: the same seed gives the
same noise. The default :class:`Sensors` is ideal: the controller reads the
true state, bit for bit. Metrics are always computed on the true state; the
measured signals are recorded beside it (``SimulationResult.q_meas``, ``v_meas``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..exceptions import FaultError, GainError
from ..faults.sensor import SensorDropout, SensorFault
from .actuators import _nonneg_vector, _per_joint, whole_periods

__all__ = ["SensorChain", "Sensors"]

Velocity = Literal["measured", "finite_difference"]


@dataclass(frozen=True)
class Sensors:
    """Encoders and velocity estimate (module docstring for the order of the stages).

    Attributes:
        position_noise: standard deviation of the position noise [rad]; one or per joint.
        velocity_noise: standard deviation of the velocity noise [rad/s] (``"measured"``).
        resolution: encoder resolution [rad] (0: none); one or per joint.
        velocity: ``"measured"`` or ``"finite_difference"``.
        velocity_cutoff: low-pass cutoff of the finite difference [Hz]; None: unfiltered.
        delay: measurement delay [s], a whole number of control periods.
        seed: seed of the noise.
    """

    position_noise: float | tuple[float, ...] = 0.0
    velocity_noise: float | tuple[float, ...] = 0.0
    resolution: float | tuple[float, ...] = 0.0
    velocity: Velocity = "measured"
    velocity_cutoff: float | None = None
    delay: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name, unit in (
            ("position_noise", "rad"),
            ("velocity_noise", "rad/s"),
            ("resolution", "rad"),
        ):
            value = _nonneg_vector(name, getattr(self, name), unit)
            if value is None:
                raise GainError(name, None, f"a number >= 0 {unit}")
            object.__setattr__(self, name, value)
        if self.velocity not in ("measured", "finite_difference"):
            raise GainError("velocity", self.velocity, "'measured' or 'finite_difference'")
        if self.velocity_cutoff is not None:
            fc = _nonneg_vector("velocity_cutoff", self.velocity_cutoff, "Hz")
            if isinstance(fc, tuple) or not (fc and math.isfinite(fc)):
                raise GainError("velocity_cutoff", self.velocity_cutoff, "None or a number > 0 Hz")
            object.__setattr__(self, "velocity_cutoff", fc)
        delay = _nonneg_vector("delay", self.delay, "s")
        if isinstance(delay, tuple) or delay is None or not math.isfinite(delay):
            raise GainError("delay", self.delay, "one finite number >= 0 s")
        object.__setattr__(self, "delay", delay)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise GainError("seed", self.seed, "an integer")

    @property
    def ideal(self) -> bool:
        """True when the controller reads the true state."""
        zero = all(
            np.all(np.asarray(getattr(self, k)) == 0.0)
            for k in ("position_noise", "velocity_noise", "resolution")
        )
        return zero and self.velocity == "measured" and self.delay == 0.0


class SensorChain:
    """The running state of :class:`Sensors` and the sensor faults for one simulation.

    Args:
        sensors: the configuration.
        faults: sensor faults, bound to joint indices: ``(fault, index)`` pairs.
        n: number of joints.
        dt: control period [s].
    """

    def __init__(
        self,
        sensors: Sensors,
        faults: Sequence[tuple[SensorFault, int]],
        n: int,
        dt: float,
    ) -> None:
        s = sensors
        self.dt = dt
        self.delay_steps = whole_periods("sensors.delay", s.delay, dt)
        self._rng = np.random.default_rng(s.seed)
        self._qn = _per_joint("position_noise", s.position_noise, n)
        self._vn = _per_joint("velocity_noise", s.velocity_noise, n)
        self._res = _per_joint("resolution", s.resolution, n)
        self._fd = s.velocity == "finite_difference"
        self._alpha = 1.0
        if s.velocity_cutoff is not None:
            self._alpha = float(-np.expm1(-2.0 * math.pi * s.velocity_cutoff * dt))
        for f, _ in faults:
            if not isinstance(f, SensorFault):
                raise FaultError(f"sensor faults must be SensorFault objects, got {f!r}")
        self._faults = list(faults)
        self._noisy_q = bool(np.any(self._qn))
        self._noisy_v = bool(np.any(self._vn))
        self._quant = bool(np.any(self._res))
        self._prev_q: np.ndarray | None = None  # last reported position (after faults)
        self._prev_v: np.ndarray | None = None
        self._prev_raw_q: np.ndarray | None = None  # last encoder reading (before faults)
        self._filt_v: np.ndarray | None = None  # the velocity filter's state
        self._line: list[tuple[np.ndarray, np.ndarray]] = []

    def measure(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The (position, velocity) the controller reads at time ``t`` (new arrays)."""
        qm = q + self._rng.normal(0.0, 1.0, q.shape) * self._qn if self._noisy_q else q.copy()
        if self._quant:
            res = self._res
            qm = np.where(res > 0, np.round(qm / np.where(res > 0, res, 1.0)) * res, qm)
        if self._fd:
            if self._prev_raw_q is None:
                vm = v.copy()  # the first period has no difference: start from the truth
            else:
                d = (qm - self._prev_raw_q) / self.dt
                vm = self._filt_v + self._alpha * (d - self._filt_v)  # type: ignore[operator]
            self._prev_raw_q = qm.copy()
            self._filt_v = vm.copy()
        else:
            vm = v + self._rng.normal(0.0, 1.0, v.shape) * self._vn if self._noisy_v else v.copy()
        if self._faults:
            held_q = qm if self._prev_q is None else self._prev_q
            held_v = vm if self._prev_v is None else self._prev_v
            for f, i in self._faults:
                if isinstance(f, SensorDropout) or f.signal == "position":
                    qm[i] = f.reading(t, float(qm[i]), float(held_q[i]))
                if isinstance(f, SensorDropout) or f.signal == "velocity":
                    vm[i] = f.reading(t, float(vm[i]), float(held_v[i]))
        self._prev_q = qm
        self._prev_v = vm
        if self.delay_steps:
            if not self._line:
                self._line = [(qm.copy(), vm.copy()) for _ in range(self.delay_steps)]
            self._line.append((qm, vm))
            qm, vm = self._line.pop(0)
        return qm, vm
