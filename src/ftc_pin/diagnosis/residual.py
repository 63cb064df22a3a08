"""The residual the detector reads: observer, post-filter and payload compensation in one place.

:class:`ResidualGenerator` chains, per control period,

1. the :class:`~ftc_pin.diagnosis.observer.MomentumObserver` (gain K_O, from
   the command or from a nominal drive model), residual r and its torque regressor tau_f;
2. a post-filter: ``filter_stages`` first-order low-passes of bandwidth
   ``filter_gain`` K_f [1/s], each (1 + K_f dt) y_k = y_{k-1} + K_f dt x_k,
   applied alike to r, to tau_f and to the payload regressor Phi. The
   observer's residual carries the measured velocity's noise multiplied by
   K_O (r ~ K_O H v_noise above K_O); each stage divides it by about
   omega / K_f at the frequencies where that noise lives;
3. the payload compensation: with a payload model on one joint's body and
   its parameters pi (:func:`~ftc_pin.diagnosis.payload.fit_payload`),
   r~ = LP(r) - LP(Phi) pi. By linearity this is LP of the residual of an
   observer whose model carries the payload, which is how it is computed
   (one observer, no regressor); while pi is unknown, Phi is computed and
   filtered for :func:`~ftc_pin.diagnosis.payload.fit_payload`;
4. with ``learn`` (:class:`~ftc_pin.diagnosis.learning.Learning`), the
   model's error learned online (a payload, friction, a slowly varying
   offset per joint) by :class:`~ftc_pin.diagnosis.learning.OnlineModel`:
   the residual is then its innovation r~_k - A_k theta_{k-1};
   :meth:`ResidualGenerator.freeze` stops the learning of what a detected
   fault could be mistaken for.

Because the post-filter is linear and time-invariant, a loss of
effectiveness e still gives r~ = (e - 1) LP(tau_f) exactly (after the onset
transient), and a payload Phi pi. With ``learn``, the residual is the
innovation instead, and that holds only after the detection has frozen the
learning, less what was learned of the fault before it
(:mod:`~ftc_pin.diagnosis.learning`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import GainError
from ..plant.actuators import Actuators
from ..plant.sensors import Sensors
from ..robot.model import Robot
from .learning import Learning, OnlineModel
from .observer import MomentumObserver, SensorMatch, observer_gain
from .payload import N_PARAMS, PayloadObserver

__all__ = ["LowPass", "ResidualGenerator", "ResidualSettings", "filter_response", "replay"]


def filter_response(
    u: np.ndarray,
    dt: float,
    gain: float | np.ndarray,
    filter_gain: float,
    filter_stages: int,
    sensors: Sensors | None = None,
) -> np.ndarray:
    """The residual that an unexplained torque ``u`` alone produces, from rest.

    ``u[j]`` is held over period j (zero before row 0); the result runs it
    through the sensor match (from zero), the observer's recursion,
    (1 + K_O dt) f_k = f_{k-1} + K_O dt F(u)_{k-1}, then the post-filter,
    exactly as :class:`ResidualGenerator` does. With
    ``u`` = the drive torque from an onset on, it is the regressor of a loss
    of effectiveness from that onset; with ``u`` = 1, that of a constant.

    Args:
        u: shape (N, ...) [N m]; trailing axes are independent signals.
        dt: period [s].
        gain: K_O [1/s], broadcast against ``u.shape[1:]``.
        filter_gain: K_f [1/s].
        filter_stages: post-filter stages.
        sensors: the velocity measurement the observer matches, or None.

    Returns:
        An array of the shape of ``u`` [N m].
    """
    u = np.asarray(u, dtype=float)
    match = SensorMatch(sensors, dt, start="zero")
    if not match.identity:
        u = np.array([match.update(x) for x in u])
    a = np.asarray(gain, dtype=float) * dt
    f = np.zeros_like(u)
    for k in range(1, u.shape[0]):
        f[k] = (f[k - 1] + a * u[k - 1]) / (1.0 + a)
    lp = LowPass(dt, filter_gain, filter_stages)
    out = np.empty_like(u)
    for k in range(u.shape[0]):
        out[k] = lp.update(f[k])
    return out


class LowPass:
    """A cascade of identical first-order low-passes, backward Euler at period dt.

    Each stage: (1 + K dt) y_k = y_{k-1} + K dt x_k, from y = 0 (a unit step
    from sample 0 gives 1 - (1 + K dt)^-(k+1) after one stage).

    Args:
        dt: period [s].
        gain: bandwidth K [1/s], one or per row of the signal (broadcast).
        stages: number of stages (0: the identity).
    """

    def __init__(self, dt: float, gain: float | np.ndarray, stages: int) -> None:
        if isinstance(stages, bool) or not isinstance(stages, (int, np.integer)) or stages < 0:
            raise GainError("filter_stages", stages, "an integer >= 0")
        self.stages = int(stages)
        self._a = np.asarray(gain, dtype=float) * float(dt)
        self._den = 1.0 + self._a
        self._y: list[np.ndarray] | None = None

    def reset(self) -> None:
        """Back to y = 0."""
        self._y = None

    def update(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample (any shape that broadcasts with the gain); returns a new array."""
        if self.stages == 0:
            return np.array(x, dtype=float)
        if self._y is None:
            self._y = [np.zeros(np.shape(x)) for _ in range(self.stages)]
        u = x
        for s in range(self.stages):
            self._y[s] = (self._y[s] + self._a * u) / self._den
            u = self._y[s]
        return u.copy()


@dataclass(frozen=True)
class ResidualSettings:
    """How the residual is made (module docstring).

    Attributes:
        gain: observer gain K_O [1/s], one or per joint.
        filter_gain: post-filter bandwidth K_f [1/s].
        filter_stages: number of post-filter stages (0: the observer's residual as is).
        drive: nominal drive model (delay, rate limit, lag, saturation) between
            the command and the observer; None: the command itself.
        payload_joint: the joint whose body may carry an unmodelled payload
            (name or index), or None for no payload model.
        payload: the payload's ten parameters (``payload.py``) to subtract,
            or None (the regressor is still computed when ``payload_joint`` is
            set, for :func:`~ftc_pin.diagnosis.payload.fit_payload`).
        sensors: the velocity measurement whose lag the observer matches
            (:class:`~ftc_pin.diagnosis.observer.SensorMatch`), or None.
        learn: what to learn online (:class:`~ftc_pin.diagnosis.learning.Learning`),
            or None: the residual is then r~ itself. A learned payload sits on
            the body of ``payload_joint``, the last joint's when that is None;
            with ``payload`` given, no payload is learned (only what is left:
            friction and offsets), whatever ``learn.payload`` says.
    """

    gain: float | tuple[float, ...] = 50.0
    filter_gain: float = 50.0
    filter_stages: int = 2
    drive: Actuators | None = None
    payload_joint: int | str | None = None
    payload: tuple[float, ...] | None = None
    sensors: Sensors | None = None
    learn: Learning | None = None

    def __post_init__(self) -> None:
        if not np.ndim(self.gain) == 0:
            object.__setattr__(self, "gain", tuple(float(g) for g in self.gain))  # type: ignore[union-attr]
        try:
            kf = float(self.filter_gain)
        except (TypeError, ValueError):
            raise GainError("filter_gain", self.filter_gain, "a bandwidth > 0 [1/s]") from None
        if not (np.isfinite(kf) and kf > 0.0):
            raise GainError("filter_gain", self.filter_gain, "a bandwidth > 0 [1/s]")
        object.__setattr__(self, "filter_gain", kf)
        LowPass(1.0, kf, self.filter_stages)  # validates the stages
        if self.drive is not None and not isinstance(self.drive, Actuators):
            raise GainError("drive", self.drive, "None or an ftc_pin.plant.Actuators")
        if self.sensors is not None and not isinstance(self.sensors, Sensors):
            raise GainError("sensors", self.sensors, "None or an ftc_pin.plant.Sensors")
        if self.learn is not None and not isinstance(self.learn, Learning):
            raise GainError("learn", self.learn, "None or an ftc_pin.diagnosis.Learning")
        if self.payload is not None:
            pi = tuple(float(x) for x in self.payload)
            if len(pi) != N_PARAMS or not np.all(np.isfinite(pi)):
                raise GainError("payload", self.payload, "ten finite inertial parameters")
            if self.payload_joint is None:
                raise GainError("payload_joint", None, "the joint carrying the payload")
            object.__setattr__(self, "payload", pi)

    def with_payload(self, payload: np.ndarray | tuple[float, ...] | None) -> ResidualSettings:
        """The same settings with other payload parameters."""
        from dataclasses import replace

        return replace(self, payload=None if payload is None else tuple(np.ravel(payload)))


class ResidualGenerator:
    """Observer -> post-filter -> payload compensation, once per control period.

    Args:
        robot: the arm as the observer knows it.
        dt: control period [s].
        settings: :class:`ResidualSettings`.

    Attributes (after each :meth:`update`):
        raw: the observer's residual r_k [N m] (of the model carrying the
            payload, when its parameters are given).
        residual: the filtered, payload-compensated residual r~_k [N m]; with
            ``learn``, its innovation r~_k - A_k theta_{k-1}.
        regressor: the filtered torque regressor LP(tau_f) [N m]: with a loss of
            effectiveness e, r~ = (e - 1) regressor.
        phi: the filtered payload regressor LP(Phi) (nv x 10) while the
            payload is unknown (for fitting it or learning it), else None.
        filtered: r~ before the learned model is subtracted (= ``residual``
            without ``learn``) [N m].
        learner: the :class:`~ftc_pin.diagnosis.learning.OnlineModel`, or None.
    """

    def __init__(self, robot: Robot, dt: float, settings: ResidualSettings | None = None) -> None:
        self.settings = ResidualSettings() if settings is None else settings
        s = self.settings
        self.robot = robot
        self.dt = float(dt)
        self._pi = None if s.payload is None else np.asarray(s.payload, dtype=float)
        carried = None if self._pi is None else (s.payload_joint, self._pi)
        self.observer = MomentumObserver(
            robot, dt, s.gain, drive=s.drive, payload=carried, sensors=s.sensors
        )
        self.gain = observer_gain(robot, s.gain)
        learn_payload = s.learn is not None and s.learn.payload
        self._payload = (
            None
            if (s.payload_joint is None and not learn_payload) or self._pi is not None
            else PayloadObserver(robot, dt, s.gain, s.payload_joint, sensors=s.sensors)
        )
        self._lp = LowPass(dt, s.filter_gain, s.filter_stages)  # r and tau_f together
        self._lp_phi = LowPass(dt, s.filter_gain, s.filter_stages)
        self.learner = (
            None
            if s.learn is None
            else OnlineModel(
                robot.nv,
                N_PARAMS if self._payload is not None and learn_payload else 0,
                s.learn,
                dt,
                self.gain,
                LowPass(dt, s.filter_gain, s.filter_stages),
                SensorMatch(s.sensors, dt),
            )
        )
        self.reset()

    def reset(self) -> None:
        """Back to sample 0."""
        n = self.robot.nv
        self.observer.reset()
        if self._payload is not None:
            self._payload.reset()
        self._lp.reset()
        self._lp_phi.reset()
        if self.learner is not None:
            self.learner.reset()
        self.raw = np.zeros(n)
        self.residual = np.zeros(n)
        self.filtered = np.zeros(n)
        self.regressor = np.zeros(n)
        self.phi: np.ndarray | None = None

    def update(
        self, q: np.ndarray, v: np.ndarray, tau_cmd: np.ndarray, *, check: bool = True
    ) -> np.ndarray:
        """Take one sample (measured q [rad], v [rad/s], command [N m]); return r~_k (a copy;
        with ``learn``, its innovation).

        ``check=False`` skips the input checks (for replays of recorded, valid signals).
        """
        self.raw = self.observer.update(q, v, tau_cmd, check=check)
        both = self._lp.update(np.stack((self.raw, self.observer.filtered_torque)))
        self.residual, self.regressor = both[0], both[1]
        self.filtered = self.residual
        if self._payload is not None:
            self.phi = self._lp_phi.update(self._payload.update(q, v))
        if self.learner is not None:
            phi = self.phi if self.learner.n_payload else None
            self.residual = self.learner.update(self.filtered, phi, v)
        return self.residual.copy()

    def freeze(self, joints: Sequence[int] | None = None) -> None:
        """Stop learning what a fault on ``joints`` (all: None) could be mistaken for.

        See :meth:`~ftc_pin.diagnosis.learning.OnlineModel.freeze`; without
        ``learn``, nothing happens.
        """
        if self.learner is not None:
            self.learner.freeze(joints)


def replay(
    robot: Robot,
    dt: float,
    q: np.ndarray,
    v: np.ndarray,
    tau_cmd: np.ndarray,
    settings: ResidualSettings | None = None,
) -> dict[str, np.ndarray]:
    """Run a :class:`ResidualGenerator` over whole signals (one row per sample).

    Args:
        robot: the arm as the observer knows it.
        dt: control period [s].
        q, v, tau_cmd: (N, nv) measured positions [rad], velocities [rad/s], commands [N m].
        settings: :class:`ResidualSettings`.

    Returns:
        ``"raw"``, ``"residual"``, ``"regressor"``, ``"filtered"`` (each
        (N, nv); ``"filtered"`` is r~ before a learned model is subtracted)
        and, with a payload model whose parameters are not given, ``"phi"``
        (N, nv, 10).
    """
    gen = ResidualGenerator(robot, dt, settings)
    q, v, tau_cmd = (np.asarray(x, dtype=float) for x in (q, v, tau_cmd))
    N, n = q.shape
    out = {k: np.empty((N, n)) for k in ("raw", "residual", "regressor", "filtered")}
    phi = np.empty((N, n, N_PARAMS)) if gen._payload is not None else None
    for k in range(N):
        out["residual"][k] = gen.update(q[k], v[k], tau_cmd[k], check=False)
        out["raw"][k] = gen.raw
        out["regressor"][k] = gen.regressor
        out["filtered"][k] = gen.filtered
        if phi is not None:
            phi[k] = gen.phi
    if phi is not None:
        out["phi"] = phi
    return out
