"""What an unmodelled payload does to the momentum observer's residual, linear in its parameters.

A rigid payload welded to the body of joint i (e.g. an object in the Panda's
hand, on the body of ``panda_joint7``) is ten inertial parameters pi in that
joint's frame, in Pinocchio's order ``Inertia.toDynamicParameters()``:
[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] (mass [kg], first
moment [kg m], rotational inertia about the joint frame's origin [kg m^2]).

Its contribution to the generalized momentum and to the observer's integrand
is linear in pi, and needs no acceleration. With J the joint's Jacobian in
its own (LOCAL) frame, V = J v its spatial velocity, h = I V its spatial
momentum, a_g the gravity in that frame, and Y(v, a) Pinocchio's
``bodyRegressor`` (Y(v, a) pi = I a + v x* I v):

- p_payload = J^T h = P pi, with P = J^T Y(0, V);
- (C^T v - G)_payload = J'^T h - J^T (V x* h) + J^T I a_g = B pi, with
  B = J'^T Y(0, V) - J^T Y(V, 0) + J^T Y(0, a_g).

(From tau = J^T (I (A - a_g) + V x* I V) and p' = J'^T h + J^T I A.)

A model without the payload therefore sees, per period, the unexplained
momentum (B dt - Delta P) pi, and its residual is Phi pi, where Phi (nv x 10)
runs through the observer's own recursion (:class:`PayloadObserver`):
(1 + K dt) Phi_k = Phi_{k-1} + K ((B_{k-1} + B_k) dt / 2 - (P_k - P_{k-1})).
:func:`fit_payload` estimates pi by (ridge) least squares from healthy
residuals, and Phi pi is then subtracted before detection.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import GainError
from ..plant.sensors import Sensors
from ..robot.model import Robot
from .observer import SensorMatch, observer_gain

__all__ = [
    "PayloadObserver",
    "PayloadRegressor",
    "fit_payload",
    "payload_parameters",
]

#: number of inertial parameters of one rigid body
N_PARAMS = 10


def payload_parameters(
    robot: Robot,
    joint: int | str,
    mass: float,
    com: Sequence[float],
    *,
    placement: pin.SE3 | None = None,
) -> np.ndarray:
    """The ten parameters of a point mass on a joint's body, in that joint's frame.

    Args:
        robot: the arm.
        joint: the joint whose body carries the mass (name or index).
        mass: [kg].
        com: position of the mass [m] in the frame ``placement`` (the joint's
            own frame when None) of that body.
        placement: a frame of the body relative to the joint frame (e.g. the
            placement of a link such as ``panda_hand`` in the joint-7 frame).

    Returns:
        pi, shape (10,), in Pinocchio's order (module docstring).
    """
    robot.joint_index(joint)  # validates the joint
    inertia = pin.Inertia(float(mass), np.asarray(com, dtype=float), np.zeros((3, 3)))
    if placement is not None:
        inertia = placement.act(inertia)
    return np.asarray(inertia.toDynamicParameters(), dtype=float).copy()


class PayloadRegressor:
    """P(q, v) and B(q, v), nv x 10 each, of a payload on one joint's body (module docstring).

    Args:
        robot: the arm as the observer knows it (the payload is what it lacks).
        joint: the joint whose body carries the payload (name or index); the last by default.
    """

    def __init__(self, robot: Robot, joint: int | str | None = None) -> None:
        if not isinstance(robot, Robot):
            raise GainError("robot", robot, "a Robot from ftc_pin.load_robot")
        self.robot = robot
        self.index = robot.nv - 1 if joint is None else robot.joint_index(joint)
        name = robot.joint_names[self.index]
        self.joint_id = int(robot.model.getJointId(name))
        self._model = robot.model
        self._data = robot.model.createData()
        self._g = np.asarray(robot.model.gravity.linear, dtype=float).copy()
        self._zero = pin.Motion.Zero()

    def terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P, B) at one sample: p_payload = P pi [N m s], (C^T v - G)_payload = B pi [N m]."""
        model, data, jid = self._model, self._data, self.joint_id
        qp = self.robot.configuration(q)
        pin.computeJointJacobiansTimeVariation(model, data, qp, v)
        J = pin.getJointJacobian(model, data, jid, pin.LOCAL)
        dJ = pin.getJointJacobianTimeVariation(model, data, jid, pin.LOCAL)
        V = pin.Motion(J @ v)
        R = data.oMi[jid].rotation
        a_g = pin.Motion(R.T @ self._g, np.zeros(3))
        Yh = pin.bodyRegressor(self._zero, V)
        P = J.T @ Yh
        B = (
            dJ.T @ Yh
            - J.T @ pin.bodyRegressor(V, self._zero)
            + J.T @ pin.bodyRegressor(self._zero, a_g)
        )
        return P, B


class PayloadObserver:
    """Phi_k (nv x 10): the observer's residual per unit payload parameter (module docstring).

    The residual of a :class:`~ftc_pin.diagnosis.observer.MomentumObserver`
    with the same ``dt`` and ``gain``, on an arm carrying a payload pi that the
    model lacks, is Phi_k pi (to the trapezoidal error). With ``pi`` given,
    the observer tracks the vector Phi_k pi alone (the recursion is linear),
    which is ten times cheaper.

    Args:
        robot: the arm as the observer knows it.
        dt: control period [s].
        gain: the observer's K_O [1/s], one or per joint.
        joint: the joint whose body carries the payload; the last by default.
        pi: the payload's parameters, or None to track the whole Phi.
        sensors: the velocity measurement the observer matches
            (:class:`~ftc_pin.diagnosis.observer.SensorMatch`), applied to B alike.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        gain: float | Sequence[float] | np.ndarray,
        joint: int | str | None = None,
        pi: np.ndarray | Sequence[float] | None = None,
        sensors: Sensors | None = None,
    ) -> None:
        self.regressor = PayloadRegressor(robot, joint)
        self._match = SensorMatch(sensors, dt)
        self.dt = float(dt)
        self.pi = None if pi is None else np.asarray(pi, dtype=float).reshape(N_PARAMS)
        k = observer_gain(robot, gain)
        self._k = k if self.pi is not None else k[:, None]
        self._den = 1.0 + self._k * self.dt
        self.reset()

    def reset(self) -> None:
        """Back to sample 0 (Phi_0 = 0)."""
        n = self.regressor.robot.nv
        self._phi = np.zeros(n) if self.pi is not None else np.zeros((n, N_PARAMS))
        self._P: np.ndarray | None = None
        self._B: np.ndarray | None = None
        self._match.reset()

    @property
    def phi(self) -> np.ndarray:
        """The last Phi_k, or Phi_k pi with ``pi`` given (a copy)."""
        return self._phi.copy()

    def update(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Take sample k (measured q [rad], v [rad/s]); return Phi_k (or Phi_k pi) [N m]."""
        P, B = self.regressor.terms(q, v)
        if self.pi is not None:
            P, B = P @ self.pi, B @ self.pi
        if self._P is not None:
            inc = self._match.update(0.5 * (self._B + B)) * self.dt - (P - self._P)
            self._phi = (self._phi + self._k * inc) / self._den
        self._P, self._B = P, B
        return self._phi.copy()


def fit_payload(
    residuals: Sequence[np.ndarray],
    regressors: Sequence[np.ndarray],
    *,
    ridge: float = 1e-6,
    weights: np.ndarray | str | None = "auto",
    iterations: int = 3,
) -> np.ndarray:
    """Least-squares payload parameters pi from healthy residuals: r_k ~ Phi_k pi.

    Solves min sum_k |W (r_k - Phi_k pi)|^2 + ridge tr(A) / 10 |pi|^2 (A the
    weighted normal matrix), so that parameters the motion does not excite
    stay near 0 instead of taking noise-driven values. With ``weights="auto"``
    W = diag(1 / sigma_i), sigma_i the RMS of joint i's residual after the
    previous fit (``iterations`` passes, the first unweighted): the wrist
    joints, whose residuals are a hundred times smaller than the shoulder's,
    then weigh as much, and they are what pins the payload's rotational inertia.

    Args:
        residuals: per run, shape (N, nv) [N m].
        regressors: per run, Phi of shape (N, nv, 10) (same filters as the residuals).
        ridge: relative Tikhonov weight [-].
        weights: ``"auto"``, per joint 1 / noise level [1/(N m)], or None (ones).
        iterations: passes of the ``"auto"`` reweighting.

    Returns:
        pi, shape (10,).
    """
    if len(residuals) != len(regressors) or not residuals:
        raise GainError("residuals", len(residuals), "as many residual runs as regressor runs (>0)")
    rs = [np.asarray(r, dtype=float) for r in residuals]
    phis = [np.asarray(p, dtype=float) for p in regressors]
    nv = rs[0].shape[1]
    auto = isinstance(weights, str)
    if auto and weights != "auto":
        raise GainError("weights", weights, "'auto', None or one weight per joint")
    w = np.ones(nv) if weights is None or auto else np.asarray(weights, dtype=float)
    pi = np.zeros(N_PARAMS)
    for _ in range(max(1, int(iterations)) if auto else 1):
        A = np.zeros((N_PARAMS, N_PARAMS))
        b = np.zeros(N_PARAMS)
        for r, phi in zip(rs, phis):
            rw = r * w
            pw = phi * w[None, :, None]
            A += np.einsum("kip,kiq->pq", pw, pw)
            b += np.einsum("kip,ki->p", pw, rw)
        lam = ridge * np.trace(A) / N_PARAMS
        pi = np.linalg.solve(A + lam * np.eye(N_PARAMS), b)
        if auto:
            ms = sum(np.sum((r - phi @ pi) ** 2, axis=0) for r, phi in zip(rs, phis))
            sigma = np.sqrt(ms / sum(r.shape[0] for r in rs))
            w = 1.0 / np.maximum(sigma, 1e-12 * max(float(sigma.max()), 1e-300))
    return pi
