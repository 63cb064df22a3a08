"""The controller interface: what the simulator calls once per control period.

Every controller of ftc_pin derives from :class:`Controller`; so can yours.
Subclass it, call ``super().__init__(robot, dt)`` and implement
:meth:`Controller.update` (and, to skip its input checks inside the control
loop and take the period's shared dynamics terms, :meth:`Controller.compute`).
A controller gets the *measured* state and the reference, and returns the
torque to hold over the next period. It keeps its own model of the arm
(``self.robot``), which need not be the plant.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from ..exceptions import GainError
from ..robot.model import Robot
from ..robot.terms import Terms
from .sampled import held_joints, sampled_inertia

__all__ = ["Controller"]


class Controller(ABC):
    """Base class of the controllers: a model of the arm, a control period, a state.

    Args:
        robot: the controller's model of the arm.
        dt: control period [s] (> 0).

    Attributes:
        robot: the model.
        dt: control period [s].
        backend: the path the controller's kernels run on (``"python"`` unless
            a subclass compiles them).
    """

    backend: str = "python"
    #: the joints whose inertia :meth:`_inertia` corrects; a model-based law sets them
    #: with :meth:`_find_held_joints` (ftc_pin.control.sampled)
    _held: np.ndarray = np.zeros(0, dtype=np.intp)
    #: whether :meth:`compute` uses H^-1 from the shared terms (a period-sized layer)
    needs_minv: bool = False

    def __init__(self, robot: Robot, dt: float) -> None:
        if not isinstance(robot, Robot):
            raise GainError("robot", robot, "a Robot from ftc_pin.load_robot")
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise GainError("dt", dt, "a control period > 0 s") from None
        if not math.isfinite(dt) or dt <= 0.0:
            raise GainError("dt", dt, "a control period > 0 s")
        self.robot = robot
        self.dt = dt
        self._n = robot.nv
        self._shape = (robot.nv,)
        self._model = robot.model
        self._data = robot.model.createData()
        self._friction = robot.has_friction
        self._steps = 0

    def _find_held_joints(self) -> None:
        """Find the joints a held torque relaxes within one period (a model-based law's init)."""
        self._held = held_joints(self.robot, self.dt)

    def _inertia(self, H: np.ndarray, minv: np.ndarray | None = None) -> np.ndarray:
        """H with the sampled-data inertia on the joints that need it (else H itself).

        A model-based law calls this on its H before it multiplies an
        acceleration (:mod:`ftc_pin.control.sampled`).
        """
        if not self._held.size:
            return H
        return sampled_inertia(H, minv, self.robot.damping, self._held, self.dt)

    def reset(self) -> None:
        """Back to the initial state (the simulator calls it before a run)."""
        self._steps = 0

    @property
    def time(self) -> float:
        """Controller time [s]: the number of updates since reset times dt."""
        return self._steps * self.dt

    @abstractmethod
    def update(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
    ) -> np.ndarray:
        """The torque [N m] (size nv) to hold over the next period, from the measured state."""

    def compute(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
        terms: Terms | None = None,
    ) -> np.ndarray:
        """:meth:`update` without the input checks, with the period's dynamics terms.

        The control loop calls this: its inputs are checked once, at the edge
        (float vectors of size nv), and ``terms`` may carry H, C, G, F (and
        H^-1 when :attr:`needs_minv`) at (q, v), computed once for the period
        and shared with an observer (:mod:`ftc_pin.robot.terms`). The default
        calls :meth:`update`; a model-based law overrides it.
        """
        return self.update(q, v, q_ref, v_ref, a_ref)

    def state_layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        """Names and shapes of the internal states that :meth:`state_vector` writes (none)."""
        return ()

    def state_vector(self, out: np.ndarray) -> None:
        """Write the internal states into ``out`` (size: the sum of :meth:`state_layout`)."""
        return None
