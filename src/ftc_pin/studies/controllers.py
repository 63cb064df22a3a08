"""One way every study assembles a controller: a registry kind, its observer, its rate bound.

A study's controller is a kind of the one controller registry
(:func:`ftc_pin.control.registry.build_controller`), optionally with the
momentum observer's residual fed forward
(:class:`~ftc_pin.active.ObserverCompensated`, the active fault-tolerant
variant) and a bound on the rate of its whole command
(:class:`~ftc_pin.control.rate.RateLimited`; with an observer, through
``ObserverCompensated(command_rate=)`` so that the observer sees the bound
command). The benchmark's families (:mod:`ftc_pin.studies.benchmark.families`)
and the campaigns' ``[[controllers]]`` (``observer``, ``command_rate``, ``hedge``) are
both assembled by :func:`assemble`, and both are described by one
:class:`ControllerSpec` (a family's :meth:`~ftc_pin.studies.benchmark.families.Family.spec`,
a campaign's ``[[controllers]]`` entry), built by :meth:`ControllerSpec.build`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..active import ObserverCompensated
from ..control.base import Controller
from ..control.rate import RateLimited
from ..control.registry import build_controller
from ..exceptions import GainError
from ..plant.actuators import Actuators
from ..robot.model import Robot

__all__ = ["ControllerSpec", "assemble"]


def assemble(
    controller: Controller,
    *,
    observer: float | None = None,
    drive: Actuators | None = None,
    command_rate: float | None = None,
    hedge: float | None = None,
) -> Controller:
    """``controller`` with the observer fed forward and its command's rate bounded.

    Args:
        controller: a law of the registry.
        observer: the observer's bandwidth K_O [1/s]; None: no observer.
        drive: the nominal drive model the observer assumes (None: ideal).
        command_rate: the largest rate of the command [N m/s]; None: unbounded.
        hedge: the bandwidth [rad/s] of pseudo-control hedging on that bound
            (:mod:`ftc_pin.control.hedge`); None: none (it needs a ``command_rate``).
    """
    if hedge is not None and command_rate is None:
        raise GainError("hedge", hedge, "None without a command_rate (it hedges that bound)")
    if observer is not None:
        return ObserverCompensated(
            controller, observer, drive=drive, command_rate=command_rate, hedge=hedge
        )
    if command_rate is not None:
        return RateLimited(controller, command_rate, hedge=hedge)
    return controller


@dataclass(frozen=True)
class ControllerSpec:
    """A study's controller as plain data: a campaign's, or a benchmark family's with its
    parameters.

    Attributes:
        name: the label in the table.
        kind: a key of :data:`~ftc_pin.control.registry.CONTROLLER_KINDS`.
        gains: a preset name of the kind's gains class, ``"for_robot"`` (the
            kind's design from the robot's model, its scales in ``options``;
            on a faithful plant it is given the loop's latency, as the
            benchmark's families are) or a mapping of gain values.
        options: keyword options of the controller (``law``, ``boundary_layer``, ...).
        observer: the momentum observer's bandwidth K_O [1/s], fed forward (the
            active variant, :class:`~ftc_pin.active.ObserverCompensated`, with the
            plant's drive as its nominal model); None: none.
        command_rate: the largest rate of the whole command [N m/s]
            (:class:`~ftc_pin.control.rate.RateLimited`; the benchmark's families
            use 800); None: unbounded.
        hedge: the return bandwidth [rad/s] of pseudo-control hedging on the
            ``command_rate`` bound (:mod:`ftc_pin.control.hedge`; the
            benchmark's families use :data:`~ftc_pin.studies.benchmark.families.HEDGE`);
            None: none.
    """

    name: str
    kind: str
    gains: str | Mapping[str, Any]
    options: Mapping[str, Any] = field(default_factory=dict)
    observer: float | None = None
    command_rate: float | None = None
    hedge: float | None = None

    def build(
        self,
        robot: Robot,
        dt: float,
        *,
        latency: float = 0.0,
        drive: Actuators | None = None,
    ) -> Controller:
        """The controller for ``robot`` at ``dt``, assembled (:func:`assemble`).

        ``latency`` [s]: the loop's latency, which bounds a ``for_robot``
        bandwidth (:func:`~ftc_pin.control.workspace.design`; unless the
        options give one); ``drive``: the nominal drive model the observer assumes.
        """
        options = dict(self.options)
        if self.gains == "for_robot" and latency and "latency" not in options:
            options["latency"] = latency
        return assemble(
            build_controller(self.kind, robot, dt, self.gains, options),
            observer=self.observer,
            drive=drive,
            command_rate=self.command_rate,
            hedge=self.hedge,
        )
