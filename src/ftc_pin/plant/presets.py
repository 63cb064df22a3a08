"""Plant presets a user recognises: the ideal loop, a Franka-like loop, one from a URDF.

A :class:`PlantPreset` bundles a control period, :class:`~ftc_pin.plant.Actuators`
and :class:`~ftc_pin.plant.Sensors`. Every figure is either published (its
source is given) or an assumption (said so, with the reason).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..exceptions import ArgumentError, GainError
from ..robot.model import Robot
from .actuators import Actuators
from .sensors import Sensors

__all__ = ["PlantPreset", "franka_like", "from_urdf", "ideal"]


@dataclass(frozen=True)
class PlantPreset:
    """A control period with the actuators and sensors of a plant.

    Attributes:
        name: the preset's name.
        dt: control period [s].
        actuators: the drives.
        sensors: the encoders and velocity estimate.
        sources: where each figure comes from, one line each.
    """

    name: str
    dt: float
    actuators: Actuators = field(default_factory=Actuators)
    sensors: Sensors = field(default_factory=Sensors)
    sources: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", _period(self.dt))
        if not isinstance(self.actuators, Actuators):
            raise GainError("actuators", self.actuators, "an Actuators instance")
        if not isinstance(self.sensors, Sensors):
            raise GainError("sensors", self.sensors, "a Sensors instance")

    @property
    def latency(self) -> float:
        """The loop's latency [s]: delay + lag + velocity filter + half a period of hold.

        What :func:`ftc_pin.control.workspace.design` takes as ``latency`` to
        keep a controller's bandwidth inside the phase this latency costs.
        """
        a, s = self.actuators, self.sensors
        lag = max(np.atleast_1d(a.time_constant or 0.0))
        filt = 0.0
        if s.velocity == "finite_difference":
            filt = 0.5 * self.dt + (
                1.0 / (2.0 * np.pi * s.velocity_cutoff) if s.velocity_cutoff else 0.0
            )
        return float(a.delay + s.delay + lag + filt + 0.5 * self.dt)

    def with_seed(self, seed: int) -> PlantPreset:
        """The same preset with another noise seed."""
        return replace(self, sensors=replace(self.sensors, seed=seed))

    def describe(self) -> str:
        """The preset and its sources as Markdown lines."""
        lines = [f"- preset `{self.name}`: dt = {self.dt:g} s; {self.actuators}; {self.sensors}"]
        lines += [f"  - {s}" for s in self.sources]
        return "\n".join(lines)


def ideal(dt: float) -> PlantPreset:
    """Today's ideal loop: torques applied at once and in full, the state read exactly."""
    return PlantPreset("ideal", dt, sources=("no actuator or sensor effect",))


#: published figures of the Franka Emika Panda's torque interface
FRANKA_SOURCES = (
    "dt = 1 ms: the Franka Control Interface's 1 kHz real-time loop (libfranka, kDeltaT = 1e-3)",
    "effort limits 87 N m (joints 1-4) and 12 N m (joints 5-7): the URDF's <limit effort>, "
    "equal to Franka's published joint torque limits",
    "rate limit 1000 N m/s per joint: libfranka rate_limiting.h, kMaxTorqueRate",
    "delay 1 ms (one period): assumed; a command computed from the state at t acts from t + dt",
    "motor lag 1 ms: assumed (a torque bandwidth of about 160 Hz)",
    "position noise 2e-5 rad (1 sigma) and resolution 2 pi / 2^19 rad (1.2e-5 rad): assumed, "
    "of the order of a 19-bit absolute encoder read through a 1 kHz interface",
    "velocity: finite difference of the measured positions, low-passed at 100 Hz: an "
    "assumption of a driver that differentiates (a Franka reports its own dq; libfranka's "
    "kDefaultCutoffFrequency = 100 Hz filters the torque command, not the velocity: "
    "SafetyLimits.franka() and the benchmark's faithful plant model that)",
)


def franka_like(seed: int = 0) -> PlantPreset:
    """A Panda-like torque loop at 1 kHz (sources in :data:`FRANKA_SOURCES`)."""
    return PlantPreset(
        "franka-like",
        1e-3,
        Actuators(effort_limit="urdf", rate_limit=1000.0, time_constant=1e-3, delay=1e-3),
        Sensors(
            position_noise=2e-5,
            resolution=2.0 * np.pi / 2**19,
            velocity="finite_difference",
            velocity_cutoff=100.0,
            seed=seed,
        ),
        FRANKA_SOURCES,
    )


def _period(value: object) -> float:
    """``dt`` as a finite float > 0, or a :class:`GainError` naming it."""
    if isinstance(value, bool):
        raise GainError("dt", value, "a control period > 0 s")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GainError("dt", value, "a control period > 0 s (a number)") from None
    if not (np.isfinite(x) and x > 0):
        raise GainError("dt", value, "a control period > 0 s")
    return x


def _rise_time(value: object) -> float:
    expected = "a rise time > 0 s (the rate limit is effort limit / rise time), or None"
    if isinstance(value, bool):
        raise GainError("rise_time", value, expected)
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GainError("rise_time", value, expected) from None
    if not (np.isfinite(x) and x > 0):
        raise GainError("rise_time", value, expected)
    return x


def from_urdf(
    robot: Robot,
    dt: float,
    *,
    rate_limit: float | None = None,
    rise_time: float | None = None,
    delay_periods: int = 1,
    position_noise: float = 2e-5,
    seed: int = 0,
) -> PlantPreset:
    """A realistic preset from a robot's own URDF limits.

    Saturation at the URDF effort limits; the rate limit, when not given, lets
    a joint go from 0 to its effort limit in ``rise_time`` (default 10
    periods), rate = effort / rise_time [N m/s]; a lag of one period; a delay of
    ``delay_periods``; position noise ``position_noise`` [rad] and a velocity
    from the filtered finite difference at a cutoff of 1 / (10 dt) Hz.

    Raises:
        ArgumentError: ``robot`` is not a :class:`~ftc_pin.Robot` (a name: load it first).
        GainError: ``dt`` is not a number > 0, the robot has joints without effort
            limits, ``rise_time`` is not > 0, or both ``rate_limit`` and
            ``rise_time`` are given (the rise time only sets the rate limit).
    """
    if not isinstance(robot, Robot):
        hint = f" such as load_robot({robot!r})" if isinstance(robot, str) else ""
        raise ArgumentError("robot", robot, f"a Robot from ftc_pin.load_robot{hint}")
    dt = _period(dt)
    if rate_limit is not None and rise_time is not None:
        raise GainError(
            "rise_time",
            rise_time,
            f"None when rate_limit is given (rate_limit={rate_limit!r} N m/s; the rise time "
            "only sets the rate limit as effort / rise time): give one of the two",
        )
    lim = robot.effort_limit
    if not np.all(np.isfinite(lim)):
        bad = [n for n, e in zip(robot.joint_names, lim) if not np.isfinite(e)]
        raise GainError("effort_limit", "urdf", f"effort limits on every joint; {bad} have none")
    if rate_limit is None:
        rise = 10 * dt if rise_time is None else _rise_time(rise_time)
        rate: float | tuple[float, ...] = tuple(float(x) for x in lim / rise)
    else:
        rate = rate_limit
    if isinstance(delay_periods, bool) or not isinstance(delay_periods, int) or delay_periods < 0:
        raise GainError("delay_periods", delay_periods, "an integer >= 0")
    return PlantPreset(
        f"{robot.name}-from-urdf",
        dt,
        Actuators(effort_limit="urdf", rate_limit=rate, time_constant=dt, delay=delay_periods * dt),
        Sensors(
            position_noise=position_noise,
            velocity="finite_difference",
            velocity_cutoff=1.0 / (10.0 * dt),
            seed=seed,
        ),
        (
            "effort limits: the URDF's <limit effort>",
            "rate limit: effort limit / rise time (an assumption to adapt to the real drive)",
            "lag: one period; delay and noise as given (assumptions)",
        ),
    )
