"""Controllers and their gain presets by name: the one place a spec becomes a controller.

Campaigns, the CLI and the tuner describe a controller as plain data, a
``kind``, a gain preset name or a table of gain values, and options.
:func:`build_controller` turns that into an object; every name it accepts is
listed here, so an unknown one is an error that lists the valid ones.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from ..exceptions import GainError
from ..robot.model import Robot
from .base import Controller
from .baselines import ComputedTorquePD, CTCGains, SlidingModeControl, SMCGains
from .dsmc import AdaptiveDSMC, DSMCOptions, FixedDSMC
from .gains import DSMCGains
from .pid import ComputedTorquePID, PIDGains
from .supertwisting import STAGains, SuperTwistingSMC

__all__ = [
    "CONTROLLER_KINDS",
    "DESIGN_OPTIONS",
    "ControllerKind",
    "build_controller",
    "build_gains",
    "check_options",
]


@dataclass(frozen=True)
class ControllerKind:
    """A controller class, its gains class, its named presets and its option names.

    ``scales``: the keyword arguments of its ``for_robot`` beyond the design
    options, the dimensionless factors a tuner searches (``omega_scale``, ...).
    """

    cls: type[Controller]
    gains: type
    presets: Mapping[str, Callable[[], object]]
    options: tuple[str, ...]
    scales: tuple[str, ...] = ()


_DSMC_PRESETS = {
    "paper": DSMCGains.paper,
    "two_link_tuned": DSMCGains.two_link_tuned,
    "panda_1khz": DSMCGains.panda_1khz,
    "two_link_fixed": DSMCGains.two_link_fixed,
    "panda_fixed": DSMCGains.panda_fixed,
}
_DSMC_OPTIONS = tuple(f.name for f in fields(DSMCOptions) if f.name != "adapt") + ("backend",)

_DSMC_SCALES = ("law", "omega_scale", "rho_scale", "beta", "K0_fraction", "layer_scale")

#: every controller kind a spec may name
CONTROLLER_KINDS: Mapping[str, ControllerKind] = {
    "adaptive_dsmc": ControllerKind(
        AdaptiveDSMC, DSMCGains, _DSMC_PRESETS, _DSMC_OPTIONS, _DSMC_SCALES
    ),
    "fixed_dsmc": ControllerKind(FixedDSMC, DSMCGains, _DSMC_PRESETS, _DSMC_OPTIONS, _DSMC_SCALES),
    "computed_torque": ControllerKind(
        ComputedTorquePD,
        CTCGains,
        {"two_link": CTCGains.two_link, "panda": CTCGains.panda},
        ("clip_to_effort",),
        ("omega_scale", "zeta"),
    ),
    "sliding_mode": ControllerKind(
        SlidingModeControl,
        SMCGains,
        {"two_link": SMCGains.two_link, "panda": SMCGains.panda},
        ("clip_to_effort",),
        ("omega_scale", "layer_scale"),
    ),
    "computed_torque_pid": ControllerKind(
        ComputedTorquePID, PIDGains, {}, ("clip_to_effort",), ("omega_scale", "ki_scale")
    ),
    "super_twisting": ControllerKind(
        SuperTwistingSMC, STAGains, {}, ("clip_to_effort",), ("omega_scale", "L_scale")
    ),
}


def _kind(kind: str) -> ControllerKind:
    try:
        return CONTROLLER_KINDS[kind]
    except (KeyError, TypeError):
        raise GainError("kind", kind, f"one of {', '.join(CONTROLLER_KINDS)}") from None


def build_gains(kind: str, gains: str | Mapping[str, Any]) -> object:
    """The gains of a controller kind: a preset by name, or a mapping of values (validated)."""
    k = _kind(kind)
    if isinstance(gains, str):
        if gains == "for_robot":
            raise GainError("gains", gains, "a robot: use build_controller(..., 'for_robot')")
        if gains not in k.presets:
            names = ", ".join(repr(p) for p in ("for_robot", *k.presets))
            raise GainError(
                "gains", gains, f"for {kind}, one of {names}, or a table of gain values"
            )
        return k.presets[gains]()
    if not isinstance(gains, Mapping):
        raise GainError("gains", gains, "a preset name or a table of gain values")
    valid = {f.name for f in fields(k.gains)} - {"name"}
    unknown = sorted(set(gains) - valid)
    if unknown:
        raise GainError(
            f"gains.{unknown[0]}", gains[unknown[0]], f"one of {', '.join(sorted(valid))}"
        )
    values = {key: (tuple(v) if isinstance(v, list) else v) for key, v in gains.items()}
    try:
        return k.gains(**values)
    except TypeError as exc:  # a missing gain
        raise GainError("gains", dict(gains), f"every gain of {k.gains.__name__} ({exc})") from None


#: options of every ``for_robot`` (see :func:`ftc_pin.control.workspace.design`)
DESIGN_OPTIONS = (
    "omega_dt",
    "omega_max",
    "saturation_error",
    "robust_fraction",
    "default_effort",
    "latency",
    "latency_phase",
    "bandwidth",
)


def check_options(kind: str, options: Mapping[str, Any], *, for_robot: bool = False) -> None:
    """Raise :class:`GainError` naming the first option that ``kind`` does not take."""
    k = _kind(kind)
    valid = k.options
    if for_robot:
        valid = DESIGN_OPTIONS + k.scales
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise GainError(f"options.{unknown[0]}", options[unknown[0]], f"one of {', '.join(valid)}")


def build_controller(
    kind: str,
    robot: Robot,
    dt: float,
    gains: str | Mapping[str, Any],
    options: Mapping[str, Any] | None = None,
) -> Controller:
    """A controller of ``kind`` for ``robot`` at period ``dt`` [s].

    Args:
        kind: a key of :data:`CONTROLLER_KINDS`.
        robot: the controller's model.
        dt: control period [s].
        gains: a preset name (``"two_link_tuned"``), ``"for_robot"`` (the kind's
            ``for_robot(robot, dt)``: options are then the derivation's options,
            e.g. ``law`` for the DSMC), or a mapping of gain values.
        options: keyword options of the controller (``law``, ``clip_to_effort``, ...).
    """
    options = dict(options or {})
    check_options(kind, options, for_robot=gains == "for_robot")
    cls = _kind(kind).cls
    if gains == "for_robot":
        ctrl = cls.for_robot(robot, dt, **options)  # type: ignore[attr-defined]
        return ctrl
    return cls(robot, build_gains(kind, gains), dt, **options)  # type: ignore[call-arg]
