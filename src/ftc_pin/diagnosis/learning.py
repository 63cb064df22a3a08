"""What the residual learns online: the payload and the joint friction, by a Kalman filter.

A model that is not the plant leaves its error in the residual: on the
benchmark's robot-faithful Panda, an unmodelled payload that changes from
grasp to grasp (0.5-2.5 kg), friction the model lacks (Gaz et al. 2019) and a
spread of the link parameters. Thresholds high enough to pass them all are
7 to 250 times those of the exactly known plant (``docs/diagnosis.md``).

Each of these errors has a known *shape* and an unknown size, and enters the
filtered residual r~ linearly (the observer and its post-filter are linear):

- a payload on one joint's body: LP(Phi) pi, ten parameters pi shared by all
  joints (:class:`~ftc_pin.diagnosis.payload.PayloadObserver`);
- per joint i, a constant (what is left of gravity and the link spread over
  a short stretch of the path), a Coulomb-like friction tanh(v_i / v_s) and a
  viscous one v_i: state terms, which the observer sees as it sees the
  payload's B (trapezoidal rule, through the velocity measurement's match
  M of :class:`~ftc_pin.diagnosis.observer.SensorMatch`), then the post-filter:
  F(b)_k with (1 + K_O dt) f_k = f_{k-1} + K_O dt M((b_{k-1} + b_k) / 2), then LP.

So r~_k = A_k theta + w_k, A_k = [LP(Phi_k) | blockdiag_i F(b_i)_k], with
10 + 3 nv parameters. :class:`OnlineModel` tracks theta by a Kalman filter
with a random walk (process variance q per sample: the covariance of a
direction the motion does not excite grows linearly, where a forgetting
factor would make it grow exponentially on the payload's poorly excited
inertia parameters) and measurement variance sigma^2.

The residual the detector reads is the **innovation** e_k = r~_k - A_k
theta_{k-1}, the part of r~ the model learned up to the previous sample does
not predict. A loss of effectiveness from period k0 adds (e - 1) LP(tau_f)
to r~, which rises through the observer and the post-filter (tens of ms);
the filter follows it only at the rate its gain allows (a few % per sample
on the Panda), so the innovation carries most of the rise. Detection then stops the
learning of what the fault could be mistaken for (:meth:`OnlineModel.freeze`:
the payload's parameters, shared by every joint, and the firing joints' own),
so that the fault is not learned as model. From there on the faulted
joint's residual is r~ - A_k theta_frozen,
which after the onset is (e - 1) LP(tau_f) plus the model's remaining error,
what :func:`~ftc_pin.diagnosis.estimate.fit_fault` assumes, less what the
filter learned of the fault between its onset and the detection (which
biases the estimate e^ towards 1; not measured). The other joints go on
learning their own terms, so that they do not fire for the model error a
frozen term no longer follows; the held parameters are then treated as
known (the filter restricted to the free ones, their cross-covariances
dropped: an approximation of a Schmidt "consider" filter, which would
keep them).

Isolation: before the detection, a fault on joint i also moves the shared
payload parameters and, through the covariances, the other joints' terms,
so it shows in their innovations too (the fixed residual is decoupled
across joints; the innovation is not exactly). The study counts whether the
first event names the faulted joint.

Limits: a fault that grows no faster than the filter learns (a slow ramp)
is learned as model, not detected; the filter needs the first part of a run
to learn before its innovation is small (0.3 s of motion sufficed on the
Panda in ``scripts/diagnosis_mismatch.py``'s development runs), so a
detector reading it is armed after that (the thresholds' ``skip``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import GainError
from .observer import SensorMatch

__all__ = ["Learning", "OnlineModel"]

#: the basis functions per joint: a constant, tanh(v / v_s), v
N_BASIS = 3


def _positive(name: str, value: object, what: str) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise GainError(name, value, what) from None
    if isinstance(value, bool) or not (math.isfinite(x) and x > 0.0):
        raise GainError(name, value, what)
    return x


@dataclass(frozen=True)
class Learning:
    """How the residual learns the model's error online (module docstring).

    Attributes:
        payload: learn a payload on the body of ``ResidualSettings.payload_joint``
            (the last joint's when that is None): its ten parameters.
        friction_speed: v_s [rad/s] of the Coulomb-like basis tanh(v / v_s).
        process_noise: q, the variance each parameter may drift by per
            sample (random walk): larger learns faster and follows a fault
            sooner. One q for every parameter, whatever its unit (kg, kg m,
            kg m^2, N m per unit of basis).
        measurement_noise: sigma [N m], the residual's noise the filter
            assumes.
        initial_variance: the parameters' variance at the start of a run
            (one for every parameter, as q).
    """

    payload: bool = True
    friction_speed: float = 0.1
    process_noise: float = 3e-6
    measurement_noise: float = 0.05
    initial_variance: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.payload, bool):
            raise GainError("learning.payload", self.payload, "True or False")
        for name, what in (
            ("friction_speed", "a speed > 0 [rad/s]"),
            ("process_noise", "a variance > 0 per sample"),
            ("measurement_noise", "a standard deviation > 0 [N m]"),
            ("initial_variance", "a variance > 0"),
        ):
            x = _positive(f"learning.{name}", getattr(self, name), what)
            object.__setattr__(self, name, x)


class OnlineModel:
    """A Kalman filter over the model error's parameters theta (module docstring).

    Args:
        nv: joints.
        n_payload: payload parameters (10, or 0 without a payload).
        settings: :class:`Learning`.
        dt: control period [s].
        gain: the observer's K_O [1/s], per joint (shape (nv,)).
        lowpass: a fresh post-filter of the residual's
            (:class:`~ftc_pin.diagnosis.residual.LowPass`), for the basis.
        match: the observer's velocity-measurement match
            (:class:`~ftc_pin.diagnosis.observer.SensorMatch`), a fresh one,
            or None (the identity).

    Attributes:
        theta: the parameters learned so far: the payload's first, then per
            joint (constant, Coulomb-like, viscous).
        frozen: whether some learning has stopped (:meth:`freeze`).
        learning: per parameter, whether it is still learned.
    """

    def __init__(
        self,
        nv: int,
        n_payload: int,
        settings: Learning,
        dt: float,
        gain: np.ndarray,
        lowpass,
        match: SensorMatch | None = None,
    ) -> None:
        self.settings = settings
        self.nv, self.n_payload = int(nv), int(n_payload)
        self.size = self.n_payload + N_BASIS * self.nv
        self._a = (np.asarray(gain, dtype=float) * float(dt)).reshape(self.nv, 1)
        self._lp = lowpass
        self._match = match if match is not None and not match.identity else None
        self._R = np.eye(self.nv) * settings.measurement_noise**2
        self._Q = settings.process_noise
        rows = np.repeat(np.arange(self.nv), N_BASIS)
        cols = self.n_payload + np.arange(N_BASIS * self.nv)
        self._block = (rows, cols)
        self.reset()

    def reset(self) -> None:
        """Back to sample 0: theta = 0, its variance the initial one, learning on."""
        n = self.size
        self.theta = np.zeros(n)
        self._P = np.eye(n) * self.settings.initial_variance
        self._A = np.zeros((self.nv, n))
        self._f = np.zeros((self.nv, N_BASIS))
        self._b_prev: np.ndarray | None = None
        self._lp.reset()
        if self._match is not None:
            self._match.reset()
        self.learning = np.ones(n, dtype=bool)
        self._free: np.ndarray | None = None  # None: every parameter is learned
        self.frozen = False

    def freeze(self, joints: Sequence[int] | None = None) -> None:
        """Stop learning what a fault on ``joints`` could be mistaken for (module docstring).

        The payload's parameters and those of ``joints`` (every parameter with
        None) stay as they are; the other joints' go on being learned.
        """
        mask = np.zeros(self.size, dtype=bool)
        mask[: self.n_payload] = True
        if joints is None:
            mask[:] = True
        else:
            for i in joints:
                lo = self.n_payload + N_BASIS * int(i)
                mask[lo : lo + N_BASIS] = True
        self.learning &= ~mask
        self._free = np.flatnonzero(self.learning)
        self.frozen = True

    def basis(self, v: np.ndarray) -> np.ndarray:
        """The joint basis b(v) (nv x 3): 1, tanh(v / v_s), v."""
        v = np.asarray(v, dtype=float)
        return np.stack((np.ones_like(v), np.tanh(v / self.settings.friction_speed), v), axis=1)

    def update(self, residual: np.ndarray, phi: np.ndarray | None, v: np.ndarray) -> np.ndarray:
        """Take sample k: the filtered residual r~_k, LP(Phi_k) (or None), measured v_k.

        Returns:
            The innovation r~_k - A_k theta_{k-1} [N m] (a new array); the
            parameters still learned (:attr:`learning`) are then updated.
        """
        b = self.basis(v)
        if self._b_prev is not None:
            inc = 0.5 * (self._b_prev + b)
            if self._match is not None:
                inc = self._match.update(inc)
            self._f = (self._f + self._a * inc) / (1.0 + self._a)
        self._b_prev = b
        A = self._A
        if self.n_payload:
            A[:, : self.n_payload] = phi
        A[self._block] = self._lp.update(self._f).ravel()
        e = residual - A @ self.theta
        free = self._free
        if free is None:
            PA = self._P @ A.T
            gain = np.linalg.solve(A @ PA + self._R, PA.T).T
            self.theta = self.theta + gain @ e
            P = self._P - gain @ PA.T
            P = 0.5 * (P + P.T)  # kept symmetric against round-off over long runs
            P[np.diag_indices_from(P)] += self._Q
            self._P = P
        elif free.size:  # the filter over the free parameters, the others held as known
            Af = A[:, free]
            block = np.ix_(free, free)
            P = self._P[block]
            PA = P @ Af.T
            gain = np.linalg.solve(Af @ PA + self._R, PA.T).T
            self.theta[free] += gain @ e
            P = P - gain @ PA.T
            P = 0.5 * (P + P.T)
            P[np.diag_indices_from(P)] += self._Q
            self._P[block] = P
        return e
