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
from ..faults.sensor import SensorFault
from .actuators import _nonneg_vector, _per_joint, whole_periods
from .stages import (
    FiniteDifferenceVelocity,
    MeasurementDelay,
    MeasurementStage,
    Quantisation,
    SensorFaults,
    SensorNoise,
)

__all__ = ["SensorChain", "Sensors", "sensor_stages"]

Velocity = Literal["measured", "finite_difference"]


@dataclass(frozen=True)
class Sensors:
    """Encoders and velocity estimate (module docstring for the order of the stages).

    Attributes:
        position_noise: standard deviation of the position noise [rad]; one or per joint.
        velocity_noise: standard deviation of the velocity noise [rad/s]; only with
            ``velocity="measured"`` (a finite difference has the positions' noise).
        resolution: encoder resolution [rad] (0: none); one or per joint.
        velocity: ``"measured"`` or ``"finite_difference"``.
        velocity_cutoff: low-pass cutoff of the finite difference [Hz]; None: unfiltered
            (only with ``velocity="finite_difference"``).
        delay: measurement delay [s], a whole number of control periods.
        seed: seed of the noise, an integer >= 0.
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
        if not isinstance(self.velocity, str) or self.velocity not in (
            "measured",
            "finite_difference",
        ):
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
            raise GainError("seed", self.seed, "an integer >= 0")
        if self.seed < 0:  # numpy.random.default_rng refuses it, later and less clearly
            raise GainError("seed", self.seed, "an integer >= 0")
        if self.velocity == "measured" and self.velocity_cutoff is not None:
            # the cutoff filters the finite difference only: a measured velocity ignores it
            raise GainError(
                "velocity_cutoff",
                self.velocity_cutoff,
                "None with velocity='measured' (the cutoff low-passes the finite difference "
                "of the positions; give velocity='finite_difference' to filter it)",
            )
        if self.velocity == "finite_difference" and np.any(np.asarray(self.velocity_noise)):
            # the velocity is made from the measured positions: it has no noise of its own,
            # the position noise reaches it through the difference
            raise GainError(
                "velocity_noise",
                self.velocity_noise,
                "0 with velocity='finite_difference' (the velocity is the difference of the "
                "measured positions: give position_noise, which it carries amplified by 1/dt)",
            )

    @property
    def ideal(self) -> bool:
        """True when the controller reads the true state."""
        zero = all(
            np.all(np.asarray(getattr(self, k)) == 0.0)
            for k in ("position_noise", "velocity_noise", "resolution")
        )
        return zero and self.velocity == "measured" and self.delay == 0.0


def sensor_stages(
    sensors: Sensors,
    faults: Sequence[tuple[SensorFault, int]],
    n: int,
    dt: float,
    *,
    steps: int | None = None,
) -> list[MeasurementStage]:
    """The sensors' stages in order (module docstring), one per file in :mod:`ftc_pin.plant.stages`.

    Args:
        sensors: the configuration.
        faults: sensor faults, bound to joint indices: ``(fault, index)`` pairs.
        n: number of joints.
        dt: control period [s].
        steps: the run's periods, when known (a longer delay is refused).
    """
    s = sensors
    for f, _ in faults:
        if not isinstance(f, SensorFault):
            raise FaultError(f"sensor faults must be SensorFault objects, got {f!r}")
    delay_steps = whole_periods("sensors.delay", s.delay, dt, steps)
    qn = _per_joint("position_noise", s.position_noise, n)
    vn = _per_joint("velocity_noise", s.velocity_noise, n)
    res = _per_joint("resolution", s.resolution, n)
    fd = s.velocity == "finite_difference"  # no velocity noise: refused by Sensors
    stages: list[MeasurementStage] = []
    if np.any(qn) or np.any(vn):
        stages.append(SensorNoise(qn, vn, s.seed))
    if np.any(res):
        stages.append(Quantisation(res))
    if fd:
        alpha = 1.0
        if s.velocity_cutoff is not None:
            alpha = float(-np.expm1(-2.0 * math.pi * s.velocity_cutoff * dt))
        stages.append(FiniteDifferenceVelocity(dt, alpha))
    if faults:
        stages.append(SensorFaults(faults))
    if delay_steps:
        stages.append(MeasurementDelay(delay_steps))
    return stages


class SensorChain:
    """The sensors' stages as one object (:func:`sensor_stages`), for one simulation.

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
        self.stages = sensor_stages(sensors, faults, n, dt)

    def measure(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The (position, velocity) the controller reads at time ``t`` (new arrays)."""
        qm, vm = q.copy(), v.copy()
        for st in self.stages:
            qm, vm = st.step(t, qm, vm)
        return qm, vm
