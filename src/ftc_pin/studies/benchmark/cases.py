"""The benchmark's scenarios: robots, plants, paths, payloads, disjoint training and test faults.

**Paths that keep moving.** Every run tracks a multi-sine about the robot's home
pose (one sinusoid per joint, amplitude, frequency and phase drawn from the
path's seed), at full amplitude until :data:`MOVE_UNTIL`, brought to rest by a
minimum-jerk fade over :data:`FADE` and held for :data:`REST`: a fault starts
between 1.2 and 3.0 s, so at least 2 s of motion is left to recover in. The
fade takes 1 s: a 0.5 s fade asked for up to 9 rad/s^2 and 1.1 rad/s, five
times the motion's acceleration, and stopping that fast tripped the reflexes.
The run starts on the path (q0, v0 = q_d(0), q_d'(0)); 1 kHz control.

**Plants** (:data:`PLANTS`):

- ``"ideal"``: the plant is the controller's model; ideal actuators and sensors;
  the safety layer only records;
- ``"faithful"``: the robot's rules are part of the plant
  (:meth:`~ftc_pin.runtime.safety.SafetyLimits.franka`): libfranka's default
  command path (its 100 Hz low-pass, no rate limiter) and the robot's reflexes
  as aborts (torque rate over 1000 N m/s, torque range, joint speed and position
  limits); the robot adds gravity from its own model, so the filter and the
  reflexes see the wire torque; it reports q with encoder noise and its own dq
  with noise. The true arm differs from the controller's model where it matters:
  the identified Panda friction (:data:`~ftc_pin.disturbances.GAZ_2019_PANDA_FRICTION`,
  on the Panda only) that the model does not have, link masses, centres of
  mass and inertias off by a seeded spread, and an unmodelled payload whose mass
  and place vary between cases; plus the 0.2 sin(q') [N m] disturbance
  (on every plant; smaller on an arm it would accelerate more than the Panda,
  :func:`disturbance_of`);
- ``"faithful_limited"``: the same, with libfranka's ``limit_rate = true``
  (the rate is clamped instead of tripping a reflex).

**Faults** are loss-of-effectiveness steps. The training set and the test set
are disjoint in every coordinate that a tuner could overfit: other paths,
payloads, factors, onsets, plant spreads and noise seeds. Joints are not
disjoint: the test set faults every joint, the training set the shoulder and
elbow (:data:`TRAIN_JOINTS`, where the previous benchmark's aborts were), where
its fault is physically recoverable. Healthy runs are in both
sets and are reported apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ...disturbances import SigmoidFriction, SinusoidalVelocityDisturbance
from ...exceptions import GainError
from ...faults.spec import make_fault
from ...plant.change import Payload
from ...references import FadeOut
from ...robot.loading import example_robot_data_dir, load_robot
from ...robot.model import Robot
from .. import rigs
from ..campaign.estimate import STEP_US, STEP_US_PER_DOF
from ..campaign.spec import RobotSpec, ScenarioSpec
from ..controllers import ControllerSpec
from ..panda import PANDA_HOME
from ..paths import DURATION, FADE, MOVE_UNTIL, REST, SPEED_SHARE, home_pose, multisine
from ..rigs import Rig, build_rig
from ..rows import Judging

__all__ = [
    "BENCH_ROBOTS",
    "DURATION",
    "FADE",
    "MOVE_UNTIL",
    "PLANTS",
    "REST",
    "SPEED_SHARE",
    "Case",
    "Rig",
    "bench_robot",
    "cases",
    "rig_of",
]

#: control period of every benchmark run [s]
DT = 1e-3
PLANTS = ("ideal", "faithful", "faithful_limited")
#: the arm whose disturbance the others' are scaled to (:func:`disturbance_of`)
REFERENCE_ARM = "panda"
#: the paper's disturbance amplitude [N m]
DISTURBANCE = 0.2


@dataclass(frozen=True)
class BenchRobot:
    """A benchmark robot: how to load it, where its payload goes, its home pose."""

    key: str
    source: str
    payload_link: str
    home: tuple[float, ...] | None = None  # None: the middle of the joint ranges


def _erd(rel: str) -> str:
    return str(example_robot_data_dir() / "example-robot-data" / "robots" / rel)


BENCH_ROBOTS = {
    "two_link": BenchRobot("two_link", "two_link", "link2"),
    "panda": BenchRobot("panda", "panda", "panda_link7", tuple(PANDA_HOME)),
    "ur5": BenchRobot("ur5", "ur5", "wrist_3_link"),
    "kinova": BenchRobot("kinova", "kinova_description/robots/kinova.urdf", "j2s6s200_link_6"),
}


def bench_robot(key: str) -> BenchRobot:
    try:
        return BENCH_ROBOTS[key]
    except KeyError:
        raise GainError("robot", key, f"one of {', '.join(BENCH_ROBOTS)}") from None


#: gravity of every benchmark robot [m/s^2]
GRAVITY = 9.81


def _source(key: str) -> str:
    """What :func:`~ftc_pin.load_robot` loads robot ``key`` from: a name or a URDF path."""
    b = bench_robot(key)
    return b.source if b.source in ("two_link", "panda", "ur5") else _erd(b.source)


@lru_cache(maxsize=16)
def model_of(key: str) -> Robot:
    """The controller's model of a benchmark robot (cached per process)."""
    return load_robot(_source(key), gravity=GRAVITY)


def home_of(key: str) -> np.ndarray:
    """The home pose of robot ``key``: its own, else the middle of its joint ranges."""
    b = bench_robot(key)
    return home_pose(model_of(key), b.home)


@lru_cache(maxsize=64)
def reference_of(key: str, path: int) -> FadeOut:
    """Path ``path`` of robot ``key`` about its home pose (:func:`..paths.multisine`).

    The Kinova's 0.63 rad/s shoulders would otherwise abort on the speed reflex
    before any fault, so its amplitudes shrink to :data:`SPEED_SHARE` of the
    limits; no Panda, UR5 or two-link path is changed by this (their limits are
    2.2 rad/s and more, and their paths ask at most 0.8 rad/s: a third of the Panda's).
    """
    return multisine(model_of(key), path, home_of(key))


#: the payloads: (mass [kg], centre of mass [m] in the payload link's frame);
#: ``"calibration"`` only calibrates the diagnosis' thresholds
#: (``scripts/diagnosis_mismatch.py``; no benchmark case uses it): with the training
#: payload it spans the Panda's rated 3 kg, at places none of the test payloads has
PAYLOADS = {
    "train": ((1.0, (0.0, 0.0, 0.06)), (2.0, (0.0, 0.03, 0.07))),
    "test": ((0.5, (0.0, 0.0, 0.10)), (1.5, (0.04, 0.0, 0.05)), (2.5, (0.0, 0.05, 0.08))),
    "calibration": ((2.0, (0.0, -0.04, 0.07)), (3.0, (0.03, 0.0, 0.06))),
}


@dataclass(frozen=True)
class Case:
    """One benchmark run: robot, plant, path, payload, plant spread, fault, noise seed, split.

    Attributes:
        robot: a key of :data:`BENCH_ROBOTS`.
        plant: one of :data:`PLANTS`.
        joint: the faulted joint's index, or None for a healthy run.
        factor: remaining effectiveness e in (0, 1].
        onset: fault onset [s].
        seed: seed of the sensor noise.
        split: ``"train"`` or ``"test"`` (or ``"calibration"``: the diagnosis'
            threshold calibration, :data:`PAYLOADS`).
        path: the path's seed (:func:`reference_of`).
        payload: index into ``PAYLOADS[split]`` (ignored on the ideal plant).
        spread: seed of the link-parameter spread (ignored on the ideal plant).
    """

    robot: str
    plant: str
    joint: int | None
    factor: float
    onset: float
    seed: int
    split: str
    path: int = 0
    payload: int = 0
    spread: int = 0

    @property
    def label(self) -> str:
        where = f"path {self.path}"
        if self.plant != "ideal":
            m = PAYLOADS[self.split][self.payload][0]
            where += f", {m:g} kg, spread {self.spread}"
        if self.joint is None:
            return f"{self.robot}/{self.plant} healthy ({where}, seed {self.seed})"
        return (
            f"{self.robot}/{self.plant} e = {self.factor:g} on joint {self.joint + 1} "
            f"at {self.onset:g} s ({where}, seed {self.seed})"
        )

    @property
    def key(self) -> tuple:
        """What makes the run the same run (the fragility rerun changes only the seed)."""
        return (
            self.robot,
            self.plant,
            self.joint,
            self.factor,
            self.onset,
            self.split,
            self.path,
            self.payload,
            self.spread,
        )

    def cost(self) -> float:
        """A rough estimate of the run's time [s], to start long runs first (the campaign's)."""
        n = model_of(self.robot).nv
        per_step = (STEP_US + STEP_US_PER_DOF * n) * 1e-6
        return DURATION / DT * per_step * (2.0 if self.plant != "ideal" else 1.0)

    def faults(self):
        if self.joint is None:
            return ()
        name = model_of(self.robot).joint_names[self.joint]
        return (make_fault("loss_of_effectiveness", name, self.factor, self.onset),)

    def reference(self) -> FadeOut:
        return reference_of(self.robot, self.path)

    def rig(self) -> Rig:
        return rig_of(self.robot, self.plant, self.split, self.payload, self.spread, self.seed)

    def spec(
        self,
        controller: ControllerSpec,
        judging: Judging | None = None,
        healthy_from: float = 0.5,
    ) -> ScenarioSpec:
        """This run of ``controller`` as a campaign scenario: the one scenario description.

        Its robot is the benchmark's model with the path as a ``multisine``
        reference about the home pose, started on it; its plant the
        :func:`rig_of` of this case (``preset``, ``payload``, ``spread``,
        ``friction`` and ``seed``; ``{}`` on the ideal plant); its fault, the
        disturbance, the period and the duration this case's, judged by
        ``judging`` (default: :class:`~ftc_pin.studies.rows.Judging`'s; its bands
        and ``min_hold``, since a scenario keeps the default divergence bound and
        filter threshold, and refuses others) with healthy runs from
        ``healthy_from``. The campaign's
        :func:`~ftc_pin.studies.campaign.run.run_scenario` runs it.
        """
        b = bench_robot(self.robot)
        plant: dict = {}
        if self.plant != "ideal":
            if self.plant not in PLANTS:
                raise GainError("plant", self.plant, f"one of {', '.join(PLANTS)}")
            mass, com = PAYLOADS[self.split][self.payload]
            plant = {
                "preset": self.plant,
                "payload": {"link": b.payload_link, "mass": mass, "com": list(com)},
                "spread": self.spread,
                "friction": "panda" if self.robot == "panda" else "none",
                "seed": self.seed,
            }
        judging = judging or Judging()
        default = Judging()
        for name in ("diverged", "filter_active"):  # a scenario has no field for them
            if getattr(judging, name) != getattr(default, name):
                raise GainError(
                    f"judging.{name}", getattr(judging, name), f"{getattr(default, name)!r}"
                )
        faulted = self.joint is not None
        return ScenarioSpec(
            robot=RobotSpec(
                source=_source(self.robot),
                gravity=GRAVITY,
                reference={
                    "kind": "multisine",
                    "path": self.path,
                    "home": [float(x) for x in home_of(self.robot)],
                },
                start_on_reference=True,
                plant=plant,
            ),
            controller=controller,
            fault_kind="loss_of_effectiveness" if faulted else None,
            fault_joint=model_of(self.robot).joint_names[self.joint] if faulted else None,
            factor=self.factor if faulted else None,
            onset=self.onset if faulted else None,
            duration=DURATION,
            dt=DT,
            disturbance={"kind": "sinusoidal_velocity", "amplitude": disturbance_of(self.robot)},
            position_band=judging.position_band,
            speed_band=judging.speed_band,
            min_hold=judging.min_hold,
            healthy_from=healthy_from,
            label=f"{controller.name} on {self.label}",
        )


@lru_cache(maxsize=32)
def true_arm(key: str, split: str, payload: int, spread: int) -> Robot:
    """The true arm of a faithful plant: the model with a payload and a seeded spread."""
    b = bench_robot(key)
    mass, com = PAYLOADS[split][payload]
    return rigs.true_arm(model_of(key), Payload(b.payload_link, mass, com), spread)


@lru_cache(maxsize=16)
def _inverse_inertia_norm(key: str) -> float:
    """||H(home)^-1||_inf of robot ``key`` [1/(kg m^2)]: the most acceleration per N m."""
    r = model_of(key)
    return float(np.abs(np.linalg.inv(r.mass_matrix(home_of(key)))).sum(axis=1).max())


def disturbance_of(key: str) -> float:
    """The amplitude of robot ``key``'s disturbance [N m], the same on every joint.

    The paper's 0.2 N m, scaled down where it would ask more acceleration at
    home than it asks of the Panda: DISTURBANCE times the smaller of 1 and
    ||H_panda^-1||_inf / ||H^-1||_inf (both at home; 177 and 11711 1/(kg m^2)
    for the Kinova). On the Kinova's light wrist 0.2 N m asks hundreds of
    rad/s^2, through the inertia's coupling too, and no healthy law passes it;
    no Panda, UR5 or two-link amplitude changes.
    """
    if key == REFERENCE_ARM:
        return DISTURBANCE
    scale = _inverse_inertia_norm(REFERENCE_ARM) / _inverse_inertia_norm(key)
    return DISTURBANCE * min(1.0, scale)


def rig_of(key: str, plant: str, split: str, payload: int, spread: int, seed: int) -> Rig:
    """The plant of a case (module docstring), by the one plant builder (:mod:`..rigs`)."""
    model = model_of(key)
    dist = SinusoidalVelocityDisturbance(disturbance_of(key))
    if plant == "ideal":
        return build_rig(model, "ideal", DT, disturbance=dist)
    if plant not in PLANTS:
        raise GainError("plant", plant, f"one of {', '.join(PLANTS)}")
    return build_rig(
        model,
        plant,
        DT,
        disturbance=dist,
        arm=true_arm(key, split, payload, spread),
        friction=SigmoidFriction.panda() if key == "panda" else None,
        seed=seed,
    )


#: the test grid: remaining effectiveness, onsets [s], paths, noise seeds
TEST_FACTORS = (0.2, 0.35, 0.5, 0.6, 0.75, 0.9)
TEST_ONSETS = (1.3, 1.95, 2.55, 2.85)
TEST_PATHS = (16, 17, 18, 19, 20, 21)
TEST_SEEDS = (46, 47, 48, 49, 50)
#: the first plant-spread seeds of the test faults and healthy runs
TEST_SPREADS = (2600, 2900)
# drawn afresh for this benchmark, whose design (every family's hedge of its rate bound,
# families.HEDGE) was chosen after the held-out results of the one at source
# 1fdecff026c9: those used paths 13-15, seeds 41-45, onsets 1.15-2.95 s and spreads
# from 2000 and 2300; the fourth paths 7-9, seeds 31-35, onsets 1.2-3.0 s and spreads
# from 1000 and 1300; the second paths 4-6, seeds 21-25, onsets 1.1-2.9 s and spreads
# from 300 and 600; the first paths 1-3, seeds 11-15, onsets 1.0-2.8 s and spreads
# from 100 and 500 (paths 10-12 were a diagnosis check's)
#: the training rigs: (path, payload index, plant spread, noise seed, factor, onset [s]);
#: none of their paths, payloads, spreads, seeds, factors or onsets is in the test set.
#: A second rig since the fourth benchmark: tuned 100 trials on the first alone, the
#: presets overfit it (the per-joint DSMC + observer: 89/105 held out, 10 fragile)
TRAIN_RIGS = ((100, 0, 1, 1, 0.67, 1.9), (101, 1, 2, 2, 0.55, 2.7))
#: the first rig's path, factor, onset and noise seed
TRAIN_PATH, TRAIN_FACTOR, TRAIN_ONSET, TRAIN_SEED = (TRAIN_RIGS[0][i] for i in (0, 4, 5, 3))
#: the joints the training set faults, where the fault is recoverable: the shoulder and
#: elbow (joints 1 to 4, where the previous benchmark's aborts were); all of a smaller arm
TRAIN_JOINTS = (0, 1, 2, 3)
#: the fragility rerun adds this to a test case's noise seed
FRAGILE_SEED_OFFSET = 1000


def cases(robot: str, plant: str, split: str) -> list[Case]:
    """The training or test cases of a robot and plant (module docstring: disjoint sets).

    Training: on each of :data:`TRAIN_RIGS`, one healthy run and one fault on
    each of :data:`TRAIN_JOINTS` (the rig's factor at its onset), the physically
    recoverable ones only (:func:`~ftc_pin.analysis.feasibility.check_feasible`
    on the true arm). Test: every joint x every
    :data:`TEST_FACTORS` x every :data:`TEST_PATHS` (252 faults on a 7-joint arm),
    with the onsets, payloads and noise seeds assigned so that every factor meets
    every one of them across the joints and paths, a plant spread of its own per
    fault, and one healthy run per path and payload.
    """
    n = model_of(robot).nv
    if split == "train":
        from ...analysis.feasibility import check_feasible

        out = []
        joints = [j for j in TRAIN_JOINTS if j < n] if n > max(TRAIN_JOINTS) else range(n)
        for path, payload, spread, seed, factor, onset in TRAIN_RIGS:
            out.append(Case(robot, plant, None, 1.0, 0.0, seed, "train", path, payload, spread))
            for j in joints:
                c = Case(robot, plant, j, factor, onset, seed, "train", path, payload, spread)
                rig = c.rig()
                if check_feasible(
                    rig.plant, c.reference(), c.faults(), DURATION, disturbance=rig.disturbance
                ).recoverable:
                    out.append(c)
        return out
    if split == "test":
        out = []
        n_pay = len(PAYLOADS["test"])
        for p, path in enumerate(TEST_PATHS):
            for m in range(n_pay):
                s = TEST_SEEDS[(p * n_pay + m) % len(TEST_SEEDS)]
                out.append(
                    Case(robot, plant, None, 1.0, 0.0, s, "test", path, m, TEST_SPREADS[1] + m)
                )
        k = 0
        for p, path in enumerate(TEST_PATHS):
            for j in range(n):
                for fi, f in enumerate(TEST_FACTORS):
                    # Latin-square-like indices: every factor meets every payload, onset and
                    # seed across the joints and paths (none is tied to the factor)
                    out.append(
                        Case(
                            robot,
                            plant,
                            j,
                            f,
                            TEST_ONSETS[(fi + j + 2 * p) % len(TEST_ONSETS)],
                            TEST_SEEDS[(fi + 2 * j + p) % len(TEST_SEEDS)],
                            "test",
                            path,
                            (fi + j + p) % n_pay,
                            TEST_SPREADS[0] + k,
                        )
                    )
                    k += 1
        return out
    raise GainError("split", split, "'train' or 'test'")
