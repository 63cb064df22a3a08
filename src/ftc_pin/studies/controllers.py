"""One way every study assembles a controller: a registry kind, its observer, its rate bound.

A study's controller is a kind of the one controller registry
(:func:`ftc_pin.control.registry.build_controller`), optionally with the
momentum observer's residual fed forward
(:class:`~ftc_pin.active.ObserverCompensated`, the active fault-tolerant
variant) and a bound on the rate of its whole command
(:class:`~ftc_pin.control.rate.RateLimited`; with an observer, through
``ObserverCompensated(command_rate=)`` so that the observer sees the bound
command). The benchmark's families (:mod:`ftc_pin.studies.benchmark.families`)
and the campaigns' ``[[controllers]]`` (``observer``, ``command_rate``) are
both assembled by :func:`assemble`.
"""

from __future__ import annotations

from ..active import ObserverCompensated
from ..control.base import Controller
from ..control.rate import RateLimited
from ..plant.actuators import Actuators

__all__ = ["assemble"]


def assemble(
    controller: Controller,
    *,
    observer: float | None = None,
    drive: Actuators | None = None,
    command_rate: float | None = None,
) -> Controller:
    """``controller`` with the observer fed forward and its command's rate bounded.

    Args:
        controller: a law of the registry.
        observer: the observer's bandwidth K_O [1/s]; None: no observer.
        drive: the nominal drive model the observer assumes (None: ideal).
        command_rate: the largest rate of the command [N m/s]; None: unbounded.
    """
    if observer is not None:
        return ObserverCompensated(controller, observer, drive=drive, command_rate=command_rate)
    if command_rate is not None:
        return RateLimited(controller, command_rate)
    return controller
