"""From a campaign's plain data to the objects of a run: the robot, its plant, its reference.

The plant is made by the one plant builder of every study
(:func:`ftc_pin.studies.rigs.build_rig`), so a campaign's ``faithful`` plant
is the benchmark's.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import Any

from ...disturbances import SigmoidFriction, SinusoidalVelocityDisturbance
from ...exceptions import CampaignError, GainError
from ...plant.change import Payload
from ...references import MinimumJerkPath, Reference, Sinusoid
from ...robot.loading import load_robot
from ...robot.model import Robot
from ..panda import PANDA_WAYPOINTS
from ..paths import multisine
from ..rigs import Rig, build_rig, true_arm
from .values import PLANT_PRESETS

__all__ = ["PANDA_JOINTS", "friction_of", "plant_label", "reference", "rig", "robot"]

#: the joints of the arm whose identified friction ``friction = "panda"`` adds
PANDA_JOINTS = 7


@lru_cache(maxsize=8)
def robot(source: str, gravity: float | None, locked: tuple[str, ...]) -> Robot:
    """The robot ``source`` (a name or a URDF path), cached per process."""
    return load_robot(source, locked_joints=locked, gravity=gravity)


def friction_of(spec: Any, arm: Robot | None = None) -> str:
    """The joint friction a robot's plant adds: the ``friction`` given, else ``"panda"``
    on the faithful presets of the robot named ``panda`` (all 7 joints), else ``"none"``."""
    p = dict(spec.plant)
    if "friction" in p:
        return str(p["friction"])
    faithful = str(p.get("preset", "ideal")).startswith("faithful")
    whole = arm is None or arm.nv == PANDA_JOINTS
    return "panda" if faithful and spec.source == "panda" and whole else "none"


def plant_label(spec: Any) -> str:
    """The ``plant`` column of a :class:`~ftc_pin.studies.campaign.spec.RobotSpec`'s rows:
    the preset, the payload's mass, the spread's seed, the Panda friction, the noise
    seed and an engine other than Pinocchio
    (``faithful + 1.5 kg payload, spread 1000, Panda friction, seed 31, MuJoCo``)."""
    p = dict(spec.plant)
    label = str(p.get("preset", "ideal"))
    if "payload" in p:
        pl = dict(p["payload"])
        label += f" + {pl.get('mass')} kg payload"
    if "spread" in p:
        label += f", spread {p['spread']}"
    if friction_of(spec) == "panda":
        label += ", Panda friction"
    if "seed" in p:
        label += f", seed {p['seed']}"
    if getattr(spec, "engine", "pinocchio") != "pinocchio":
        label += ", MuJoCo" if spec.engine == "mujoco" else f", {spec.engine}"
    return label


@lru_cache(maxsize=32)
def _true_arm(model: Robot, payload: Payload | None, spread: int | None) -> Robot:
    """:func:`..rigs.true_arm`, cached per process (a run's plant is built once per arm)."""
    return true_arm(model, payload, spread)


def rig(spec: Any, arm: Robot, dt: float, disturbance: Mapping[str, Any] | None) -> Rig:
    """The plant of a robot's runs, by the one plant builder (:func:`..rigs.build_rig`)."""
    p = dict(spec.plant)
    unknown = sorted(set(p) - {"preset", "payload", "seed", "spread", "friction"})
    if unknown:
        raise CampaignError(f"robot {spec.source!r}: unknown plant key {unknown[0]!r}")
    name = str(p.get("preset", "ideal"))
    if name not in PLANT_PRESETS:
        raise CampaignError(
            f"robot {spec.source!r}: plant.preset = {name!r}; expected one of "
            f"{', '.join(PLANT_PRESETS)}"
        )
    dist = None
    if disturbance is not None:
        dist = SinusoidalVelocityDisturbance(float(disturbance.get("amplitude", 0.2)))
    payload = None
    if "payload" in p:
        pl = dict(p["payload"])
        com = tuple(float(x) for x in pl.get("com", (0.0, 0.0, 0.0)))
        payload = Payload(str(pl["link"]), float(pl["mass"]), com)
    spread = int(p["spread"]) if "spread" in p else None
    kind = friction_of(spec, arm)
    if kind == "panda" and arm.nv != PANDA_JOINTS:
        raise CampaignError(
            f"robot {spec.source!r}: plant.friction = 'panda' is the identified friction of "
            f'the Panda\'s {PANDA_JOINTS} joints; this arm has {arm.nv}; expected "none"'
        )
    friction = SigmoidFriction.panda() if kind == "panda" else None
    try:
        return build_rig(
            arm,
            name,
            dt,
            disturbance=dist,
            arm=_true_arm(arm, payload, spread),
            friction=friction,
            seed=int(p.get("seed", 0)),
        )
    except GainError as exc:
        if exc.name == "dt":  # the plan's period, not a gain
            raise CampaignError(
                f"robot {spec.source!r}: campaign.dt = {exc.value!r} does not suit "
                f"plant.preset = {name!r}: expected {exc.expected}"
            ) from None
        raise CampaignError(f"robot {spec.source!r}: plant.preset = {name!r}: {exc}") from None


def reference(spec: Any, arm: Robot) -> Reference:
    """The reference a :class:`~ftc_pin.studies.campaign.spec.RobotSpec`'s robot tracks."""
    ref = dict(spec.reference)
    kind = ref.pop("kind")
    if kind == "paper":
        return Sinusoid.paper()
    if kind == "sinusoid":
        return Sinusoid(n=arm.nv, **ref)
    if kind == "multisine":
        return multisine(arm, int(ref["path"]), ref.get("home"))
    return MinimumJerkPath(PANDA_WAYPOINTS, ref.get("segment", 2.5))
