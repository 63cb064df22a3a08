"""The realistic plant: a true arm that differs from the model, actuators, sensors, presets.

The closed loop is controller -> actuators -> plant -> sensors -> controller;
:func:`ftc_pin.simulate` takes ``plant=``, ``actuators=``, ``sensors=`` and
``engine=``. Every stage is a frozen, validated object with units in its
docstring, and the defaults are the ideal loop.
"""

from .actuators import Actuators
from .errors import LinkNotFoundError
from .model import (
    POINT_MASS_INERTIA,
    Payload,
    PlantChange,
    export_urdf,
    make_plant,
    payload_at,
    perturbed,
)
from .presets import PlantPreset, franka_like, from_urdf, ideal
from .sensors import Sensors

__all__ = [
    "POINT_MASS_INERTIA",
    "Actuators",
    "LinkNotFoundError",
    "Payload",
    "PlantChange",
    "PlantPreset",
    "Sensors",
    "export_urdf",
    "franka_like",
    "from_urdf",
    "ideal",
    "make_plant",
    "payload_at",
    "perturbed",
]
