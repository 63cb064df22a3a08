"""The generalized momentum observer in discrete time, at the control rate.

With p = H(q) v and H' = C + C^T, the arm's dynamics
H q'' + C v + G + F = tau + tau_u (tau_u: every torque the model does not
explain) read p' = tau + C^T v - G - F + tau_u. The observer of De Luca and
Mattone (ICRA 2003; Haddadin, De Luca and Albu-Schaeffer, IEEE T-RO 2017) is

    r(t) = K_O (p(t) - p(0) - int_0^t (tau + C^T v - G - F + r) ds),

so that r' = K_O (tau_u - r): each joint's residual is tau_u passed through a
first-order low-pass of bandwidth K_O [1/s], decoupled across joints.

Discretisation (period dt, sample k at t_k = k dt). The torque is held over
[t_k, t_k + dt) (zero-order hold), so its integral is exact; the state terms
n = C^T v - G - F are integrated by the trapezoidal rule; the residual's own
feedback is taken implicitly (backward Euler), which is stable for any gain:

    r_k = K_O (p_k - p_0 - sum_{j<k} (tau_j + (n_j + n_{j+1}) / 2) dt - sum_{1<=j<=k} r_j dt),

computed in its incremental form (no growing sums, so no round-off drift):

    (1 + K_O dt) r_k = r_{k-1} + K_O [p_k - p_{k-1} - (tau_{k-1} + (n_{k-1} + n_k) / 2) dt].

Closed forms of this recursion: an unexplained torque b held from period k0
on gives r_{k0+m} = b (1 - (1 + K_O dt)^-m) exactly (up to the trapezoidal
error on n); a loss of effectiveness e (applied torque e tau) gives
r = (e - 1) tau_f, where tau_f is the torque through the same first-order
recursion, (1 + K_O dt) tau_f,k = tau_f,k-1 + K_O dt tau_{k-1}
(:attr:`MomentumObserver.filtered_torque`).

The torque fed to the observer is the controller's *command*. Optionally, a
nominal model of the drives (an :class:`~ftc_pin.plant.Actuators`: delay,
rate limit, lag, saturation) turns the command into the torque a healthy
drive would apply, so that the residual does not carry the drive's own lag;
a fault after the drive then shows as r = (e - 1) tau_f of that torque.

Optionally too, a model of the velocity measurement (a
:class:`~ftc_pin.plant.Sensors`; :class:`SensorMatch`) puts on the integrand
the lag that the measurement puts on p = H v_meas. A filtered finite
difference v_k = v_{k-1} + alpha ((q_k - q_{k-1}) / dt - v_{k-1}) makes the
measured momentum, to first order in the change of H over the filter's
time, p_meas ~ F(p) with F: x_k -> y_k = y_{k-1} + alpha ((x_k + x_{k-1}) / 2 - y_{k-1})
on the per-period increments; the observer then integrates F(tau + n)
instead of tau + n, and the closed forms above hold with F(tau) in place of tau.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .._jit import jit
from ..exceptions import GainError
from ..plant.actuators import ActuatorChain, Actuators, whole_periods
from ..plant.sensors import Sensors
from ..plant.stages.delay import delay_steps
from ..robot.model import Robot
from ..robot.terms import Terms

__all__ = ["MomentumObserver", "SensorMatch", "observer_gain", "step_response"]


def observer_gain(robot: Robot, gain: float | Sequence[float] | np.ndarray) -> np.ndarray:
    """The observer gain K_O as a vector of size ``robot.nv`` [1/s].

    Args:
        robot: the arm.
        gain: one gain for every joint or one per joint [1/s], each finite and > 0.

    Raises:
        GainError: a gain that is not a finite positive number, or the wrong count.
    """
    try:
        arr = np.asarray(gain, dtype=float)
    except (TypeError, ValueError):
        raise GainError("gain", gain, "a positive observer gain [1/s], one or per joint") from None
    if isinstance(gain, bool) or arr.ndim > 1:
        raise GainError("gain", gain, "a positive observer gain [1/s], one or per joint")
    if arr.ndim == 0:
        arr = np.full(robot.nv, float(arr))
    if arr.shape != (robot.nv,):
        raise GainError("gain", gain, f"one gain or {robot.nv} gains (one per joint) [1/s]")
    if not np.all(np.isfinite(arr) & (arr > 0.0)):
        raise GainError("gain", gain, "finite gains > 0 [1/s]")
    return arr


def step_response(gain: float | np.ndarray, dt: float, m: int | np.ndarray) -> np.ndarray:
    """The observer's exact discrete response to a unit step of unexplained torque.

    The fraction 1 - (1 + K_O dt)^-m of a torque held from period k0 that the
    residual shows at sample k0 + m (m >= 0); it tends to 1 - exp(-K_O t) as dt -> 0.

    Args:
        gain: K_O [1/s].
        dt: control period [s].
        m: whole periods since the step.
    """
    m = np.asarray(m, dtype=float)
    return 1.0 - (1.0 + np.asarray(gain, dtype=float) * dt) ** (-m)


class SensorMatch:
    """The lag of a velocity measurement, applied to a signal sampled per period.

    For ``Sensors(velocity="finite_difference", velocity_cutoff=f_c)``:
    y_k = y_{k-1} + alpha ((x_{k-d} + x_{k-d-1}) / 2 - y_{k-1}) with
    alpha = 1 - exp(-2 pi f_c dt) (1 without a cutoff) and d the sensor's delay
    in periods; for ``velocity="measured"`` or None: the identity (a delay only, if any).

    Args:
        sensors: the measurement to match, or None.
        dt: control period [s].
        start: ``"first"``: the state starts at the first input (as if it had
            been constant before); ``"zero"``: at zero (a signal that starts at 0).
    """

    def __init__(self, sensors: Sensors | None, dt: float, start: str = "first") -> None:
        if sensors is not None and not isinstance(sensors, Sensors):
            raise GainError("sensors", sensors, "None or an ftc_pin.plant.Sensors")
        fd = sensors is not None and sensors.velocity == "finite_difference"
        fc = None if sensors is None else sensors.velocity_cutoff
        self.alpha = float(-np.expm1(-2.0 * np.pi * fc * dt)) if fd and fc else 1.0
        self.average = bool(fd)
        self.delay = 0
        if sensors is not None:
            self.delay = delay_steps(
                "sensors.delay", whole_periods("sensors.delay", sensors.delay, dt)
            )
        if start not in ("first", "zero"):
            raise GainError("start", start, "'first' or 'zero'")
        self.start = start
        self.reset()

    @property
    def identity(self) -> bool:
        """True when the measurement adds no lag."""
        return self.alpha == 1.0 and not self.average and self.delay == 0

    def reset(self) -> None:
        """Back to the start."""
        self._y: np.ndarray | None = None
        self._prev: np.ndarray | None = None
        self._line: list[np.ndarray] = []

    def update(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample (any shape); returns a new array."""
        x = np.array(x, dtype=float)
        if self.identity:
            return x
        if self._y is None:
            x0 = x if self.start == "first" else np.zeros_like(x)
            self._y, self._prev = x0.copy(), x0.copy()
            self._line = [x0.copy() for _ in range(self.delay)]
        if self.delay:
            self._line.append(x)
            x = self._line.pop(0)
        a = 0.5 * (x + self._prev) if self.average else x
        self._prev = x
        self._y = self._y + self.alpha * (a - self._y)
        return self._y.copy()


class MomentumObserver:
    """The generalized momentum observer at the control rate (module docstring for the equations).

    Args:
        robot: the arm as the observer knows it (H, C, G and the URDF friction F).
        dt: control period [s].
        gain: K_O [1/s], one or per joint: the residual's bandwidth.
        drive: a nominal model of the actuators (delay, rate limit, lag,
            saturation) that maps the command to the torque the observer uses;
            None (default) uses the command itself.
        payload: ``(joint, pi)``: a rigid payload of ten inertial parameters pi
            (:mod:`~ftc_pin.diagnosis.payload`) that the observer's model adds
            to that joint's body. The residual is then exactly the robot's
            minus Phi pi (the recursion is linear), at no extra cost.
        sensors: the velocity measurement to match (:class:`SensorMatch`), or None.

    Attributes:
        gain: K_O per joint [1/s].
        residual: the last residual r_k [N m] (read-only view; :meth:`update` returns a copy).
        filtered_torque: the observer's torque through the residual's own
            first-order recursion, tau_f [N m]: with a loss of effectiveness e, r = (e - 1) tau_f.
        torque: the torque the observer used at the last sample (the command, or
            the drive model's output) [N m].
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        gain: float | Sequence[float] | np.ndarray,
        *,
        drive: Actuators | None = None,
        payload: tuple[int | str, Sequence[float] | np.ndarray] | None = None,
        sensors: Sensors | None = None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise GainError("robot", robot, "a Robot from ftc_pin.load_robot")
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise GainError("dt", dt, "a control period > 0 s") from None
        if not (np.isfinite(dt) and dt > 0.0):
            raise GainError("dt", dt, "a control period > 0 s")
        if drive is not None and not isinstance(drive, Actuators):
            raise GainError("drive", drive, "None or an ftc_pin.plant.Actuators")
        self.robot = robot
        self.dt = dt
        self.gain = observer_gain(robot, gain)
        self.drive = drive
        self.payload = payload
        self.sensors = sensors
        self._match_tau = SensorMatch(sensors, dt)
        self._match_n = SensorMatch(sensors, dt)
        self._model = robot.model
        if payload is not None:
            joint, pi = payload
            jid = int(robot.model.getJointId(robot.joint_names[robot.joint_index(joint)]))
            pi = np.asarray(pi, dtype=float).reshape(10)
            if not np.all(np.isfinite(pi)):
                raise GainError("payload", payload, "(joint, ten finite inertial parameters)")
            self._model = robot.model.copy()
            self._model.inertias[jid] = self._model.inertias[
                jid
            ] + pin.Inertia.FromDynamicParameters(pi)
        self._data = self._model.createData()
        self._kdt = self.gain * dt
        self._den = 1.0 + self._kdt
        self._friction = bool(robot.has_friction)
        self._plain = self._match_tau.identity and self._match_n.identity
        self.reset()

    def __repr__(self) -> str:
        g = self.gain[0] if np.all(self.gain == self.gain[0]) else tuple(self.gain)
        return f"MomentumObserver({self.robot.name!r}, dt={self.dt}, gain={g}, drive={self.drive})"

    def reset(self) -> None:
        """Back to the initial state: the next :meth:`update` is sample 0 (r_0 = 0)."""
        n = self.robot.nv
        self._k = 0
        self._r = np.zeros(n)
        self._tf = np.zeros(n)
        self._p = np.zeros(n)
        self._nterm = np.zeros(n)
        self._tau = np.zeros(n)
        self._match_tau.reset()
        self._match_n.reset()
        self._chain = (
            None
            if self.drive is None or self.drive.ideal
            else ActuatorChain(self.drive, n, self.dt, self.robot.effort_limit)
        )

    @property
    def residual(self) -> np.ndarray:
        out = self._r.view()
        out.flags.writeable = False
        return out

    @property
    def filtered_torque(self) -> np.ndarray:
        out = self._tf.view()
        out.flags.writeable = False
        return out

    @property
    def torque(self) -> np.ndarray:
        out = self._tau.view()
        out.flags.writeable = False
        return out

    @property
    def samples(self) -> int:
        """Number of samples seen since the last reset."""
        return self._k

    @property
    def shares_terms(self) -> bool:
        """Whether the observer's model is the robot's (no payload): it can take shared terms."""
        return self._model is self.robot.model

    def momentum_terms(
        self, q: np.ndarray, v: np.ndarray, terms: Terms | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """p = H(q) v [N m s] and n = C(q, v)^T v - G(q) - F(v) [N m] at one sample.

        ``terms``: H, C, G at (q, v) already computed this period (the robot's
        model; only when :attr:`shares_terms`).
        """
        if terms is None:
            qp = self.robot.configuration(q)
            H = pin.crba(self._model, self._data, qp)
            C = pin.computeCoriolisMatrix(self._model, self._data, qp, v)
            G = pin.computeGeneralizedGravity(self._model, self._data, qp)
        else:
            H, C, G = terms.H, terms.C, terms.G
        n = C.T @ v - G
        if self.robot.has_friction:
            n = n - (self.robot.friction(v) if terms is None else terms.F)
        return H @ v, n

    def update(
        self,
        q: np.ndarray,
        v: np.ndarray,
        tau_cmd: np.ndarray,
        *,
        check: bool = True,
        terms: Terms | None = None,
    ) -> np.ndarray:
        """Take sample k (measured q [rad], v [rad/s] and the command [N m]); return r_k [N m].

        ``tau_cmd`` is the torque commanded at this sample, held over the next
        period: it enters the residual from the next sample on. ``check=False``
        skips the input checks (size, finiteness), for replays of recorded signals.
        ``terms``: the period's H, C, G at (q, v), shared with a controller
        (:mod:`ftc_pin.robot.terms`; only when :attr:`shares_terms`).

        Returns:
            A copy of the residual r_k, size ``nv`` [N m].

        Raises:
            DimensionError, NonFiniteError, ArgumentError: a bad input (with ``check``).
        """
        if check:
            q = self.robot.check_vector("q", q)
            v = self.robot.check_vector("v", v)
            tau_cmd = self.robot.check_vector("tau_cmd", tau_cmd)
        if self._plain:  # the compiled recursion: no measurement to match
            if terms is None:
                qp = self.robot.configuration(q)
                H = pin.crba(self._model, self._data, qp)
                C = pin.computeCoriolisMatrix(self._model, self._data, qp, v)
                G = pin.computeGeneralizedGravity(self._model, self._data, qp)
                F = self.robot.friction(v) if self._friction else G
            else:
                H, C, G = terms.H, terms.C, terms.G
                F = terms.F if self._friction else G
            p = H @ v
            nterm, r, tf = np.empty_like(p), np.empty_like(p), np.empty_like(p)
            observer_step(
                p, C.T @ v, G, F, self._friction, self._p, self._nterm, self._tau, self._r,
                self._tf, self.gain, self._kdt, self._den, self.dt, self._k > 0, nterm, r, tf,
            )  # fmt: skip
            self._r, self._tf = r, tf
        else:
            self._update_matched(*self.momentum_terms(q, v, terms))
        self._tau = tau_cmd.copy() if self._chain is None else self._chain.step(tau_cmd, None)
        self._k += 1
        return self._r.copy()

    def _update_matched(self, p: np.ndarray, nterm: np.ndarray) -> None:
        """The recursion through the measurement's lag (:class:`SensorMatch`)."""
        if self._k > 0:
            dt = self.dt
            tau_in = self._match_tau.update(self._tau)
            n_in = self._match_n.update(0.5 * (self._nterm + nterm))
            inc = p - self._p - (tau_in + n_in) * dt
            self._r = (self._r + self.gain * inc) / self._den
            self._tf = (self._tf + self._kdt * tau_in) / self._den
        self._p = p
        self._nterm = nterm

    def run(self, q: np.ndarray, v: np.ndarray, tau_cmd: np.ndarray) -> dict[str, np.ndarray]:
        """Replay whole signals (one row per sample) from a reset; the observer ends at the last.

        Args:
            q, v, tau_cmd: shape (N, nv): measured positions [rad], velocities
                [rad/s] and commanded torques [N m].

        Returns:
            ``{"residual": r, "filtered_torque": tau_f, "torque": tau}``, each (N, nv).
        """
        q, v, tau_cmd = (np.asarray(x, dtype=float) for x in (q, v, tau_cmd))
        n = self.robot.nv
        if not (q.shape == v.shape == tau_cmd.shape and q.ndim == 2 and q.shape[1] == n):
            raise GainError(
                "signals", (q.shape, v.shape, tau_cmd.shape), f"three arrays of shape (N, {n})"
            )
        self.reset()
        out = {k: np.empty_like(q) for k in ("residual", "filtered_torque", "torque")}
        for k in range(q.shape[0]):
            out["residual"][k] = self.update(q[k], v[k], tau_cmd[k], check=k == 0)
            out["filtered_torque"][k] = self._tf
            out["torque"][k] = self._tau
        return out


@jit
def observer_step(p, ctv, G, F, friction, p_prev, n_prev, tau_in, r_prev, tf_prev, gain, kdt, den,
                  dt, started, nterm, r, tf):  # fmt: skip
    """One sample of the recursion (module docstring), with no measurement to match.

    nterm = C^T v - G - F; from the second sample on, with n_in = (n_prev + nterm) / 2,
    r = (r_prev + K_O (p - p_prev - (tau_in + n_in) dt)) / (1 + K_O dt) and
    tf = (tf_prev + K_O dt tau_in) / (1 + K_O dt); before it, r and tf stay.
    The operations are those of the matched path's numpy expressions, in their order.
    """
    for i in range(p.shape[0]):
        x = ctv[i] - G[i]
        if friction:
            x = x - F[i]
        nterm[i] = x
        if started:
            n_in = 0.5 * (n_prev[i] + x)
            inc = p[i] - p_prev[i] - (tau_in[i] + n_in) * dt
            r[i] = (r_prev[i] + gain[i] * inc) / den[i]
            tf[i] = (tf_prev[i] + kdt[i] * tau_in[i]) / den[i]
        else:
            r[i] = r_prev[i]
            tf[i] = tf_prev[i]
        p_prev[i] = p[i]
        n_prev[i] = x
