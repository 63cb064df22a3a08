"""The exception family of ftc_pin.

Every error the package raises on purpose derives from :class:`FtcPinError`.
Where an error is about a bad value, it also derives from :class:`ValueError`
(or :class:`KeyError` for a missing name), so callers can catch the specific
type, the package's family, or the generic Python type.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

__all__ = [
    "ArgumentError",
    "CampaignError",
    "DimensionError",
    "DivergenceError",
    "FaultError",
    "FtcPinError",
    "GainError",
    "JointNotFoundError",
    "NonFiniteError",
    "ReflexError",
    "RobotError",
    "UnsupportedJointError",
    "UrdfError",
]


class FtcPinError(Exception):
    """Base class of every error raised by ftc_pin.

    Every error of the family survives ``pickle`` with its type, message and
    attributes, so an error raised in a worker process reaches the caller
    intact instead of breaking the pool.
    """

    def __reduce__(self):
        state = {k: _picklable(v) for k, v in self.__dict__.items()}
        return (_restore, (type(self), self.args, state))


class UrdfError(FtcPinError, ValueError):
    """A URDF file is missing, malformed or physically invalid.

    Attributes:
        path: the file at fault.
        element: a short description of the element at fault (``"joint 'j1'"``,
            ``"link 'l2' <inertial>"``), or ``None`` when the file as a whole is.
        line: the line of that element in the file, when known.
    """

    def __init__(
        self,
        path: str | Path,
        problem: str,
        *,
        element: str | None = None,
        line: int | None = None,
    ) -> None:
        self.path = str(path)
        self.element = element
        self.line = line
        self.problem = problem
        where = self.path if line is None else f"{self.path}:{line}"
        what = f"{element}: " if element else ""
        super().__init__(f"{where}: {what}{problem}")


class UnsupportedJointError(UrdfError):
    """A joint type (or feature such as ``<mimic>``) that ftc_pin does not support."""


class JointNotFoundError(FtcPinError, KeyError):
    """A joint name (or index) that the robot does not have."""

    def __init__(self, name: object, valid: Sequence[str], context: str = "") -> None:
        self.name = name
        self.valid = tuple(valid)
        ctx = f" ({context})" if context else ""
        self.context = context
        super().__init__(f"no joint {name!r}{ctx}; valid joints are: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError quotes its message otherwise
        return str(self.args[0])


class DimensionError(FtcPinError, ValueError):
    """A vector or matrix has the wrong shape."""

    def __init__(self, name: str, shape: tuple[int, ...], expected: tuple[int, ...]) -> None:
        self.name = name
        self.shape = shape
        self.expected = expected
        super().__init__(f"{name} has shape {shape}, expected {expected}")


class NonFiniteError(FtcPinError, ValueError):
    """An input holds NaN or infinity."""

    def __init__(self, name: str, index: int, value: float, joint: str | None = None) -> None:
        self.name = name
        self.index = index
        self.value = value
        self.joint = joint
        at = f"joint {joint!r} (index {index})" if joint else f"index {index}"
        super().__init__(f"{name} is not finite at {at}: {value!r}")


class ArgumentError(FtcPinError, ValueError):
    """An argument of the wrong type or outside its valid range.

    Attributes:
        name: the argument (``"gravity"``, ``"locked_joints['joint2']"``).
        value: the value given.
        expected: what a valid value looks like.
    """

    _prefix = ""

    def __init__(self, name: str, value: object, expected: str) -> None:
        self.name = name
        self.value = value
        self.expected = expected
        shown = repr(value)
        if len(shown) > 120:
            shown = shown[:117] + "..."
        super().__init__(f"{self._prefix}{name} = {shown} is invalid: expected {expected}")


class GainError(ArgumentError):
    """A controller gain (or another run parameter) outside its valid range."""

    _prefix = "gain "


class FaultError(FtcPinError, ValueError):
    """A fault, disturbance or reference described with invalid values."""


class CampaignError(FtcPinError, ValueError):
    """A campaign description or its stored rows are malformed; the message names file and key."""


class DivergenceError(FtcPinError, RuntimeError):
    """A simulation left the finite, bounded state space.

    Attributes:
        time: simulated time [s] of the first bad state.
        step: index of the control step at which it was detected.
        joint: name of the first joint at fault.
        quantity: what diverged (``"q"``, ``"v"``, ``"tau_cmd"``, ...).
        value: the offending value.
    """

    def __init__(
        self, time: float, step: int, joint: str, quantity: str, value: float, reason: str
    ) -> None:
        self.time = time
        self.step = step
        self.joint = joint
        self.quantity = quantity
        self.value = value
        self.reason = reason
        super().__init__(
            f"simulation diverged at t = {time:.6g} s (step {step}): "
            f"{quantity} of joint {joint!r} is {value:.6g} ({reason})"
        )

    @classmethod
    def first(cls, names, step: int, time: float, what: str, x, limit: float) -> DivergenceError:
        """The error naming the first entry of ``x`` that is not finite or reaches ``limit``."""
        import numpy as np

        x = np.asarray(x, dtype=float)
        bad = np.flatnonzero(~np.isfinite(x) | (np.abs(x) >= limit))
        if bad.size:
            i = int(bad[0])
            reason = "not finite" if not np.isfinite(x[i]) else f"|{what}| >= {limit:g}"
        else:  # no single entry is past the limit, but the vector's norm is
            i = int(np.argmax(np.abs(x)))
            reason = f"||{what}|| = {float(np.linalg.norm(x)):.3g} >= {limit:g}"
        return cls(time, step, names[i], what, float(x[i]), reason)


class RobotError(FtcPinError, RuntimeError):
    """A robot refused a connection or a command, or its link broke.

    Attributes:
        address: the robot's address.
        detail: what the robot or its client said.
    """

    def __init__(self, address: str, detail: str) -> None:
        self.address = address
        self.detail = detail
        super().__init__(f"robot at {address}: {detail}")


class ReflexError(RobotError):
    """The robot stopped the motion with a reflex (its own safety rules).

    Attributes:
        address: the robot's address.
        time: the loop's time [s] when it happened; step: the period.
        reflexes: the robot's error names (e.g. ``("controller_torque_discontinuity",)``).
        log: where the run so far was saved (None if it was not).
    """

    def __init__(
        self,
        address: str,
        time: float,
        step: int,
        reflexes: Sequence[str],
        detail: str,
        log: str | None = None,
    ) -> None:
        self.time = time
        self.step = step
        self.reflexes = tuple(reflexes)
        self.log = log
        names = ", ".join(self.reflexes) or "unknown"
        saved = f"; the run so far is in {log}" if log else ""
        super().__init__(
            address, f"reflex at t = {time:.4f} s (period {step}): {names} ({detail}){saved}"
        )


def _picklable(value: object) -> object:
    """``value`` if it pickles, else its ``repr`` (a bad value can be anything)."""
    import pickle

    try:
        pickle.dumps(value)
    except Exception:
        return repr(value)
    return value


def _restore(cls: type, args: tuple, state: dict) -> FtcPinError:
    """Rebuild an error from its message and attributes, without calling its ``__init__``."""
    err = cls.__new__(cls)
    Exception.__init__(err, *args)
    err.__dict__.update(state)
    return err
