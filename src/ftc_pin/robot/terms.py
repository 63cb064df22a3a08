"""The dynamics terms of one control period, computed once and shared.

A model-based controller needs H(q) (CRBA), C(q, v) (``computeCoriolisMatrix``),
G(q) (``computeGeneralizedGravity``), the URDF friction F(v), and some laws
H^-1(q) (``computeMinverse``). The momentum observer needs the same terms at the
same measured state. :class:`DynamicsTerms` computes them once per period; an
:class:`~ftc_pin.active.ObserverCompensated` controller hands the same
:class:`Terms` to its law and to its observer (``tests/test_terms.py`` checks
that the shared terms give the same torques, bit for bit).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .._jit import jit
from .model import Robot

__all__ = ["DynamicsTerms", "Terms"]


class Terms(NamedTuple):
    """H, C, G, F and (when asked for) H^-1 at one (q, v); read-only by contract.

    ``q`` and ``v`` are the state they were computed at.
    """

    q: np.ndarray
    v: np.ndarray
    H: np.ndarray
    C: np.ndarray
    G: np.ndarray
    F: np.ndarray | float
    Minv: np.ndarray | None = None


class DynamicsTerms:
    """Computes :class:`Terms` for one robot, with Pinocchio data of its own.

    Args:
        robot: the model.
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self._plain = not robot._continuous
        self._friction = robot.has_friction
        self._damping = np.ascontiguousarray(robot.damping, dtype=float)
        self._coulomb = np.ascontiguousarray(robot.coulomb_friction, dtype=float)

    def __call__(self, q: np.ndarray, v: np.ndarray, minv: bool = False) -> Terms:
        """The terms at (q, v); ``minv`` adds H^-1. The arrays are new each call."""
        model, data = self._model, self._data
        qp = q if self._plain else self.robot.configuration(q)
        H = _crba(model, data, qp)
        C = _coriolis(model, data, qp, v)
        G = _gravity(model, data, qp)
        if self._friction:
            F = np.empty_like(v)
            friction(v, self._damping, self._coulomb, F)
        else:
            F = 0.0
        Mi = _minv(model, data, qp) if minv else None
        # tuple.__new__: the same Terms, without NamedTuple's argument handling (hot loop)
        return _new(Terms, (q, v, H, C, G, F, Mi))


_new = tuple.__new__
_crba = pin.crba
_coriolis = pin.computeCoriolisMatrix
_gravity = pin.computeGeneralizedGravity
_minv = pin.computeMinverse


@jit
def sign(x):
    """numpy's sign of one float: -1, 0 (for either zero) or 1, and NaN for NaN."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else (0.0 if x == 0.0 else x))


@jit
def friction(v, damping, coulomb, out):
    """out = damping v + coulomb sgn(v): :meth:`~ftc_pin.Robot.friction`, same operations."""
    for i in range(v.shape[0]):
        out[i] = damping[i] * v[i] + coulomb[i] * sign(v[i])
