"""The simulator: simulate (the loop on a simulated robot), the result, its log, the scenario."""

from ..plant.integrators import INTEGRATORS, Integrator
from .loop import simulate
from .result import SimulationResult
from .scenario import Scenario

__all__ = ["INTEGRATORS", "Integrator", "Scenario", "SimulationResult", "simulate"]
