"""Ready-made experiments beyond the paper: the 7-DOF Panda with an actuator fault."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..control.dsmc import AdaptiveDSMC
from ..control.gains import DSMCGains
from ..disturbances import SinusoidalVelocityDisturbance
from ..faults.schedules import Step
from ..faults.spec import make_fault
from ..references import MinimumJerkPath, check_reference_limits
from ..robot.loading import load_robot
from ..robot.model import Robot
from ..sim.scenario import Scenario

__all__ = ["PANDA_HOME", "PANDA_WAYPOINTS", "panda_fault_scenario"]

#: a comfortable Panda pose, inside every joint limit [rad]
PANDA_HOME = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])

#: waypoints of the example motion [rad]: home, a reach to the left and down, a
#: reach to the right and up, home; each joint stays well inside its limits
PANDA_WAYPOINTS = np.array(
    [
        PANDA_HOME,
        [0.6, 0.2, 0.3, -1.6, 0.4, 2.1, 1.2],
        [-0.6, -0.5, -0.3, -2.3, -0.4, 1.5, 0.3],
        PANDA_HOME,
    ]
)


def panda_fault_scenario(
    *,
    robot: Robot | None = None,
    dt: float = 1e-3,
    law: str = "per_joint",
    gains: DSMCGains | None = None,
    fault_joints: Sequence[str | int] = ("panda_joint2",),
    factor: float = 0.5,
    fault_time: float = 3.0,
    segment: float = 2.5,
    hold: float = 1.0,
    disturbance_amplitude: float = 0.2,
) -> Scenario:
    """The Panda (fingers locked) on a minimum-jerk path, with loss of effectiveness mid-run.

    Args:
        robot: a loaded Panda (loaded here when None).
        dt: control period [s]; the Panda's torque interface runs at 1 kHz.
        law: ``"per_joint"`` (the generalisation, with ``boundary_layer="auto"``
            and effort clipping) or ``"paper"`` (the paper's law as printed, sgn switching).
        gains: defaults to ``DSMCGains.panda_1khz()``.
        fault_joints: joints whose actuators lose effectiveness at ``fault_time``.
        factor: remaining effectiveness e in (0, 1].
        segment: duration of each of the three path segments [s].
        hold: time at the final pose after the path [s].
        disturbance_amplitude: the paper's kind of disturbance, A sin(q') [N m].
    """
    robot = load_robot("panda") if robot is None else robot
    gains = DSMCGains.panda_1khz() if gains is None else gains
    ref = MinimumJerkPath(PANDA_WAYPOINTS, segment)
    duration = ref.duration + hold
    check_reference_limits(robot, ref, duration)
    options: dict[str, object] = {"law": law}
    if law == "per_joint":
        options.update(boundary_layer="auto", clip_to_effort=True)
    ctrl = AdaptiveDSMC(robot, gains, dt, **options)  # type: ignore[arg-type]
    faults = tuple(
        make_fault("loss_of_effectiveness", j, factor, Step(fault_time)) for j in fault_joints
    )
    q0, v0, _ = ref.evaluate(0.0)
    return Scenario(
        robot=robot,
        controller=ctrl,
        reference=ref,
        duration=duration,
        dt=dt,
        faults=faults,
        disturbance=SinusoidalVelocityDisturbance(disturbance_amplitude),
        q0=q0,
        v0=v0,
        name=f"panda, {law} law, dt = {dt:g} s",
    )
