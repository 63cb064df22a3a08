"""Pseudo-control hedging: the reference gives way where the command's rate bound binds.

A controller whose command is bound to ``rate`` [N m/s] (:class:`~ftc_pin.control.rate.RateLimited`,
``ObserverCompensated(command_rate=)``) cannot follow a law that asks for a fast,
large change, as a sudden loss of effectiveness does: the law sees the error the
bound lets grow, asks for still more, and when the bound lets the command catch
up it overshoots. The next swing is larger and takes longer to slew, and the loop
rings until a joint passes its speed limit: a slew-rate-induced oscillation, the
way most of the previous benchmark's reflexes on the Panda's elbow came about
(the tracking error stayed under 0.02 rad while the command swung between 0 and
87 N m).

Pseudo-control hedging (E. N. Johnson and A. J. Calise, "Limited authority
adaptive flight control for reusable launch vehicles", J. Guidance, Control, and
Dynamics 26(6), 2003; "Pseudo-control hedging: a new method for adaptive
control", 2000) moves the reference by the motion the withheld torque would have
made, so that the law does not react to the error the bound causes (and an
adaptive law does not adapt to it). With the deficit Delta_k = tau_sent,k -
tau_law,k of period k and the controller model's H^-1 at the measured pose, the
offset e of the reference obeys

    e'' = H^-1 Delta - 2 w e' - w^2 e,

a critically damped return of bandwidth ``w`` [rad/s] to the true reference once
the bound stops binding. The law is given q_d + e and q_d' + e' (semi-implicit
Euler, one step per period with the deficit of the period before) and the
reference's own q_d''. The offset's acceleration e'' is not fed forward, unlike
continuous-time hedging: in a sampled loop it holds the last period's deficit
itself, which a model-based law would return one period later as a change of
its command of the same size, and the deficit would alternate from period to
period (on the Panda's elbow this made more reflexes, not fewer). Where the
bound never binds, Delta = 0 and e = 0: the law is given the reference as it
is (q_d + 0.0), with the same dynamics terms, and the commands are the unhedged
ones, bit for bit. A non-finite command stops a run before it reaches the
offset; after a :meth:`Hedge.reset` the offset is 0. The run is still judged on
the true reference.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .._jit import jit
from ..exceptions import GainError
from ..robot.model import Robot

__all__ = ["Hedge", "check_hedge", "hedge_step"]


def check_hedge(name: str, value: object, dt: float) -> float | None:
    """``value`` as a bandwidth w > 0 [rad/s] with w dt <= 0.1 (None passes), or a GainError."""
    if value is None:
        return None
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )
    if not (ok and math.isfinite(value) and value > 0 and value * dt <= 0.1):
        raise GainError(
            name, value, f"a bandwidth w > 0 rad/s with w dt <= 0.1 (w <= {0.1 / dt:g}), or None"
        )
    return float(value)


@jit
def hedge_step(minv, deficit, e, de, w, dt, qr, vr, qh, vh):
    """Advance the offset (e, e') by one period of the deficit; write the hedged reference.

    e'' = minv @ deficit - 2 w e' - w^2 e; e' += dt e''; e += dt e' (in place), then
    qh = qr + e, vh = vr + e'.
    """
    n = e.shape[0]
    for i in range(n):
        acc = 0.0
        for k in range(n):
            acc += minv[i, k] * deficit[k]
        acc = acc - 2.0 * w * de[i] - w * w * e[i]
        de[i] = de[i] + dt * acc
        e[i] = e[i] + dt * de[i]
        qh[i] = qr[i] + e[i]
        vh[i] = vr[i] + de[i]


class Hedge:
    """The reference offset of pseudo-control hedging (module docstring).

    Args:
        robot: the controller's model (its H^-1 maps the deficit to an acceleration).
        bandwidth: the return bandwidth w [rad/s] (> 0, w dt <= 0.1).
        dt: the control period [s].

    Attributes:
        offset: the offset e of the reference position (a copy).
    """

    def __init__(self, robot: Robot, bandwidth: float, dt: float) -> None:
        checked = check_hedge("hedge", bandwidth, dt)
        if checked is None:
            raise GainError("hedge", bandwidth, "a bandwidth > 0 rad/s")
        self.robot = robot
        self.bandwidth = checked
        self.dt = float(dt)
        n = robot.nv
        self._data = robot.model.createData()
        self._plain = not robot._continuous
        self._e = np.zeros(n)
        self._de = np.zeros(n)
        self._deficit = np.zeros(n)

    def reset(self) -> None:
        self._e[:] = 0.0
        self._de[:] = 0.0
        self._deficit[:] = 0.0

    @property
    def offset(self) -> np.ndarray:
        return self._e.copy()

    def write_offset(self, out: np.ndarray) -> None:
        """Write the offset e into ``out`` (a recorder's row, without a copy)."""
        out[:] = self._e

    def reference(
        self,
        q: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
        minv: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The hedged reference of this period, at the measured ``q``.

        Returns new arrays q_d + e and q_d' + e', and ``a_ref`` itself.
        ``minv``: the controller model's H^-1 at ``q`` if the period has it already.
        """
        if minv is None:
            qp = q if self._plain else self.robot.configuration(q)
            minv = pin.computeMinverse(self.robot.model, self._data, qp)
        qh = np.empty_like(self._e)
        vh = np.empty_like(self._e)
        hedge_step(
            minv,
            self._deficit,
            self._e,
            self._de,
            self.bandwidth,
            self.dt,
            q_ref,
            v_ref,
            qh,
            vh,
        )
        return qh, vh, a_ref

    def sent(self, demanded: np.ndarray, sent: np.ndarray) -> None:
        """Record the period's deficit: the command sent minus the one the law asked for."""
        np.subtract(sent, demanded, out=self._deficit)
