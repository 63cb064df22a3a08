"""The simulator: the closed loop, its integrators, the result, and the scenario of a run."""

from ..plant.integrators import INTEGRATORS, Integrator
from .loop import simulate
from .result import SimulationResult
from .scenario import Scenario

__all__ = ["INTEGRATORS", "Integrator", "Scenario", "SimulationResult", "simulate"]
