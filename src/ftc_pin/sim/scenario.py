"""A scenario: one closed-loop experiment, described completely, run by :meth:`Scenario.run`."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..control.base import Controller
from ..disturbances import Disturbance
from ..exceptions import GainError
from ..faults.actuator import ActuatorFault
from ..faults.sensor import SensorFault
from ..plant.actuators import Actuators
from ..plant.integrators import Integrator
from ..plant.presets import PlantPreset
from ..plant.sensors import Sensors
from ..references import Reference
from ..robot.model import Robot
from ..runtime.safety import SafetyLimits
from .loop import simulate
from .result import SimulationResult

__all__ = ["Scenario"]


@dataclass(frozen=True)
class Scenario:
    """A complete closed-loop experiment: every argument of :func:`~ftc_pin.simulate`.

    This is the one description of a run in ftc_pin: the paper's cases
    (:func:`ftc_pin.studies.paper.cases.paper_scenario`), the Panda example
    (:func:`ftc_pin.studies.panda.panda_fault_scenario`), the campaigns (each
    row's spec builds one) and the CLI all make a ``Scenario`` and call
    :meth:`run`. It pickles (robots and controllers rebuild themselves), so it
    can be sent to a worker process.
    """

    robot: Robot
    controller: Controller
    reference: Reference
    duration: float
    dt: float
    faults: tuple[ActuatorFault | SensorFault, ...] = ()
    disturbance: Disturbance | None = None
    q0: np.ndarray | None = None
    v0: np.ndarray | None = None
    integrator: Integrator = "rk4"
    substeps: int = 1
    max_velocity: float | None = None
    plant: Robot | None = None
    actuators: Actuators | None = None
    sensors: Sensors | None = None
    engine: str = "pinocchio"
    safety: SafetyLimits | None = None
    robot_gravity: bool = False
    name: str = ""

    def run(self, *, progress: bool | None = None) -> SimulationResult:
        """Simulate the scenario (the controller is reset first)."""
        return simulate(
            self.robot,
            self.controller,
            self.reference,
            duration=self.duration,
            dt=self.dt,
            faults=self.faults,
            disturbance=self.disturbance,
            q0=self.q0,
            v0=self.v0,
            integrator=self.integrator,
            substeps=self.substeps,
            progress=progress,
            max_velocity=self.max_velocity,
            plant=self.plant,
            actuators=self.actuators,
            sensors=self.sensors,
            engine=self.engine,
            safety=self.safety,
            robot_gravity=self.robot_gravity,
        )

    def realistic(self, preset: PlantPreset, *, plant: Robot | None = None) -> Scenario:
        """The same scenario on a realistic plant: the preset's actuators and sensors.

        Raises:
            GainError: the preset's control period differs from the scenario's.
        """
        if not math.isclose(preset.dt, self.dt, rel_tol=1e-12):
            raise GainError("preset.dt", preset.dt, f"the scenario's control period {self.dt} s")
        return replace(
            self,
            actuators=preset.actuators,
            sensors=preset.sensors,
            plant=self.plant if plant is None else plant,
            name=f"{self.name} [{preset.name}]",
        )
