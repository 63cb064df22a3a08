"""The fair benchmark's scenarios: robots, plants, and disjoint training and test faults.

Every robot tracks a minimum-jerk path through waypoints inside its joint
limits (start on the path, 1 kHz control), with a 0.2 sin(q') [N m]
disturbance. Two plants:

- ``"ideal"``: the plant is the controller's model; actuators and sensors ideal;
- ``"realistic"``: an unmodelled payload on the last link (the Panda: 1.5 kg at
  ``panda_link7``; the others: 10 % of the arm's mass), the Panda's
  :func:`~ftc_pin.plant.franka_like` preset or, for the others,
  :func:`~ftc_pin.plant.from_urdf` (saturation at the URDF limits, a rate
  limit, a lag, one period of delay, encoder noise, filtered finite-difference
  velocity), seeded per case.

Faults are loss-of-effectiveness steps. The training set and the test set are
disjoint in every coordinate that a tuner could overfit: the test set uses
other factors, other onsets and other noise seeds, and the joints the training
set never faulted (on the two-link arm, which has two joints, both sets fault
both joints, with other factors and onsets). Healthy runs are in both sets and
are reported apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ...disturbances import SinusoidalVelocityDisturbance
from ...exceptions import GainError
from ...faults.spec import make_fault
from ...plant.model import payload_at
from ...plant.presets import PlantPreset, franka_like, from_urdf
from ...references import MinimumJerkPath
from ...robot.loading import example_robot_data_dir, load_robot
from ...robot.model import Robot
from ..campaign.estimate import STEP_US, STEP_US_PER_DOF
from ..panda import PANDA_WAYPOINTS

__all__ = ["BENCH_ROBOTS", "Case", "PLANTS", "bench_robot", "cases", "plant_of", "reference_of"]

#: control period of every benchmark run [s]
DT = 1e-3
#: segment duration of the path [s] and hold at its end [s]
SEGMENT, HOLD = 1.5, 1.5
DURATION = 3 * SEGMENT + HOLD
PLANTS = ("ideal", "realistic")


@dataclass(frozen=True)
class BenchRobot:
    """A benchmark robot: how to load it and where its payload goes."""

    key: str
    source: str
    payload_link: str
    payload_mass: float | None  # None: 10 % of the arm's mass


def _erd(rel: str) -> str:
    return str(example_robot_data_dir() / "example-robot-data" / "robots" / rel)


BENCH_ROBOTS = {
    "two_link": BenchRobot("two_link", "two_link", "link2", None),
    "panda": BenchRobot("panda", "panda", "panda_link7", 1.5),
    "ur5": BenchRobot("ur5", "ur5", "wrist_3_link", None),
    "kinova": BenchRobot(
        "kinova", "kinova_description/robots/kinova.urdf", "j2s6s200_link_6", None
    ),
}


def bench_robot(key: str) -> BenchRobot:
    try:
        return BENCH_ROBOTS[key]
    except KeyError:
        raise GainError("robot", key, f"one of {', '.join(BENCH_ROBOTS)}") from None


@lru_cache(maxsize=16)
def model_of(key: str) -> Robot:
    """The controller's model of a benchmark robot (cached per process)."""
    b = bench_robot(key)
    source = b.source if b.source in ("two_link", "panda", "ur5") else _erd(b.source)
    return load_robot(source, gravity=9.81)


@lru_cache(maxsize=16)
def plant_of(key: str, plant: str) -> Robot:
    """The true arm: the model itself (ideal) or the model with its unmodelled payload."""
    model = model_of(key)
    if plant == "ideal":
        return model
    b = bench_robot(key)
    mass = b.payload_mass
    if mass is None:
        mass = 0.1 * float(sum(i.mass for i in model.model.inertias))
    return payload_at(model, b.payload_link, mass, com=(0.0, 0.0, 0.05))


def preset_of(key: str, plant: str, seed: int) -> PlantPreset | None:
    """The actuators and sensors of a plant (None: ideal)."""
    if plant == "ideal":
        return None
    if plant != "realistic":
        raise GainError("plant", plant, f"one of {', '.join(PLANTS)}")
    if key == "panda":
        return franka_like(seed)
    return from_urdf(model_of(key), DT, seed=seed)


@lru_cache(maxsize=16)
def reference_of(key: str) -> MinimumJerkPath:
    """A path home -> out -> back -> home inside the joint limits (the Panda: PANDA_WAYPOINTS)."""
    if key == "panda":
        return MinimumJerkPath(PANDA_WAYPOINTS, SEGMENT)
    r = model_of(key)
    lo = np.where(np.isfinite(r.lower_position_limit), r.lower_position_limit, -np.pi)
    hi = np.where(np.isfinite(r.upper_position_limit), r.upper_position_limit, np.pi)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    amp = np.minimum(0.25 * half, 0.5)
    signs = np.where(np.arange(r.nv) % 2 == 0, 1.0, -1.0)
    home = mid
    way = np.array([home, home + amp * signs, home - amp * signs, home])
    return MinimumJerkPath(way, SEGMENT)


@dataclass(frozen=True)
class Case:
    """One benchmark run: robot, plant, fault (or healthy), noise seed, split.

    Attributes:
        robot: a key of :data:`BENCH_ROBOTS`.
        plant: ``"ideal"`` or ``"realistic"``.
        joint: the faulted joint's index, or None for a healthy run.
        factor: remaining effectiveness e in (0, 1].
        onset: fault onset [s].
        seed: seed of the sensor noise.
        split: ``"train"`` or ``"test"``.
    """

    robot: str
    plant: str
    joint: int | None
    factor: float
    onset: float
    seed: int
    split: str

    @property
    def label(self) -> str:
        if self.joint is None:
            return f"{self.robot}/{self.plant} healthy (seed {self.seed})"
        return (
            f"{self.robot}/{self.plant} e = {self.factor:g} on joint {self.joint + 1} "
            f"at {self.onset:g} s (seed {self.seed})"
        )

    def cost(self) -> float:
        """A rough estimate of the run's time [s], to start long runs first (the campaign's)."""
        n = model_of(self.robot).nv
        per_step = (STEP_US + STEP_US_PER_DOF * n) * 1e-6
        return DURATION / DT * per_step * (2.0 if self.plant == "realistic" else 1.0)

    def faults(self):
        if self.joint is None:
            return ()
        name = model_of(self.robot).joint_names[self.joint]
        return (make_fault("loss_of_effectiveness", name, self.factor, self.onset),)

    def disturbance(self) -> SinusoidalVelocityDisturbance:
        return SinusoidalVelocityDisturbance(0.2)


def cases(robot: str, plant: str, split: str) -> list[Case]:
    """The training or test cases of a robot and plant (module docstring: disjoint sets)."""
    n = model_of(robot).nv
    if split == "train":
        joints = [j for j in range(n) if j % 2 == 1] if n > 2 else list(range(n))
        out = [Case(robot, plant, None, 1.0, 0.0, 1, "train")]
        out += [Case(robot, plant, j, 0.6, 2.0, 1, "train") for j in joints[:3]]
        return out
    if split == "test":
        joints = [j for j in range(n) if j % 2 == 0] if n > 2 else list(range(n))
        factors, onsets = (0.3, 0.45, 0.75), (1.7, 2.6)
        out = [Case(robot, plant, None, 1.0, 0.0, 11 + s, "test") for s in range(2)]
        k = 0
        for j in joints:
            for f in factors:
                out.append(Case(robot, plant, j, f, onsets[k % 2], 20 + k, "test"))
                k += 1
        return out
    raise GainError("split", split, "'train' or 'test'")
