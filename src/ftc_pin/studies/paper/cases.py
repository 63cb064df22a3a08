"""The paper's simulation study (Section 4) as data: cases, scenario, Table 1 claims."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...control.dsmc import AdaptiveDSMC
from ...control.gains import DSMCGains
from ...disturbances import SinusoidalVelocityDisturbance
from ...exceptions import FaultError
from ...faults.actuator import ActuatorFault
from ...faults.schedules import Step
from ...faults.spec import make_fault
from ...references import Sinusoid
from ...robot.loading import load_robot
from ...sim.scenario import Scenario

__all__ = [
    "PAPER_CASES",
    "paper_scenario",
    "PAPER_DURATION",
    "PAPER_FAULT_TIME",
    "PAPER_GRAVITY",
    "PaperCase",
    "TABLE1_CLAIMS",
    "paper_case",
]

#: gravity of the paper's model (45) [m/s^2]
PAPER_GRAVITY = 9.8
#: fault onset in cases 2-4 [s]
PAPER_FAULT_TIME = 10.0
#: simulated time; the paper's figures span 20 s
PAPER_DURATION = 20.0


@dataclass(frozen=True)
class PaperCase:
    """One of the paper's four cases.

    Attributes:
        number: 1-4.
        factors: the loss-of-effectiveness factor e_i after the fault, per joint
            index (joints not listed stay healthy).
        description: the paper's wording.
    """

    number: int
    factors: tuple[tuple[int, float], ...]
    description: str

    def faults(self) -> tuple[ActuatorFault, ...]:
        """The faults of this case: loss-of-effectiveness steps at 10 s."""
        return tuple(
            make_fault("loss_of_effectiveness", j, e, Step(PAPER_FAULT_TIME))
            for j, e in self.factors
        )

    @property
    def faulted_joints(self) -> tuple[int, ...]:
        return tuple(j for j, _ in self.factors)


PAPER_CASES: dict[int, PaperCase] = {
    1: PaperCase(1, (), "links 1 and 2 healthy, E = I"),
    2: PaperCase(2, ((1, 0.2),), "link 2 fault at 10 s, e2 = 0.2"),
    3: PaperCase(3, ((0, 0.6),), "link 1 fault at 10 s, e1 = 0.6"),
    4: PaperCase(4, ((0, 0.6), (1, 0.2)), "both links fault at 10 s, e1 = 0.6, e2 = 0.2"),
}


def paper_case(number: int) -> PaperCase:
    """Case ``number`` (1-4)."""
    try:
        return PAPER_CASES[int(number)]
    except (KeyError, ValueError, TypeError):
        raise FaultError(f"case = {number!r}: the paper has cases 1, 2, 3 and 4") from None


def paper_reference() -> Sinusoid:
    """q_d1 = 0.7 sin(pi t), q_d2 = sin(pi t) [rad]."""
    return Sinusoid.paper()


def paper_disturbance() -> SinusoidalVelocityDisturbance:
    """tau_d = 0.2 sin(q') [N m]."""
    return SinusoidalVelocityDisturbance(0.2)


#: Table 1 ("time of fault tolerance" [s]) per case and link (0-based joint index):
#: (position, speed, torque). For case 1 the paper's text gives the claims
#: "track within 5 s" and "torque converges within 4 s" measured from t = 0;
#: None is the paper's "/".
TABLE1_CLAIMS: dict[int, dict[int, tuple[float | None, float | None, float | None]]] = {
    1: {0: (5.0, 5.0, 4.0), 1: (5.0, 5.0, 4.0)},
    2: {0: (None, None, None), 1: (5.0, 5.0, 3.0)},
    3: {0: (7.0, 7.0, 3.0), 1: (None, None, None)},
    4: {0: (7.0, 7.0, 3.0), 1: (5.0, 5.0, 3.0)},
}


def claim_met(claim: float | None, measured: float) -> bool | None:
    """Whether a measured time meets a claim (<=); None where the paper claims nothing."""
    if claim is None:
        return None
    return bool(math.isfinite(measured) and measured <= claim)


def paper_scenario(
    case: int,
    gains: DSMCGains,
    dt: float,
    *,
    duration: float = PAPER_DURATION,
    substeps: int = 1,
    **controller_options: object,
) -> Scenario:
    """Case ``case`` of the paper on the bundled arm as a :class:`~ftc_pin.Scenario`.

    Gravity 9.8, q(0) = q'(0) = 0, the paper's reference and disturbance, the
    case's faults at 10 s, an :class:`~ftc_pin.AdaptiveDSMC` with ``gains`` at
    control period ``dt`` (extra keyword arguments go to the controller).
    """
    c = paper_case(case)
    robot = load_robot("two_link", gravity=PAPER_GRAVITY)
    return Scenario(
        robot=robot,
        controller=AdaptiveDSMC(robot, gains, dt, **controller_options),  # type: ignore[arg-type]
        reference=paper_reference(),
        duration=duration,
        dt=dt,
        faults=c.faults(),
        disturbance=paper_disturbance(),
        substeps=substeps,
        name=f"paper case {c.number}",
    )
