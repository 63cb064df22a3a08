"""The two kinds of stage: on the actuation path (command -> torque) and the measurement path.

A simulated robot runs its actuation stages in order on the wire command, then
integrates the plant under the result; it runs its measurement stages in order
on the true state. A stage keeps its own state between periods, records per
joint and period the flags it declares in :attr:`ActuationStage.records` (the
simulated robot puts them into the result under those names: ``saturated``,
``rate_limited``, ``fault_active``, or an ``extras`` entry for a new name),
and never changes an array it is given in place unless its contract says so.
A new stage is one file here and one line in its builder
(:func:`ftc_pin.plant.actuators.drive_stages`, :func:`ftc_pin.plant.sensors.sensor_stages`,
or the simulated robot's fault routing for a fault).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ActuationStage", "MeasurementStage", "per_joint"]


def per_joint(values: np.ndarray, like: np.ndarray) -> np.ndarray:
    """``values`` as a contiguous float array of ``like``'s shape (one value broadcast).

    The compiled stage kernels index one value per joint without bounds checks;
    a stage fits its parameters with this each period (no copy when they fit).
    """
    if values.shape == like.shape:
        return values
    return np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=float), like.shape))


class ActuationStage:
    """A stage between the command and the joint torque.

    Attributes:
        records: the names of the per-joint flags the stage records each period.
        flags: this period's flags by name (bool arrays of one per joint), after :meth:`step`.
    """

    records: tuple[str, ...] = ()
    flags: dict[str, np.ndarray]

    def __init__(self) -> None:
        self.flags = {}

    def reset(self) -> None:
        """Back to the state before the first period."""

    def step(self, t: float, u: np.ndarray) -> np.ndarray:
        """The stage's output at time ``t`` [s] for input ``u`` [N m] (``u`` is not modified)."""
        raise NotImplementedError

    def locks(self, t: float) -> np.ndarray | None:
        """Joints the plant must hold still over the period from ``t`` (None: none)."""
        return None


class MeasurementStage:
    """A stage between the true state and what the controller reads."""

    def reset(self) -> None:
        """Back to the state before the first period."""

    def step(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The reading at ``t`` from (q, v); it may modify and return the arrays it is given."""
        raise NotImplementedError
