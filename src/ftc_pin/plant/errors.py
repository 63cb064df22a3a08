"""Errors of the plant builders (:mod:`ftc_pin.plant.model`)."""

from __future__ import annotations

from collections.abc import Sequence

from ..exceptions import FtcPinError

__all__ = ["LinkNotFoundError"]


class LinkNotFoundError(FtcPinError, KeyError):
    """A link name that the robot's URDF does not have.

    Attributes:
        name: the name asked for.
        valid: the link names that would have been accepted there.
        context: where the name was given (``"payloads[0].link"``).
    """

    def __init__(self, name: object, valid: Sequence[str], context: str = "") -> None:
        self.name = name
        self.valid = tuple(valid)
        self.context = context
        ctx = f" ({context})" if context else ""
        super().__init__(f"no link {name!r}{ctx}; valid links are: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError quotes its message otherwise
        return str(self.args[0])
