"""The controllers of the benchmark, each a ``for_robot`` design with a tunable parameter space.

The ``+ observer`` families are the active fault-tolerant versions: the same
law with the momentum observer's residual fed forward
(:class:`~ftc_pin.active.ObserverCompensated`), its bandwidth K_O one
more tuned parameter.

Every family is designed with the same bandwidth on every joint
(``bandwidth="uniform"``, :mod:`ftc_pin.control.workspace`): with per-joint
bandwidths a loss of effectiveness on one of two coupled joints (the Panda's
joints 1 and 3) makes the computed-torque error dynamics unstable (the CTC-PD
runs away: ``tests/test_uniform_bandwidth.py``).

Every family bounds the rate of its own whole command to :data:`COMMAND_RATE`
(:class:`~ftc_pin.control.rate.RateLimited`; an active family through
``ObserverCompensated(command_rate=)``, so that its observer sees the bound
command): a controller sent to a Franka through pylibfranka must, because
``ActiveTorqueControl::writeOnce`` applies no rate limiter and the robot stops at
1000 N m/s. The bound is the same for every family, a fixed part of the design,
not tuned; it was chosen after the second benchmark, whose 5 aborts of the best
controller were torque-rate reflexes (2 at the start with an unknown payload, 3
two periods after an onset). The ``faithful_limited`` plant adds libfranka's
own rate limiter (``limit_rate = true``) behind it.

Every family hedges that bound (:data:`HEDGE`, pseudo-control hedging,
:mod:`ftc_pin.control.hedge`): the law's reference gives way by the motion the
torque withheld by the bound would have made, so that a bound command does not
make the law overshoot and ring. It was added after the benchmark at source
1fdecff026c9: 15 of its 19 recoverable aborts (3 to 4 per family) were on
joints 2 and 4 at e = 0.5 to 0.6 (the PID's 4 on joints 1 and 3 at e = 0.2).
The one traced, a per-joint DSMC abort on the elbow, was a slew-rate-induced
oscillation: with the tracking error a few hundredths of a radian, the command
swung between 0 and 87 N m at the bound's rate, each swing larger, until the
joint passed its speed limit; hedged, the per-joint DSMC and sliding mode
recovered all of their aborted runs of that test set. The same fixed value for
every family, not tuned.

Every family is a kind of the one controller registry
(:mod:`ftc_pin.control.registry`), assembled with its observer and rate bound
as a campaign's controllers are (:func:`ftc_pin.studies.controllers.assemble`),
built by its ``for_robot`` design
(:func:`ftc_pin.control.workspace.design`), whose dimensionless scale factors
the tuner searches, so that every controller gets
the same kind of search: a box around its ``for_robot`` point, on a log scale,
searched with the same budget by the same optimiser. The boxes are per
parameter (below), and a box that bound a tuning at its edge was widened.
``params = {}`` is the ``for_robot`` configuration itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from ...control.base import Controller
from ...exceptions import GainError
from ...plant.actuators import Actuators
from ...robot.model import Robot
from ..controllers import ControllerSpec

__all__ = [
    "COMMAND_RATE",
    "DEFAULT_FAMILIES",
    "DESIGN",
    "FAMILIES",
    "HEDGE",
    "Family",
    "family",
]

#: the ``for_robot`` design options of every family (module docstring)
DESIGN: Mapping[str, object] = {"bandwidth": "uniform"}
#: the largest rate of every family's command [N m/s]: 80 % of the Panda's 1000 N m/s
#: torque-rate reflex, the rest left for the gravity the robot adds (which changes as
#: the arm moves) and for the command filter's rounding
COMMAND_RATE = 800.0
#: the return bandwidth of every family's hedge of that bound [rad/s] (module docstring):
#: below the laws' for_robot tracking bandwidth (22 rad/s on the faithful Panda), so that
#: the reference's return does not itself ask for a fast change; fixed, whatever omega
#: the tuner picks
HEDGE = 10.0

#: a parameter: (low, high, default), searched on a log scale
Space = Mapping[str, tuple[float, float, float]]


@dataclass(frozen=True)
class Family:
    """A controller family: a registry kind's ``for_robot`` design, and the box its scales span.

    Attributes:
        name: the family's name in the tables.
        kind: the controller kind in :data:`~ftc_pin.control.registry.CONTROLLER_KINDS`.
        space: the tuned parameters, by their names in the stored presets.
        options: each parameter's ``for_robot`` keyword (the observer's ``K_O`` has none).
        fixed: further ``for_robot`` options (the DSMC's ``law``).
        passive_ftc: a law designed to tolerate faults; active: the observer fed forward.
    """

    name: str
    kind: str
    space: Space
    options: Mapping[str, str]
    fixed: Mapping[str, object] = field(default_factory=dict)
    passive_ftc: bool = False
    active: bool = False

    def spec(self, params: Mapping[str, float] | None = None) -> ControllerSpec:
        """The family with ``params`` (defaults: for_robot) as a study's controller description.

        A benchmark run is a campaign scenario with this controller
        (:meth:`~ftc_pin.studies.benchmark.cases.Case.spec`).
        """
        p = {k: v[2] for k, v in self.space.items()}
        p.update(params or {})
        unknown = sorted(set(p) - set(self.space))
        if unknown:
            raise GainError(f"params.{unknown[0]}", p[unknown[0]], f"one of {list(self.space)}")
        opts: dict[str, object] = {
            self.options[k]: float(v) for k, v in p.items() if k in self.options
        }
        opts.update(DESIGN)
        opts.update(self.fixed)
        return ControllerSpec(
            self.name,
            self.kind,
            "for_robot",
            opts,
            observer=float(p["K_O"]) if self.active else None,
            command_rate=COMMAND_RATE,
            hedge=HEDGE,
        )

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
        model an active family's observer assumes. The same as
        ``self.spec(params).build(robot, dt, latency=latency, drive=drive)``.
        """
        return self.spec(params).build(robot, dt, latency=latency, drive=drive)


# the boxes, widened where the 0.2 tuning bound at an edge (omega at its 4.0 ceiling, the
# per-joint K0 and beta at their floors), where the robot's rules need smoother
# laws (wider boundary layers), where the second benchmark's bound (rho at its
# 0.1 floor, beta at its 1.0 ceiling, K_O at its 200 ceiling), and where the third
# bound (omega at 5.91 of its 6 ceiling, rho at 0.0217 of its 0.02 floor, SMC's
# robust fraction at 0.471 of its 0.5 ceiling), and where the fourth bound (the
# per-joint DSMC + observer's beta at 4.08 of its 5 ceiling, K0 at 0.0435 of its 0.05
# ceiling; SMC's robust at 0.952 of 1.0 is left: its robust gain is then the whole
# effort, a physical ceiling), and where the fifth bound (the per-joint DSMC's omega at
# 11.1 of its 12 ceiling); with the uniform design, omega
# scales the smallest per-joint bandwidth (22 rad/s on the faithful Panda), the
# same for every family
_OMEGA = (0.2, 24.0, 1.0)
_KO = (2.0, 500.0, 30.0)  # at most half the 1 kHz sampling rate (the observer's Euler step)
_DSMC_SPACE = {
    "omega": _OMEGA,
    "rho": (0.002, 5.0, 1.0),
    "beta": (1e-3, 50.0, 0.1),
    "K0": (1e-5, 0.5, 0.005),
    "layer": (1.0, 40.0, 2.0),
}
_PD = {"omega": "omega_scale", "zeta": "zeta"}
_PID = {"omega": "omega_scale", "ki": "ki_scale"}
_DSMC = {
    "omega": "omega_scale",
    "rho": "rho_scale",
    "beta": "beta",
    "K0": "K0_fraction",
    "layer": "layer_scale",
}

#: every family of the benchmark, by name
FAMILIES: Mapping[str, Family] = {
    "CTC-PD": Family("CTC-PD", "computed_torque", {"omega": _OMEGA, "zeta": (0.5, 2.0, 1.0)}, _PD),
    "CTC-PID": Family(
        "CTC-PID", "computed_torque_pid", {"omega": _OMEGA, "ki": (0.05, 2.0, 1.0)}, _PID
    ),
    "SMC": Family(
        "SMC",
        "sliding_mode",
        {"omega": _OMEGA, "robust": (0.003, 1.0, 0.1), "layer": (0.5, 40.0, 1.0)},
        {"omega": "omega_scale", "robust": "robust_fraction", "layer": "layer_scale"},
    ),
    "super-twisting": Family(
        "super-twisting",
        "super_twisting",
        {"omega": _OMEGA, "L": (0.1, 10.0, 1.0)},
        {"omega": "omega_scale", "L": "L_scale"},
    ),
    "DSMC paper law": Family(
        "DSMC paper law",
        "adaptive_dsmc",
        _DSMC_SPACE,
        _DSMC,
        {"law": "paper"},
        passive_ftc=True,
    ),
    "DSMC per joint": Family(
        "DSMC per joint",
        "adaptive_dsmc",
        _DSMC_SPACE,
        _DSMC,
        {"law": "per_joint"},
        passive_ftc=True,
    ),
    "CTC-PD + observer": Family(
        "CTC-PD + observer",
        "computed_torque",
        {"omega": _OMEGA, "zeta": (0.5, 2.0, 1.0), "K_O": _KO},
        _PD,
        active=True,
    ),
    "CTC-PID + observer": Family(
        "CTC-PID + observer",
        "computed_torque_pid",
        {"omega": _OMEGA, "ki": (0.05, 2.0, 1.0), "K_O": _KO},
        _PID,
        active=True,
    ),
    "DSMC per joint + observer": Family(
        "DSMC per joint + observer",
        "adaptive_dsmc",
        {**_DSMC_SPACE, "K_O": _KO},
        _DSMC,
        {"law": "per_joint"},
        passive_ftc=True,
        active=True,
    ),
}


#: the families of the default benchmark: the simplest baselines, the sliding mode
#: baseline, and the project's passive and active fault-tolerant laws
DEFAULT_FAMILIES = ("CTC-PD", "CTC-PID", "SMC", "DSMC per joint", "DSMC per joint + observer")


def family(name: str) -> Family:
    try:
        return FAMILIES[name]
    except KeyError:
        raise GainError("controller", name, f"one of {', '.join(FAMILIES)}") from None
