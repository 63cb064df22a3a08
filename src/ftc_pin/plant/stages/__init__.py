"""The plant's stages, one per file: the actuation path and the measurement path.

Actuation, in the order :func:`~ftc_pin.plant.actuators.drive_stages` builds
them: :class:`CommandDelay`, :class:`CommandHold` (command dropout),
:class:`RateLimit`, :class:`Lag`, :class:`Saturation`, then
:class:`ActuatorFaults` and :class:`JointLock`. Measurement, in the order of
:func:`~ftc_pin.plant.sensors.sensor_stages`: :class:`SensorNoise`,
:class:`Quantisation`, :class:`FiniteDifferenceVelocity`, :class:`SensorFaults`,
:class:`MeasurementDelay`. The bases are in :mod:`.base`.
"""

from .actuator_faults import ActuatorFaults
from .base import ActuationStage, MeasurementStage
from .delay import CommandDelay
from .hold import CommandHold
from .lag import Lag
from .lock import JointLock
from .measurement_delay import MeasurementDelay
from .noise import SensorNoise
from .quantisation import Quantisation
from .rate_limit import RateLimit
from .saturation import Saturation
from .sensor_faults import SensorFaults
from .velocity import FiniteDifferenceVelocity

__all__ = [
    "ActuationStage",
    "ActuatorFaults",
    "CommandDelay",
    "CommandHold",
    "FiniteDifferenceVelocity",
    "JointLock",
    "Lag",
    "MeasurementDelay",
    "MeasurementStage",
    "Quantisation",
    "RateLimit",
    "Saturation",
    "SensorFaults",
    "SensorNoise",
]
