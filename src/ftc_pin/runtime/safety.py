"""The safety layer: the last stage before a command leaves, by the robot's own rules.

The rules are libfranka's (``include/franka/rate_limiting.h``, ``src/rate_limiting.cpp``)
and the arm's URDF:

- **torque rate**: ``kMaxTorqueRate`` = 1000 N m/s per joint. libfranka's
  ``limitRate`` clamps each joint's change to ``max_rate * dt`` from the last
  command sent; its rate limiting is *off* by default, and the robot answers a
  faster change with a ``controller_torque_discontinuity`` reflex that ends the
  motion. ``torque_rate="limit"`` applies ``limitRate``; ``"stop"`` stops at the
  first period past the limit (the robot's own reflex, caught one period early).
  With ``"limit"``, a command rate-limited in at least ``chatter_fraction`` of
  the last ``chatter_periods`` periods is a chattering controller (or one that
  asks for more than the drive can give, for that long): the layer stops it;
- **command filter**: libfranka's ``lowpassFilter`` (``src/lowpass_filter.cpp``)
  on each joint's command, ``y = g u + (1 - g) y_last`` with
  ``g = dt / (dt + 1 / (2 pi f_c))`` and ``y_last`` the last command that left,
  applied first, as libfranka's callback ``Robot::control`` does at its default
  ``kDefaultCutoffFrequency`` = 100 Hz (``src/control_loop.cpp``; pylibfranka's
  ``start_torque_control`` filters nothing, so on a robot this is where it
  happens). ``cutoff_frequency=None`` (default) leaves the command unfiltered;
- **torque range**: the URDF effort limits (``"clip"`` or ``"stop"``);
- **joint positions**: a stop ``position_margin`` [rad] inside the URDF limits;
- **joint velocities**: a stop above ``velocity_fraction`` of the URDF limits;
- **watchdog**: a stop when the robot's clock advances by more than
  ``watchdog_periods`` periods between two readings (missed cycles);
- **divergence**: a non-finite command or measurement stops at once;
- **a detected fault**, when ``stop_on_fault`` is set and the loop has a monitor.

The layer sees what leaves: the *wire* torque (on a Franka, the controller's
torque minus the gravity the robot adds itself) and the *measured* state.

``mode="enforce"`` acts (a robot's default); ``mode="record"`` only records what
it would have done (:func:`ftc_pin.simulate`'s default, so that a run's torques
are untouched): :func:`ftc_pin.runtime.audit.audit` applies the same rules to a
whole recorded run at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..exceptions import GainError
from ..robot.model import Robot
from . import safety_kernels as _kernels
from .safety_report import SafetyReport, Trip, _first_of_each

__all__ = [
    "KDEFAULT_CUTOFF_FREQUENCY",
    "KMAX_TORQUE_RATE",
    "MAX_CHATTER_PERIODS",
    "MAX_WATCHDOG_PERIODS",
    "SafetyLayer",
    "SafetyLimits",
    "SafetyReport",
    "Trip",
]

#: libfranka's ``kMaxTorqueRate`` [N m/s], the same on every joint
KMAX_TORQUE_RATE = 1000.0

#: the longest chatter window [periods] (1000 s at 1 kHz); the layer keeps one flag (a byte)
#: per period
MAX_CHATTER_PERIODS = 1_000_000

#: libfranka's ``kDefaultCutoffFrequency`` [Hz] of its command low-pass
KDEFAULT_CUTOFF_FREQUENCY = 100.0

#: the longest watchdog gap [periods] (10 s at 1 kHz); ``watchdog_periods=None`` switches it off
MAX_WATCHDOG_PERIODS = 10_000

RateAction = Literal["limit", "stop", "off"]
RangeAction = Literal["clip", "stop", "off"]
Mode = Literal["enforce", "record"]


@dataclass(frozen=True)
class SafetyLimits:
    """What the safety layer enforces (module docstring); every limit can be switched off.

    Attributes:
        mode: ``"enforce"`` (act) or ``"record"`` (only record what it would do).
        max_torque_rate: [N m/s] per joint (one value or nv values).
        torque_rate: ``"limit"`` (libfranka's ``limitRate``), ``"stop"`` or ``"off"``.
        chatter_periods, chatter_fraction: with ``"limit"``, stop when the limit
            bound in at least this fraction of the last this many periods (at
            most :data:`MAX_CHATTER_PERIODS`; ``chatter_periods=None``: never,
            as a robot that rate-limits does not stop for it).
        cutoff_frequency: libfranka's command low-pass [Hz], applied before the
            other rules (None: off; module docstring).
        torque: ``"clip"`` to the URDF effort limits, ``"stop"`` past them, or ``"off"``.
        position_margin: stop this close to a URDF position limit [rad] (None: off).
        velocity_fraction: stop above this fraction of a URDF velocity limit (None: off).
        watchdog_periods: stop when more than this many periods pass between two
            readings (None: off; at most :data:`MAX_WATCHDOG_PERIODS`).
        stop_on_fault: stop when the loop's monitor reports a fault.
    """

    mode: Mode = "enforce"
    max_torque_rate: float | tuple[float, ...] = KMAX_TORQUE_RATE
    torque_rate: RateAction = "limit"
    chatter_periods: int | None = 50
    chatter_fraction: float = 0.5
    torque: RangeAction = "clip"
    position_margin: float | None = 0.01
    velocity_fraction: float | None = 1.0
    watchdog_periods: int | None = 5
    stop_on_fault: bool = False
    cutoff_frequency: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.mode, str) or self.mode not in ("enforce", "record"):
            raise GainError("SafetyLimits.mode", self.mode, "'enforce' or 'record'")
        rate = self.torque_rate
        if not isinstance(rate, str) or rate not in ("limit", "stop", "off"):
            raise GainError(
                "SafetyLimits.torque_rate", self.torque_rate, "'limit', 'stop' or 'off'"
            )
        if not isinstance(self.torque, str) or self.torque not in ("clip", "stop", "off"):
            raise GainError("SafetyLimits.torque", self.torque, "'clip', 'stop' or 'off'")
        try:
            rate = np.atleast_1d(np.asarray(self.max_torque_rate, dtype=float))
        except (TypeError, ValueError):
            rate = np.array([math.nan])
        if rate.ndim != 1 or not np.all(np.isfinite(rate) & (rate > 0)):
            raise GainError("SafetyLimits.max_torque_rate", self.max_torque_rate, "rates > 0 N m/s")
        if self.chatter_periods is not None:
            _count(
                "SafetyLimits.chatter_periods",
                self.chatter_periods,
                MAX_CHATTER_PERIODS,
                " (None: no chattering stop)",
            )
        fc = self.cutoff_frequency
        if fc is not None and (
            isinstance(fc, bool)
            or not (isinstance(fc, (int, float)) and math.isfinite(fc) and fc > 0)
        ):
            raise GainError(
                "SafetyLimits.cutoff_frequency", fc, "a cutoff > 0 Hz (libfranka's: 100), or None"
            )
        f = self.chatter_fraction
        if isinstance(f, bool) or not (isinstance(f, (int, float)) and 0 < f <= 1):
            raise GainError("SafetyLimits.chatter_fraction", f, "a fraction in (0, 1]")
        if not isinstance(self.stop_on_fault, bool):
            raise GainError("SafetyLimits.stop_on_fault", self.stop_on_fault, "True or False")
        if self.watchdog_periods is not None:
            _count(
                "SafetyLimits.watchdog_periods",
                self.watchdog_periods,
                MAX_WATCHDOG_PERIODS,
                " (None switches the watchdog off)",
            )
        for name, x in (
            ("position_margin", self.position_margin),
            ("velocity_fraction", self.velocity_fraction),
        ):
            if x is not None and (
                isinstance(x, bool)
                or not (isinstance(x, (int, float)) and math.isfinite(x) and x >= 0)
            ):
                raise GainError(f"SafetyLimits.{name}", x, "a finite number >= 0, or None")

    @classmethod
    def record_only(cls) -> SafetyLimits:
        """The same rules, recording what they would do without acting."""
        return cls(mode="record")

    @classmethod
    def franka(cls, *, limit_rate: bool = False) -> SafetyLimits:
        """A Franka's own rules, as a simulated plant must follow them (they stop the run).

        libfranka's default command path: the 100 Hz low-pass on the command,
        its ``limitRate`` only with ``limit_rate=True`` (its default is off);
        then the robot's reflexes, each an abort: a torque rate over
        ``kMaxTorqueRate`` (1000 N m/s, ``controller_torque_discontinuity``;
        never with ``limit_rate``), a torque past the joint's limit, a joint
        speed past its limit (the Panda: 2.175 / 2.61 rad/s), a joint past its
        position limit. No watchdog (the simulated clock does not jump) and no
        chattering stop (the robot has none).
        """
        return cls(
            mode="enforce",
            torque_rate="limit" if limit_rate else "stop",
            chatter_periods=None,
            torque="stop",
            position_margin=0.0,
            velocity_fraction=1.0,
            watchdog_periods=None,
            cutoff_frequency=KDEFAULT_CUTOFF_FREQUENCY,
        )


def _count(name: str, x: object, most: int, hint: str = "") -> None:
    if isinstance(x, bool) or not isinstance(x, int) or not 1 <= x <= most:
        raise GainError(name, x, f"an integer in 1..{most}{hint}")


class SafetyLayer:
    """The rules of :class:`SafetyLimits` for one arm at one control period.

    Args:
        robot: the arm (its URDF effort, position and velocity limits).
        dt: control period [s].
        limits: the limits (default: enforce everything, libfranka's rate).
    """

    def __init__(self, robot: Robot, dt: float, limits: SafetyLimits | None = None) -> None:
        self.limits = SafetyLimits() if limits is None else limits
        if not isinstance(self.limits, SafetyLimits):
            raise GainError("safety", limits, "a SafetyLimits")
        n = robot.nv
        self.names = robot.joint_names
        self.dt = float(dt)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise GainError("dt", dt, "a control period > 0 s")
        lim = self.limits
        rate = np.asarray(lim.max_torque_rate, dtype=float)
        if rate.ndim and rate.shape != (n,):
            raise GainError(
                "SafetyLimits.max_torque_rate",
                lim.max_torque_rate,
                f"one rate or {n}, one per joint",
            )
        self.max_step = np.broadcast_to(rate * self.dt, (n,)).copy()
        self.effort = robot.effort_limit.copy()
        m = lim.position_margin
        self.lower = robot.lower_position_limit + (m if m is not None else -np.inf)
        self.upper = robot.upper_position_limit - (m if m is not None else -np.inf)
        f = lim.velocity_fraction
        self.vmax = robot.velocity_limit * f if f is not None else np.full(n, np.inf)
        self.vmax[~np.isfinite(self.vmax)] = np.inf
        self.enforce = lim.mode == "enforce"
        self._clip = self.enforce and lim.torque == "clip"
        self._rate = lim.torque_rate != "off"
        self._limit = self.enforce and lim.torque_rate == "limit"
        self._zeros = np.zeros(n)
        self._over = np.zeros(n, dtype=bool)
        self._bind = np.zeros(n, dtype=bool)
        periods = lim.chatter_periods or 1
        self._need = (
            max(1, math.ceil(lim.chatter_fraction * periods - 1e-9))
            if lim.chatter_periods is not None
            else periods + 1  # never reached
        )
        fc = lim.cutoff_frequency
        #: libfranka's low-pass gain (1: no filter)
        self.gain = 1.0 if fc is None else self.dt / (self.dt + 1.0 / (2.0 * math.pi * fc))
        self.reset()

    @property
    def held(self) -> np.ndarray | None:
        """The last command that left (None before the first)."""
        return self._last

    @property
    def chatter_need(self) -> int:
        """Rate-limited periods in the window that make a chattering trip."""
        return self._need

    def reset(self, last: np.ndarray | None = None) -> None:
        """Before a run; ``last``: the command the robot holds now (None: the first one)."""
        self._last = None if last is None else np.array(last, dtype=float)
        self._hist = np.zeros(self.limits.chatter_periods or 1, dtype=bool)
        self._count = 0
        self._chattered = False
        self._t_prev: float | None = None
        self.trip: Trip | None = None
        self.trips: list[Trip] = []
        self._rate_rows: list[tuple[int, np.ndarray]] = []
        self._clip_rows: list[tuple[int, np.ndarray]] = []

    # -------------------------------------------------------------- one period
    def _stop(self, t: float, k: int, rule: str, i: int, value: float, limit: float, why: str):
        joint = self.names[i] if i >= 0 else ""
        trip = Trip(float(t), int(k), rule, joint, float(value), float(limit), why)
        self.trips.append(trip)
        if self.enforce and self.trip is None:
            self.trip = trip

    def check_state(self, k: int, t: float, q: np.ndarray, v: np.ndarray) -> bool:
        """The measured state's rules at period ``k``; False when the layer stops here."""
        if self._t_prev is not None and self.limits.watchdog_periods is not None:
            gap = (t - self._t_prev) / self.dt
            if gap > self.limits.watchdog_periods + 0.5:
                self._stop(
                    t,
                    k,
                    "watchdog",
                    -1,
                    gap,
                    self.limits.watchdog_periods,
                    f"{gap:.1f} periods since the last reading",
                )
        self._t_prev = t
        bad, pos, vel = _kernels.check_state(q, v, self.lower, self.upper, self.vmax)
        if bad >= 0:
            self._stop(t, k, "non_finite", -1, math.nan, 0.0, "the measured state is not finite")
            return False
        if pos >= 0:
            i = pos
            lim = self.lower[i] if q[i] < self.lower[i] else self.upper[i]
            self._stop(
                t,
                k,
                "position_limit",
                i,
                q[i],
                lim,
                f"q = {q[i]:.4f} rad is past {lim:.4f} rad (margin included)",
            )
        if vel >= 0:
            i = vel
            self._stop(
                t,
                k,
                "velocity_limit",
                i,
                v[i],
                self.vmax[i],
                f"|v| = {abs(v[i]):.3f} rad/s > {self.vmax[i]:.3f} rad/s",
            )
        return self.trip is None

    def filter(self, k: int, t: float, tau: np.ndarray) -> np.ndarray:
        """The command that may leave at period ``k`` (a new array); sets :attr:`trip`."""
        lim = self.limits
        has_last = self._last is not None
        last = self._last if has_last else self._zeros
        if self.gain != 1.0 and has_last:  # libfranka's lowpassFilter, before the other rules
            filtered = np.empty(tau.shape)
            _kernels.lowpass(tau, last, self.gain, filtered)  # gain tau + (1 - gain) last
            tau = filtered
        out = np.empty_like(tau)
        over, bind = self._over, self._bind
        bad, first_over, worst = _kernels.filter_command(
            tau,
            last,
            has_last,
            self.max_step,
            self.effort,
            self._clip,
            self._limit,
            self._rate,
            out,
            over,
            bind,
        )
        if bad >= 0:
            self._stop(t, k, "non_finite", bad, tau[bad], 0.0, "the command is not finite")
            return last.copy()
        if first_over >= 0:
            self._clip_rows.append((k, over.copy()))
            if lim.torque == "stop":
                i = first_over
                self._stop(
                    t,
                    k,
                    "torque_range",
                    i,
                    tau[i],
                    self.effort[i],
                    f"|tau| = {abs(tau[i]):.3g} N m > {self.effort[i]:.3g} N m",
                )
        if self._rate:
            slot = k % (lim.chatter_periods or 1)
            bound = worst >= 0
            self._count += int(bound) - int(self._hist[slot])
            self._hist[slot] = bound
            if bound:
                self._rate_rows.append((k, bind.copy()))
                i = worst
                step = (
                    tau[i] if not self._clip else min(max(tau[i], -self.effort[i]), self.effort[i])
                ) - last[i]
                rate = step / self.dt
                if lim.torque_rate == "stop":
                    self._stop(
                        t,
                        k,
                        "torque_rate",
                        i,
                        rate,
                        self.max_step[i] / self.dt,
                        f"{abs(rate):.3g} N m/s > {self.max_step[i] / self.dt:.3g} N m/s",
                    )
                elif (
                    lim.chatter_periods is not None
                    and not self._chattered
                    and self._count >= self._need
                ):
                    self._chattered = True  # one chattering trip per run
                    self._stop(
                        t,
                        k,
                        "chattering",
                        i,
                        rate,
                        self.max_step[i] / self.dt,
                        f"rate-limited in {self._count} of the last "
                        f"{lim.chatter_periods} periods (asked {abs(rate):.3g} N m/s)",
                    )
        self._last = out if self.enforce else tau.copy()
        return out

    def reject(self, k: int, t: float, tau: np.ndarray) -> np.ndarray:
        """A command that is not finite or runs away (|tau| >= 1e12): stop; the last safe one.

        Returns:
            The command to send instead: the last one that left (zeros at the start).
        """
        bad = np.flatnonzero(~np.isfinite(tau) | (np.abs(tau) >= 1e12))
        i = int(bad[0]) if bad.size else int(np.argmax(np.abs(tau)))
        why = "not finite" if not np.isfinite(tau[i]) else "runs away"
        self._stop(t, k, "non_finite", i, tau[i], 1e12, f"the controller's command {why}")
        return (self._zeros if self._last is None else self._last).copy()

    def stop_for_fault(self, k: int, t: float, joint: int, detail: str) -> None:
        """A monitor's detection (only with ``stop_on_fault``)."""
        if self.limits.stop_on_fault:
            self._stop(t, k, "fault_detected", joint, math.nan, math.nan, detail)

    def report(self, n_rows: int, stopped: bool) -> SafetyReport:
        """What happened over ``n_rows`` periods (an online run)."""
        n = len(self.names)
        rate = np.zeros((n_rows, n), dtype=bool)
        clip = np.zeros((n_rows, n), dtype=bool)
        for k, row in self._rate_rows:
            if k < n_rows:
                rate[k] = row
        for k, row in self._clip_rows:
            if k < n_rows:
                clip[k] = row
        trips = _first_of_each(list(self.trips))
        return SafetyReport(self.limits.mode, self.limits, trips, rate, clip, stopped)
