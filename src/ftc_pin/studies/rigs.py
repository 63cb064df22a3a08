"""One plant builder for every study: the true arm, its drive, its sensors and the robot's rules.

A :class:`Rig` is what a plant is made of for one run. :func:`build_rig` makes
it from a preset name (:data:`RIG_PRESETS`); the benchmark
(:func:`ftc_pin.studies.benchmark.cases.rig_of`) and the campaigns
(``plant = { preset = ... }``) both build their plants here, so a campaign on
the ``faithful`` preset runs the benchmark's plant.

- ``"ideal"``: the plant is the controller's model (or it with a payload);
  ideal actuators and sensors; the safety layer only records;
- ``"franka_like"``, ``"from_urdf"``: the drive and sensor presets of
  :mod:`ftc_pin.plant.presets` (no reflexes, the controller adds gravity);
- ``"faithful"``: the robot's rules are part of the plant
  (:meth:`~ftc_pin.runtime.safety.SafetyLimits.franka`): libfranka's default
  command path (its 100 Hz low-pass, no rate limiter) and the robot's reflexes
  as aborts (torque rate over 1000 N m/s, torque range, joint speed and
  position limits); the robot adds gravity from its own model, so the filter
  and the reflexes see the wire torque; the drive saturates at the URDF's
  effort limits with a 1 ms lag and a 1 ms delay; the robot reports q with
  encoder noise and its own dq with noise. The true arm carries the payload
  and the link spread it is given, and the joint friction it is given (the
  identified Panda's, :meth:`~ftc_pin.disturbances.SigmoidFriction.panda`,
  which no controller's model has);
- ``"faithful_limited"``: the same, with libfranka's ``limit_rate = true``
  (the rate is clamped instead of tripping a reflex).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..disturbances import Disturbance, DisturbanceSum
from ..exceptions import GainError
from ..plant.actuators import Actuators
from ..plant.change import Payload, PlantChange
from ..plant.model import make_plant
from ..plant.presets import franka_like, from_urdf
from ..plant.sensors import Sensors
from ..robot.model import Robot
from ..runtime.safety import SafetyLimits

__all__ = [
    "COM_SPREAD",
    "FAITHFUL_LATENCY",
    "INERTIA_SPREAD",
    "MASS_SPREAD",
    "RIG_PRESETS",
    "Rig",
    "build_rig",
    "true_arm",
]

#: the plants a study may name
RIG_PRESETS = ("ideal", "franka_like", "from_urdf", "faithful", "faithful_limited")
#: spread of the true link parameters around the model's (:func:`true_arm`)
MASS_SPREAD, COM_SPREAD, INERTIA_SPREAD = 0.05, 0.005, 0.10
#: the control period the faithful plants are built for [s] (a Franka's 1 kHz)
FAITHFUL_DT = 1e-3
#: the faithful loop's latency [s]: delay + lag + the command filter's time
#: constant + half a period of hold (the bandwidth bound of a ``for_robot`` design)
FAITHFUL_LATENCY = 1e-3 + 1e-3 + 1.0 / (2 * np.pi * 100.0) + 0.5 * FAITHFUL_DT


@dataclass(frozen=True)
class Rig:
    """What a plant is made of, for one run: the true arm, drive, sensors and the robot's rules.

    Attributes:
        plant: the true arm.
        disturbance: what the plant feels beyond the applied torque (friction
            included); None for nothing.
        actuators, sensors: the drive and sensor stages (None: ideal).
        safety: the robot's rules (None: the safety layer only records).
        robot_gravity: the robot adds gravity itself (a Franka does).
        latency: the loop's latency [s], which bounds a ``for_robot`` bandwidth.
    """

    plant: Robot
    disturbance: Disturbance | None
    actuators: Actuators | None
    sensors: Sensors | None
    safety: SafetyLimits | None
    robot_gravity: bool
    latency: float


def true_arm(model: Robot, payload: Payload | None = None, spread: int | None = None) -> Robot:
    """``model`` with a payload and a seeded spread of its link parameters (either may be None).

    The spread draws each link's mass and inertia within :data:`MASS_SPREAD`
    and :data:`INERTIA_SPREAD` (relative) and shifts its centre of mass within
    :data:`COM_SPREAD` [m], from the seed ``spread``
    (:class:`~ftc_pin.plant.change.PlantChange`).
    """
    if payload is None and spread is None:
        return model
    payloads = () if payload is None else (payload,)
    if spread is None:
        return make_plant(model, PlantChange(payloads=payloads))
    change = PlantChange(
        payloads=payloads,
        seed=spread,
        mass_spread=MASS_SPREAD,
        com_spread=COM_SPREAD,
        inertia_spread=INERTIA_SPREAD,
    )
    return make_plant(model, change)


def _with(friction: Disturbance | None, disturbance: Disturbance | None) -> Disturbance | None:
    if friction is None:
        return disturbance
    if disturbance is None:
        return friction
    return DisturbanceSum((friction, disturbance))


def build_rig(
    model: Robot,
    preset: str,
    dt: float,
    *,
    disturbance: Disturbance | None = None,
    arm: Robot | None = None,
    friction: Disturbance | None = None,
    seed: int = 0,
) -> Rig:
    """The plant of one run (module docstring).

    Args:
        model: the arm as the controller knows it.
        preset: one of :data:`RIG_PRESETS`.
        dt: the control period [s]; the faithful presets need a Franka's 1 ms.
        disturbance: the torque the plant feels (e.g. the paper's 0.2 sin(q')).
        arm: the true arm (:func:`true_arm`); None: ``model`` itself.
        friction: joint friction of the true arm that the model does not have,
            added to ``disturbance`` (before it).
        seed: the sensor noise's seed.

    Raises:
        GainError: an unknown preset, or a faithful preset at another period.
    """
    plant = model if arm is None else arm
    if preset not in RIG_PRESETS:
        raise GainError("plant", preset, f"one of {', '.join(RIG_PRESETS)}")
    dist = _with(friction, disturbance)
    if preset == "ideal":
        return Rig(plant, dist, None, None, None, False, 0.0)
    if preset in ("franka_like", "from_urdf"):
        p = franka_like(seed) if preset == "franka_like" else from_urdf(model, dt, seed=seed)
        if abs(p.dt - dt) > 1e-12 * dt:
            raise GainError("dt", dt, f"the {preset} preset's control period {p.dt:g} s")
        return Rig(plant, dist, p.actuators, p.sensors, None, False, 0.0)
    if abs(dt - FAITHFUL_DT) > 1e-12 * FAITHFUL_DT:
        raise GainError("dt", dt, f"the {preset} plant's control period {FAITHFUL_DT:g} s (1 kHz)")
    # the drive saturates the total joint torque at the URDF's effort limit (physics); the
    # robot's range rule (an abort) is on the wire command, as the other rules are
    actuators = Actuators(effort_limit="urdf", time_constant=1e-3, delay=1e-3)
    sensors = Sensors(
        position_noise=2e-5,
        resolution=2.0 * np.pi / 2**19,
        velocity="measured",
        velocity_noise=1e-3,
        seed=seed,
    )
    safety = SafetyLimits.franka(limit_rate=preset == "faithful_limited")
    return Rig(plant, dist, actuators, sensors, safety, True, FAITHFUL_LATENCY)
