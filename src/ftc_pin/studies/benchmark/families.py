"""The controllers of the benchmark, each a ``for_robot`` design with a tunable parameter space.

The ``+ observer`` families are the active fault-tolerant versions: the same
law with the momentum observer's residual fed forward
(:class:`~ftc_pin.active.ObserverCompensated`), its bandwidth K_O one
more tuned parameter.

Every family starts from the same derivation (:func:`ftc_pin.control.workspace.design`)
and exposes a few dimensionless scale factors, so that every controller gets
the same kind of search: a box of the same number of decades around its
``for_robot`` point, searched with the same budget by the same optimiser.
``params = {}`` is the ``for_robot`` configuration itself.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ...active import ObserverCompensated
from ...control.base import Controller
from ...control.baselines import ComputedTorquePD, CTCGains, SlidingModeControl, SMCGains
from ...control.dsmc import AdaptiveDSMC
from ...control.gains import DSMCGains
from ...control.pid import ComputedTorquePID, PIDGains
from ...control.supertwisting import STAGains, SuperTwistingSMC
from ...control.workspace import Design, design
from ...exceptions import GainError
from ...plant.actuators import Actuators
from ...robot.model import Robot

__all__ = ["FAMILIES", "Family", "family"]

#: a parameter: (low, high, default), searched on a log scale
Space = Mapping[str, tuple[float, float, float]]


@dataclass(frozen=True)
class Family:
    """A controller family: its name, kind, parameter box and constructor."""

    name: str
    space: Space
    build: Callable[[Robot, float, Design, Mapping[str, float]], Controller]
    passive_ftc: bool = False
    active: bool = False

    def make(
        self,
        robot: Robot,
        dt: float,
        params: Mapping[str, float] | None = None,
        *,
        latency: float = 0.0,
        drive: Actuators | None = None,
    ) -> Controller:
        """The controller for ``robot`` at ``dt`` with ``params`` (defaults: for_robot).

        ``latency`` [s]: the loop's latency, which bounds the bandwidth (see
        :func:`~ftc_pin.control.workspace.design`); ``drive``: the nominal drive
        model an active family's observer assumes.
        """
        p = {k: v[2] for k, v in self.space.items()}
        p.update(params or {})
        unknown = sorted(set(p) - set(self.space))
        if unknown:
            raise GainError(f"params.{unknown[0]}", p[unknown[0]], f"one of {list(self.space)}")
        ctrl = self.build(robot, dt, design(robot, dt, latency=latency), p)
        if self.active:
            ctrl = ObserverCompensated(ctrl, p["K_O"], drive=drive)
        return ctrl


def _t(x: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in x)


def _pd(robot, dt, d, p):
    w = d.omega * p["omega"]
    gains = CTCGains(kp=_t(w**2), kd=_t(2 * p["zeta"] * w), name="bench")
    return ComputedTorquePD(robot, gains, dt, clip_to_effort=True)


def _pid(robot, dt, d, p):
    w = d.omega * p["omega"]
    ilim = 0.5 * d.effort / np.asarray(d.stats.h_max)
    gains = PIDGains(
        kp=_t(3 * w**2), kd=_t(3 * w), ki=_t(p["ki"] * w**3), i_limit=_t(ilim), name="bench"
    )
    return ComputedTorquePID(robot, gains, dt, clip_to_effort=True)


def _smc(robot, dt, d, p):
    k = p["robust"] * d.effort
    phi = p["layer"] * 2.0 * dt * np.asarray(d.stats.minv_max) * k
    gains = SMCGains(l=_t(d.omega * p["omega"]), k=_t(k), phi=_t(phi), name="bench")
    return SlidingModeControl(robot, gains, dt, clip_to_effort=True)


def _sta(robot, dt, d, p):
    w = d.omega * p["omega"]
    L = p["L"] * w * np.asarray(d.stats.minv_max) * 0.1 * d.effort
    gains = STAGains(
        l=_t(w), k1=_t(1.5 * np.sqrt(L)), k2=_t(1.1 * L), w_max=float(2 * L.max()), name="bench"
    )
    return SuperTwistingSMC(robot, gains, dt, clip_to_effort=True)


def _dsmc(law: str):
    def build(robot, dt, d, p):
        lw = d.omega * p["omega"]
        w = float(np.median(lw))
        gains = DSMCGains(
            l=_t(lw),
            rho1=p["rho"] * 0.5 * w,
            rho2=p["rho"] * 0.6 * w,
            mu=0.5,
            beta=p["beta"],
            eps=0.1,
            lambda1=0.05,
            lambda2=0.05,
            K0=p["K0"] * float(np.median(d.effort)),
            name="bench",
        )
        return AdaptiveDSMC(
            robot,
            gains,
            dt,
            law=law,  # type: ignore[arg-type]
            boundary_layer="auto",
            layer_scale=p["layer"],
            clip_to_effort=True,
        )

    return build


_OMEGA = (0.25, 4.0, 1.0)
_KO = (5.0, 200.0, 30.0)
_DSMC_SPACE = {
    "omega": _OMEGA,
    "rho": (0.2, 5.0, 1.0),
    "beta": (0.01, 1.0, 0.1),
    "K0": (1e-4, 0.05, 0.005),
    "layer": (1.0, 8.0, 2.0),
}

#: every family of the benchmark, by name
FAMILIES: Mapping[str, Family] = {
    "CTC-PD": Family("CTC-PD", {"omega": _OMEGA, "zeta": (0.5, 2.0, 1.0)}, _pd),
    "CTC-PID": Family("CTC-PID", {"omega": _OMEGA, "ki": (0.05, 2.0, 1.0)}, _pid),
    "SMC": Family(
        "SMC",
        {"omega": _OMEGA, "robust": (0.01, 0.5, 0.1), "layer": (0.5, 8.0, 1.0)},
        _smc,
    ),
    "super-twisting": Family("super-twisting", {"omega": _OMEGA, "L": (0.1, 10.0, 1.0)}, _sta),
    "DSMC paper law": Family(
        "DSMC paper law",
        _DSMC_SPACE,
        _dsmc("paper"),
        passive_ftc=True,
    ),
    "DSMC per joint": Family(
        "DSMC per joint",
        _DSMC_SPACE,
        _dsmc("per_joint"),
        passive_ftc=True,
    ),
    "CTC-PD + observer": Family(
        "CTC-PD + observer",
        {"omega": _OMEGA, "zeta": (0.5, 2.0, 1.0), "K_O": _KO},
        _pd,
        active=True,
    ),
    "CTC-PID + observer": Family(
        "CTC-PID + observer",
        {"omega": _OMEGA, "ki": (0.05, 2.0, 1.0), "K_O": _KO},
        _pid,
        active=True,
    ),
    "DSMC per joint + observer": Family(
        "DSMC per joint + observer",
        {**_DSMC_SPACE, "K_O": _KO},
        _dsmc("per_joint"),
        passive_ftc=True,
        active=True,
    ),
}


def family(name: str) -> Family:
    try:
        return FAMILIES[name]
    except KeyError:
        raise GainError("controller", name, f"one of {', '.join(FAMILIES)}") from None
