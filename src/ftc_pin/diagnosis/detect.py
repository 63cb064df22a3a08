"""Detection, isolation and estimation of actuator faults from the momentum residual.

Per control period, the :class:`Diagnoser` reads the residual r~ of a
:class:`~ftc_pin.diagnosis.residual.ResidualGenerator` and normalises it by
per-joint thresholds h (:func:`calibrate_thresholds`): z_i = r~_i / h_i.

- **Detection**: a joint *fires* when |z_i| > 1 for ``persistence``
  consecutive samples; the first firing opens an event at that sample's time.
  Beyond the joint speed the thresholds were calibrated up to, they grow in
  proportion to the speed (the residual's noise does: the Coriolis terms see
  the velocity noise times the speed).
- **Isolation**: the event names the joints that fire at that sample (a
  joint that fires later opens its own event). The residual is decoupled
  across joints by construction (r = tau_u per joint, through a diagonal
  filter), so a fault on one joint leaves the others' residuals at their
  healthy level if the model is right. What is not right is kept out of the
  residual instead of blamed on a joint: the drives' lag and delay (the
  nominal drive model), the measured velocity's noise (the post-filter), and
  an unmodelled payload, whose residual Phi pi is predicted from the nominal
  model's payload sensitivity and subtracted (``payload.py``). With
  ``ResidualSettings.learn``, a payload that changes from run to run, the
  friction and a slowly varying offset per joint are learned online
  (``learning.py``), and the detector reads the innovation; a firing stops
  the learning of the payload and of the firing joints' terms. Limits: a
  model error of none of these shapes (wrong link masses, without learning)
  still shows on the joints it loads and can be blamed on them; the
  thresholds, calibrated on healthy runs with that error present, are what
  keeps it from firing.
- **Estimation and kind**: ``decision_window`` after the detection, each
  isolated joint's window is fitted (:func:`~ftc_pin.diagnosis.estimate.fit_fault`)
  with regressors that start at the onset, located as the change point that
  best fits r~ = a S + b T (S, T the filtered responses to a unit constant and
  to the drive torque from that sample on). The event's kind and estimate
  (e^ with its standard error for a loss of effectiveness) are fixed then.

:func:`diagnose` replays a :class:`~ftc_pin.SimulationResult`'s measured
signals and commands through a :class:`Diagnoser` and returns a
:class:`Diagnosis` (events and time series).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ArgumentError, GainError
from ..robot.model import Robot
from ..sim.result import SimulationResult
from .estimate import fit_fault, loe_estimate, sliding_loe_estimate
from .residual import ResidualGenerator, ResidualSettings, filter_response
from .thresholds import Thresholds, calibrate_thresholds, persistent_level

__all__ = [
    "Detection",
    "DetectorSettings",
    "Diagnoser",
    "Diagnosis",
    "Thresholds",
    "calibrate_thresholds",
    "diagnose",
    "persistent_level",
]


@dataclass(frozen=True)
class DetectorSettings:
    """Windows and tolerances of the :class:`Diagnoser`.

    Attributes:
        decision_window: time after a detection before its kind and estimate are fixed [s].
        lookback: how far before the detection the onset is searched [s].
        estimate_window: sliding window of the estimate time series [s].
        lock_tolerance: position range below which a detected joint counts as locked [rad].
        min_explained: the least share of the residual a fault model must explain [-].
        arm_after: the detector ignores the residual before this time [s]
            (at least the thresholds' ``skip``).
        speed_scaling: scale the thresholds by max(1, max_j |v_j| / speed)
            beyond the speed they were calibrated up to (:class:`Thresholds`).
    """

    decision_window: float = 0.15
    lookback: float = 0.1
    estimate_window: float = 0.2
    lock_tolerance: float = 2e-3
    min_explained: float = 0.8
    arm_after: float = 0.0
    speed_scaling: bool = True


@dataclass(frozen=True)
class Detection:
    """One detection event.

    Attributes:
        time: detection time [s] (the sample that completed the persistence).
        joints: the isolated joints (indices).
        kind: the fault's kind when the joints agree, else ``"unknown"``.
        estimate: per joint, the kind's parameter (e^ [-] for a loss of
            effectiveness, the stuck torque or the bias [N m], the lock position [rad]).
        std: per joint, its standard error.
        names: the joints' names.
        kinds: per joint, its kind.
        onset: per joint, the estimated onset [s].
        decided: when the kind and estimate were fixed [s].
    """

    time: float
    joints: tuple[int, ...]
    kind: str
    estimate: tuple[float, ...]
    std: tuple[float, ...]
    names: tuple[str, ...] = ()
    kinds: tuple[str, ...] = ()
    onset: tuple[float, ...] = ()
    decided: float = float("nan")

    def describe(self) -> str:
        """e.g. ``"detected panda_joint2 at 3.040 s: loss_of_effectiveness, e^ = 0.49 +- 0.02"``."""
        parts = []
        for i, name in enumerate(self.names or [str(j) for j in self.joints]):
            kind = self.kinds[i] if self.kinds else self.kind
            sym = {"loss_of_effectiveness": "e^", "stuck": "tau", "bias": "b", "locked": "q"}
            parts.append(
                f"{name}: {kind}, {sym.get(kind, 'e^')} = {self.estimate[i]:.3g} "
                f"+- {self.std[i]:.2g}"
            )
        return f"detected at {self.time:.3f} s: " + "; ".join(parts)


class Diagnoser:
    """Online fault detection, isolation and estimation (module docstring).

    Args:
        robot: the arm as the observer knows it.
        dt: control period [s].
        thresholds: :class:`Thresholds` (their residual settings are used when
            ``settings`` is None, and it stays disarmed for their ``skip``) or
            per-joint values [N m] (then persistence 5).
        settings: the residual's settings.
        detector: :class:`DetectorSettings`.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        thresholds: Thresholds | Sequence[float] | np.ndarray,
        settings: ResidualSettings | None = None,
        detector: DetectorSettings | None = None,
    ) -> None:
        self.arm_after = 0.0 if detector is None else detector.arm_after
        self.speed = None
        if isinstance(thresholds, Thresholds):
            self.speed = thresholds.speed
            h, self.persistence = thresholds.array(), thresholds.persistence
            settings = thresholds.settings if settings is None else settings
            self.arm_after = max(self.arm_after, thresholds.skip)
        else:
            h, self.persistence = np.asarray(thresholds, dtype=float), 5
        if h.shape != (robot.nv,) or not np.all(np.isfinite(h) & (h > 0)):
            raise GainError("thresholds", thresholds, f"{robot.nv} thresholds > 0 [N m]")
        self.robot = robot
        self.dt = float(dt)
        self.thresholds = h
        self.detector = DetectorSettings() if detector is None else detector
        self.generator = ResidualGenerator(robot, dt, settings)
        self.settings = self.generator.settings
        d = self.detector
        self._nd = max(1, int(round(d.decision_window / dt)))
        self._nl = max(1, int(round(d.lookback / dt)))
        self._buf: deque = deque(maxlen=self._nl + self._nd + 1)
        self.reset()

    def reset(self) -> None:
        """Back to sample 0, no events."""
        self.generator.reset()
        self._buf.clear()
        self._k = 0
        self._count = np.zeros(self.robot.nv, dtype=int)
        self.latched = np.zeros(self.robot.nv, dtype=bool)
        self._pending: list[tuple[int, tuple[int, ...]]] = []
        self._onsets: dict[int, int] = {}
        self.events: list[Detection] = []
        self.normalised = np.zeros(self.robot.nv)
        self.scale = 1.0

    @property
    def residual(self) -> np.ndarray:
        """The last residual r~ [N m] (with learning, its innovation)."""
        return self.generator.residual.copy()

    def update(
        self, q: np.ndarray, v: np.ndarray, tau_cmd: np.ndarray, *, check: bool = True
    ) -> list[Detection]:
        """Take one sample (measured q [rad], v [rad/s], command [N m]).

        Returns:
            The events whose kind and estimate were fixed at this sample (usually none).
        """
        r = self.generator.update(q, v, tau_cmd, check=check)
        g = self.generator
        self._buf.append((r, g.observer.torque.copy(), np.array(q, dtype=float), g.regressor))
        scale = 1.0
        if self.speed and self.detector.speed_scaling:
            scale = max(1.0, float(np.max(np.abs(v))) / self.speed)
        self.scale = scale
        z = r / (self.thresholds * scale)
        self.normalised = z
        t = self._k * self.dt
        if t >= self.arm_after:
            self._count = np.where(np.abs(z) > 1.0, self._count + 1, 0)
        fire = (self._count >= self.persistence) & ~self.latched
        if fire.any():
            joints = tuple(int(i) for i in np.flatnonzero(fire))
            self.latched |= fire
            self.generator.freeze(joints)  # the fault is not learned as model
            self._pending.append((self._k, joints))
        done = []
        while self._pending and self._k - self._pending[0][0] >= self._nd:
            done.append(self._decide(*self._pending.pop(0)))
        self._k += 1
        return done

    def finish(self) -> list[Detection]:
        """Fix the pending events with the data so far (end of a run); return them."""
        done = [self._decide(*p) for p in self._pending]
        self._pending = []
        return done

    def _window(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        r, tau, q, reg = (np.array(x) for x in zip(*self._buf))
        return r, tau, q, reg, self._k - len(self._buf) + 1

    def _decide(self, k_det: int, joints: tuple[int, ...]) -> Detection:
        r, tau, q, _, k_first = self._window()
        s, d = self.settings, self.detector
        gain = self.generator.gain
        kinds, est, std, onset = [], [], [], []
        for i in joints:
            start = max(0, k_det - self._nl - k_first)
            det = k_det - k_first
            k0 = start + _locate_onset(
                r[start:, i], tau[start:, i], det - start, self.dt, gain[i], s
            )
            u = tau[k0:, i]
            T = filter_response(u, self.dt, gain[i], s.filter_gain, s.filter_stages, s.sensors)
            S = filter_response(
                np.ones_like(u), self.dt, gain[i], s.filter_gain, s.filter_stages, s.sensors
            )
            fit = fit_fault(
                r[k0:, i],
                T,
                q[max(det, 0) :, i],
                step=S,
                lock_tolerance=d.lock_tolerance,
                min_explained=d.min_explained,
            )
            kinds.append(fit.kind)
            est.append(fit.estimate)
            std.append(fit.std)
            onset.append((k0 + k_first) * self.dt)
            self._onsets[i] = k0 + k_first
        kind = kinds[0] if len(set(kinds)) == 1 else "unknown"
        ev = Detection(
            time=k_det * self.dt,
            joints=joints,
            kind=kind,
            estimate=tuple(est),
            std=tuple(std),
            names=tuple(self.robot.joint_names[i] for i in joints),
            kinds=tuple(kinds),
            onset=tuple(onset),
            decided=(k_first + len(r) - 1) * self.dt,
        )
        self.events.append(ev)
        return ev

    def estimate(self, joint: int | str) -> tuple[float, float]:
        """The current effectiveness e^ of a detected joint and its standard error.

        Least squares over the buffered ``lookback + decision_window`` of data:
        with the regressor from the joint's onset while the onset is in it,
        with the running regressor afterwards (the onset's transient has
        decayed by then). Returns (1, 0) for a joint without detection.
        """
        i = self.robot.joint_index(joint)
        if not self.latched[i] or len(self._buf) < 3:
            return 1.0, 0.0
        r, tau, _, reg, k_first = self._window()
        s = self.settings
        g = self.generator.gain[i]
        k0 = self._onsets.get(i)
        if k0 is None:  # detected, not decided yet
            k0 = k_first + _locate_onset(r[:, i], tau[:, i], len(r) - 1, self.dt, g, s)
        if k0 >= k_first:
            j = k0 - k_first
            T = filter_response(tau[j:, i], self.dt, g, s.filter_gain, s.filter_stages, s.sensors)
            e, sd = loe_estimate(r[j:, i], T)
        else:
            e, sd = loe_estimate(r[:, i], reg[:, i])
        return float(e), float(sd)


def _locate_onset(
    r: np.ndarray, tau: np.ndarray, k_det: int, dt: float, gain: float, s: ResidualSettings
) -> int:
    """The change point in [0, k_det] that best fits r = a S + b T (least squares over all of r).

    A coarse grid (about 40 candidates) first, then every sample around its best.
    """
    last = max(k_det, 0)
    step = max(1, (last + 1) // 40)
    best = _best_onset(r, tau, np.arange(0, last + 1, step), dt, gain, s)
    if step > 1:
        fine = np.arange(max(0, best - step + 1), min(last, best + step - 1) + 1)
        best = _best_onset(r, tau, fine, dt, gain, s)
    return best


def _best_onset(
    r: np.ndarray, tau: np.ndarray, cands: np.ndarray, dt: float, gain: float, s: ResidualSettings
) -> int:
    mask = (np.arange(r.shape[0])[:, None] >= cands[None, :]).astype(float)
    T = filter_response(tau[:, None] * mask, dt, gain, s.filter_gain, s.filter_stages, s.sensors)
    S = filter_response(mask, dt, gain, s.filter_gain, s.filter_stages, s.sensors)
    best, best_rss = int(cands[0]), np.inf
    for j, k0 in enumerate(cands):
        A = np.column_stack([S[:, j], T[:, j]])
        coef, *_ = np.linalg.lstsq(A, r, rcond=None)
        e = r - A @ coef
        rss = float(e @ e)
        if rss < best_rss:
            best, best_rss = int(k0), rss
    return best


@dataclass(frozen=True, eq=False)
class Diagnosis:
    """The diagnosis of a run: events and time series (one row per control sample).

    Attributes:
        t: sample times [s].
        residual: r~, the filtered, payload-compensated residual [N m] (with
            learning, its innovation).
        raw: the observer's own residual r [N m].
        regressor: the LOE regressor [N m] (r~ = (e - 1) regressor after a loss).
        normalised: r~ / thresholds [-].
        estimate: sliding-window e^ per joint [-] (meaningful once a loss is detected).
        estimate_std: its standard error [-].
        thresholds: h per joint [N m].
        events: the detections, in time order.
        joint_names: the robot's joint names.
    """

    t: np.ndarray
    residual: np.ndarray
    raw: np.ndarray
    regressor: np.ndarray
    normalised: np.ndarray
    estimate: np.ndarray
    estimate_std: np.ndarray
    thresholds: np.ndarray
    events: tuple[Detection, ...]
    joint_names: tuple[str, ...]
    settings: ResidualSettings = field(default_factory=ResidualSettings)

    def _index(self, joint: int | str) -> int:
        return self.joint_names.index(joint) if isinstance(joint, str) else int(joint)

    def first_detection(self, joint: int | str) -> float | None:
        """Time of the first event naming ``joint`` [s], or None."""
        i = self._index(joint)
        return next((ev.time for ev in self.events if i in ev.joints), None)

    def first_detections(self) -> dict[str, float]:
        """Joint name -> its first detection time [s], for the detected joints."""
        out: dict[str, float] = {}
        for ev in self.events:
            for j in ev.joints:
                out.setdefault(self.joint_names[j], ev.time)
        return out

    def detected_joints(self) -> tuple[int, ...]:
        """Indices of the joints named by any event, sorted."""
        return tuple(sorted({j for ev in self.events for j in ev.joints}))

    def series(self) -> dict[str, np.ndarray]:
        """The time series as a dict of arrays."""
        names = ("t", "residual", "raw", "regressor", "normalised", "estimate", "estimate_std")
        return {k: getattr(self, k) for k in names}

    def summary(self) -> str:
        """One line per event (or that there was none)."""
        if not self.events:
            return "no detection"
        return "\n".join(ev.describe() for ev in self.events)


def diagnose(
    result: SimulationResult,
    observer_gain: float | Sequence[float] | None = None,
    thresholds: Thresholds | Sequence[float] | np.ndarray | None = None,
    *,
    settings: ResidualSettings | None = None,
    detector: DetectorSettings | None = None,
) -> Diagnosis:
    """Diagnose a run offline: replay its measured signals and commands in a :class:`Diagnoser`.

    The diagnoser reads ``result.q_meas``, ``result.v_meas`` and
    ``result.tau_cmd`` (what a controller would have had), never the true state.

    Args:
        result: a :class:`~ftc_pin.SimulationResult`.
        observer_gain: K_O [1/s]; None takes it from ``settings`` or from the
            thresholds' settings.
        thresholds: :class:`Thresholds` (from :func:`calibrate_thresholds`) or
            per-joint values [N m].
        settings: the residual's settings (default: the thresholds').
        detector: :class:`DetectorSettings`.

    Raises:
        ArgumentError: ``result`` is not a :class:`~ftc_pin.SimulationResult`.
        GainError: no thresholds, or a gain other than the one the thresholds were calibrated for.
    """
    from dataclasses import replace

    if not isinstance(result, SimulationResult):
        raise ArgumentError(
            "result", result, "a SimulationResult (from ftc_pin.simulate, run or load_result)"
        )
    if thresholds is None:
        raise GainError("thresholds", None, "Thresholds from calibrate_thresholds, or values [N m]")
    if settings is None and isinstance(thresholds, Thresholds):
        settings = thresholds.settings
    settings = ResidualSettings() if settings is None else settings
    if observer_gain is not None:
        if isinstance(thresholds, Thresholds) and thresholds.settings is not None:
            cal = np.broadcast_to(np.asarray(thresholds.settings.gain, float), (result.robot.nv,))
            if not np.allclose(cal, np.broadcast_to(np.asarray(observer_gain, float), cal.shape)):
                raise GainError(
                    "observer_gain",
                    observer_gain,
                    f"the gain the thresholds were calibrated for ({thresholds.settings.gain})",
                )
        g = observer_gain if np.ndim(observer_gain) == 0 else tuple(observer_gain)  # type: ignore[arg-type]
        settings = replace(settings, gain=g)
    diag = Diagnoser(result.robot, result.dt, thresholds, settings, detector)
    qm = result.q if result.q_meas is None else result.q_meas
    vm = result.v if result.v_meas is None else result.v_meas
    N, n = qm.shape
    res, raw, reg, z = (np.empty((N, n)) for _ in range(4))
    gen = diag.generator
    for k in range(N):
        diag.update(qm[k], vm[k], result.tau_cmd[k], check=k == 0)
        res[k], raw[k], reg[k], z[k] = gen.residual, gen.raw, gen.regressor, diag.normalised
    diag.finish()
    w = max(3, int(round(diag.detector.estimate_window / result.dt)))
    est, std = sliding_loe_estimate(res, reg, w)
    return Diagnosis(
        t=np.asarray(result.t),
        residual=res,
        raw=raw,
        regressor=reg,
        normalised=z,
        estimate=est,
        estimate_std=std,
        thresholds=diag.thresholds.copy(),
        events=tuple(sorted(diag.events, key=lambda ev: ev.time)),
        joint_names=result.robot.joint_names,
        settings=diag.settings,
    )
