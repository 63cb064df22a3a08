"""Per-joint residual thresholds calibrated on healthy runs, and what they promise.

See :func:`calibrate_thresholds` for the two methods and
:meth:`Thresholds.guarantee` for the statement that goes with each.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import GainError
from .residual import ResidualSettings

__all__ = ["Thresholds", "calibrate_thresholds", "persistent_level"]

_EULER = 0.5772156649015329


def persistent_level(residual: np.ndarray, persistence: int) -> np.ndarray:
    """s_k = min of |r| over the last ``persistence`` samples, per joint.

    An alarm with persistence p fires at threshold h exactly when some
    s_k > h, so max_k s_k is the largest threshold a run would have crossed.

    Args:
        residual: shape (N, nv) [N m].
        persistence: p >= 1 samples.

    Returns:
        Shape (N - p + 1, nv) [N m].
    """
    a = np.abs(np.asarray(residual, dtype=float))
    p = int(persistence)
    if p < 1:
        raise GainError("persistence", persistence, "an integer >= 1")
    if a.shape[0] < p:
        return np.zeros((0, a.shape[1]))
    win = np.lib.stride_tricks.sliding_window_view(a, p, axis=0)
    return win.min(axis=-1)


@dataclass(frozen=True)
class Thresholds:
    """Per-joint thresholds on the residual, with how they were obtained.

    Attributes:
        values: h_i [N m], one per joint.
        method: ``"max"`` or ``"gumbel"`` (:func:`calibrate_thresholds`).
        margin: the factor applied [-].
        persistence: consecutive samples over threshold to fire.
        false_alarm_rate_per_hour: the target rate, all joints together [1/h].
        healthy_time: simulated healthy time the calibration used [s].
        observed_max: per joint, the largest persistent level seen in that data [N m].
        settings: the residual the thresholds were calibrated for.
        skip: start-up time left out of each run [s]; a :class:`~ftc_pin.diagnosis.Diagnoser`
            with these thresholds stays disarmed as long.
        speed: the largest measured joint speed max_j |v_j| in the calibration
            data [rad/s], or None. The residual's noise grows with speed (the
            Coriolis terms are evaluated on the noisy velocity), so the
            thresholds are only calibrated up to it; the diagnoser scales them
            by max(1, max_j |v_j| / speed) beyond it.
    """

    values: tuple[float, ...]
    method: str
    margin: float
    persistence: int
    false_alarm_rate_per_hour: float
    healthy_time: float
    observed_max: tuple[float, ...]
    settings: ResidualSettings | None = None
    skip: float = 0.0
    speed: float | None = None

    def array(self) -> np.ndarray:
        """The thresholds as an array [N m]."""
        return np.asarray(self.values, dtype=float)

    def guarantee(self) -> str:
        """What the calibration does and does not promise, in one paragraph."""
        hours = self.healthy_time / 3600.0
        base = (
            f"calibrated on {self.healthy_time:.0f} s ({hours:.3g} h) of simulated healthy "
            f"operation, persistence {self.persistence} samples, method {self.method!r}, "
            f"margin {self.margin:g}, the first {self.skip:g} s of each run left out"
            + (
                ""
                if self.speed is None
                else f", joint speeds up to {self.speed:.3g} rad/s (scaled beyond)"
            )
            + ". "
        )
        if self.method == "max":
            return base + (
                "Every threshold is above anything seen in that data, so it raised no alarm; "
                "that alone bounds nothing beyond it. A rate is only supported by separate "
                "healthy data: zero alarms in T hours gives a rate below 3/T per hour at 95 % "
                "confidence (metrics.false_alarm_rate_bound)."
            )
        return base + (
            f"Each joint's threshold extrapolates a Gumbel law fitted (by moments) to the "
            f"block maxima, to {self.false_alarm_rate_per_hour:g} false alarms per hour shared "
            "equally among the joints; the extrapolation assumes independent, identically "
            "distributed blocks and a Gumbel tail, which the data cannot confirm that far out."
        )


def calibrate_thresholds(
    residual_runs: Sequence[np.ndarray],
    false_alarm_rate_per_hour: float,
    dt: float,
    *,
    method: str = "max",
    margin: float = 1.5,
    persistence: int = 5,
    block: float = 1.0,
    skip: float = 0.0,
    settings: ResidualSettings | None = None,
    speeds: Sequence[np.ndarray] | None = None,
    floor: float | Sequence[float] | np.ndarray = 0.0,
) -> Thresholds:
    """Per-joint thresholds from healthy residual runs.

    Methods (s_k = :func:`persistent_level` of each run, after ``skip`` seconds):

    Both are raised to ``floor`` where below it.

    - ``"max"``: h_i = margin x max over all runs of s_{k,i}. The target rate
      is recorded but not used: this method promises no rate by itself (see
      :meth:`Thresholds.guarantee`).
    - ``"gumbel"``: the maxima of s_i over blocks of ``block`` seconds get a
      Gumbel law by moments (scale beta = std sqrt(6) / pi, location mu =
      mean - 0.5772 beta); with a per-joint rate lambda / nv per hour, a block
      may exceed h_i with probability p = lambda block / (3600 nv), so
      h_i = margin x (mu - beta ln(-ln(1 - p))), and at least the observed maximum.

    Args:
        residual_runs: healthy residuals r~, each (N, nv) [N m].
        false_alarm_rate_per_hour: target rate, all joints together [1/h].
        dt: control period [s].
        method: ``"max"`` or ``"gumbel"``.
        margin: factor >= 1 [-].
        persistence: consecutive samples over threshold to fire.
        block: block length for ``"gumbel"`` [s].
        skip: start-up time of each run left out [s] (the detector must be
            disarmed as long; 0 when the observer starts at rest).
        settings: the residual's settings, stored with the thresholds.
        speeds: the runs' measured velocities (N, nv) [rad/s], to record the
            largest speed the thresholds cover (:attr:`Thresholds.speed`).
        floor: the smallest threshold per joint (or one for all) [N m]: below
            some level the residual is made of model errors that healthy motion
            hardly excites (a payload's weakly excited inertia, the sensor
            model's approximation) but a fault's motion does; a floor keeps them
            from being blamed on a healthy joint.

    Returns:
        :class:`Thresholds`.
    """
    if method not in ("max", "gumbel"):
        raise GainError("method", method, "'max' or 'gumbel'")
    if not (np.isfinite(margin) and margin > 0):
        raise GainError("margin", margin, "a factor > 0")
    rate = float(false_alarm_rate_per_hour)
    if not (np.isfinite(rate) and rate > 0):
        raise GainError("false_alarm_rate_per_hour", rate, "a rate > 0 per hour")
    if not residual_runs:
        raise GainError("residual_runs", residual_runs, "at least one healthy run")
    k0 = int(round(skip / dt))
    levels = [persistent_level(np.asarray(r)[k0:], persistence) for r in residual_runs]
    nv = levels[0].shape[1]
    healthy = sum(lv.shape[0] for lv in levels) * dt
    if not any(lv.size for lv in levels):
        raise GainError(
            "residual_runs", "too short", f"runs longer than skip + {persistence} samples"
        )
    observed = np.max([lv.max(axis=0) for lv in levels if lv.size], axis=0)
    if method == "max":
        h = margin * observed
    else:
        nb = max(1, int(round(block / dt)))
        maxima = np.concatenate(
            [lv[: (lv.shape[0] // nb) * nb].reshape(-1, nb, nv).max(axis=1) for lv in levels]
        )
        if maxima.shape[0] < 10:
            raise GainError(
                "block", block, f"blocks short enough for >= 10 maxima (got {len(maxima)})"
            )
        beta = maxima.std(axis=0, ddof=1) * np.sqrt(6.0) / np.pi
        mu = maxima.mean(axis=0) - _EULER * beta
        p = rate * block / (3600.0 * nv)
        h = margin * np.maximum(mu - beta * np.log(-np.log1p(-p)), observed)
    h = np.maximum(h, np.broadcast_to(np.asarray(floor, dtype=float), h.shape))
    return Thresholds(
        values=tuple(float(x) for x in h),
        method=method,
        margin=float(margin),
        persistence=int(persistence),
        false_alarm_rate_per_hour=rate,
        healthy_time=float(healthy),
        observed_max=tuple(float(x) for x in observed),
        settings=settings,
        skip=float(skip),
        speed=None
        if speeds is None
        else float(max(np.abs(np.asarray(v)[k0:]).max() for v in speeds)),
    )
