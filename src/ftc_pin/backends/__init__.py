"""Robot backends: what the control loop drives, behind one seam (:mod:`.base`).

- :class:`~ftc_pin.backends.simulated.SimulatedRobot`: the plant, its engines,
  actuators, sensors and physical faults;
- :class:`~ftc_pin.backends.franka.FrankaRobot`: a Franka through ``pylibfranka``
  (``pip install 'ftc_pin[franka]'``; imported lazily);
- :mod:`~ftc_pin.backends.franky_sim`: a simulated Franka that speaks the
  robot's network protocol, on a loopback address.
"""

from .base import Measurement, RobotBackend
from .simulated import SimulatedRobot

__all__ = ["Measurement", "RobotBackend", "SimulatedRobot"]
