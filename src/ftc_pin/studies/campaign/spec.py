"""Fault campaigns: many faults, several controllers, one table.

A :class:`Campaign` describes robots, controllers, references, a fault set (a
grid and/or random samples with a seed), a disturbance, a duration and a time
step. It expands into independent :class:`ScenarioSpec` objects: plain,
hashable data, each the recipe of one :class:`~ftc_pin.Scenario`
(:meth:`ScenarioSpec.scenario` builds it with the controller registry and
:func:`~ftc_pin.faults.make_fault`). The TOML form is read by
:func:`ftc_pin.studies.campaign.toml.load_campaign`; the runs are made by
:mod:`ftc_pin.studies.campaign.run`.

The TOML form (see ``examples/campaign_two_link.toml``)::

    [campaign]
    name = "two_link"
    duration = 15.0
    dt = 1e-4
    seed = 0
    min_hold = 1.0                  # recovered = in the bands for good, for >= 1 s

    [[robots]]
    source = "two_link"
    gravity = 9.8
    reference = { kind = "paper" }

    [[controllers]]
    name = "adaptive DSMC"
    kind = "adaptive_dsmc"          # a key of ftc_pin.control.registry.CONTROLLER_KINDS
    gains = "two_link_tuned"        # a preset of the kind's gains class, or a table of values

    [faults]
    kind = "loss_of_effectiveness"  # or a list, e.g. ["loss_of_effectiveness", "bias"]
    joints = ["joint1", "joint2"]
    factors = [0.1, 0.2, 0.5, 1.0]
    onsets = [7.0]
    random = { count = 10, factor = [0.1, 1.0], onset = [5.0, 9.0] }

    [disturbance]
    kind = "sinusoidal_velocity"
    amplitude = 0.2
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from ...control.registry import CONTROLLER_KINDS, build_controller, build_gains, check_options
from ...disturbances import SinusoidalVelocityDisturbance
from ...exceptions import CampaignError, FtcPinError
from ...faults.spec import FAULT_KINDS, make_fault
from ...plant.model import payload_at
from ...plant.presets import PlantPreset, franka_like, from_urdf
from ...references import MinimumJerkPath, Reference, Sinusoid
from ...robot.loading import load_robot
from ...robot.model import Robot
from ...sim.scenario import Scenario
from ..panda import PANDA_WAYPOINTS

__all__ = [
    "Campaign",
    "ControllerSpec",
    "FaultSet",
    "REFERENCE_KINDS",
    "RobotSpec",
    "ScenarioSpec",
]

#: references a campaign's robot may track
REFERENCE_KINDS = ("paper", "sinusoid", "panda_path")


@dataclass(frozen=True)
class RobotSpec:
    """A robot of the campaign and the reference it tracks.

    Attributes:
        source: a name or a URDF path (as :func:`ftc_pin.load_robot`).
        gravity: gravity along -z [m/s^2], or None for 9.81.
        locked_joints: joints to lock at 0.
        reference: ``{"kind": "paper"}``, ``{"kind": "sinusoid", "amplitude": ..,
            "frequency": .., "offset": ..}`` or ``{"kind": "panda_path", "segment": 2.5}``.
        start_on_reference: start at the reference's initial state (else at rest at 0).
        plant: the true plant, ``{}`` for the ideal loop, else a table with
            ``preset`` (``"ideal"``, ``"franka_like"`` or ``"from_urdf"``),
            ``payload`` (``{link, mass, com}``, unmodelled by the controller)
            and ``seed`` (of the sensor noise).
    """

    source: str
    gravity: float | None = None
    locked_joints: tuple[str, ...] = ()
    reference: Mapping[str, Any] = field(default_factory=lambda: {"kind": "paper"})
    start_on_reference: bool = False
    plant: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ControllerSpec:
    """A controller of the campaign.

    Attributes:
        name: the label in the table.
        kind: ``adaptive_dsmc``, ``fixed_dsmc``, ``computed_torque`` or ``sliding_mode``.
        gains: a preset name of the kind's gains class or a mapping of gain values.
        options: keyword options of the controller (``law``, ``boundary_layer``, ...).
    """

    name: str
    kind: str
    gains: str | Mapping[str, Any]
    options: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class FaultSet:
    """The faults to try: a grid (joints x factors x onsets) and/or random samples.

    Attributes:
        kinds: one or more of ``loss_of_effectiveness`` (factor = e), ``stuck``
            (factor = value [N m]), ``bias`` (factor = bias [N m]) and ``locked``
            (factor ignored); the grid and the random draws cover each kind.
        joints: joint names (or indices) for the grid and the random draws.
        factors: factor values of the grid.
        onsets: onset times of the grid [s].
        random_count: number of random faults, drawn with ``seed``.
        random_factor: (low, high) of a uniform factor draw.
        random_onset: (low, high) of a uniform onset draw [s].
        healthy: also run each controller without fault.
    """

    kinds: tuple[str, ...] = ("loss_of_effectiveness",)
    joints: tuple[str | int, ...] = ()
    factors: tuple[float, ...] = ()
    onsets: tuple[float, ...] = ()
    random_count: int = 0
    random_factor: tuple[float, float] = (0.1, 1.0)
    random_onset: tuple[float, float] = (1.0, 1.0)
    healthy: bool = False


@dataclass(frozen=True)
class ScenarioSpec:
    """One run of a campaign: plain data, picklable, with a stable ``id``."""

    robot: RobotSpec
    controller: ControllerSpec
    fault_kind: str | None
    fault_joint: str | int | None
    factor: float | None
    onset: float | None
    duration: float
    dt: float
    disturbance: Mapping[str, Any] | None
    position_band: float
    speed_band: float
    min_hold: float = 1.0
    keep_series: bool = False

    def scenario(self) -> Scenario:
        """The :class:`~ftc_pin.Scenario` this spec describes (robots are cached per process)."""
        r = self.robot
        robot = _robot(r.source, r.gravity, tuple(r.locked_joints))
        c = self.controller
        ctrl = build_controller(c.kind, robot, self.dt, c.gains, c.options)
        ref = _reference(r, robot)
        faults = ()
        if self.fault_kind is not None:
            faults = (make_fault(self.fault_kind, self.fault_joint, self.factor, self.onset),)
        dist = None
        if self.disturbance is not None:
            dist = SinusoidalVelocityDisturbance(float(self.disturbance.get("amplitude", 0.2)))
        q0 = v0 = None
        if r.start_on_reference:
            q0, v0, _ = ref.evaluate(0.0)
        true_arm, preset = _plant(r, robot, self.dt)
        return Scenario(
            robot=robot,
            controller=ctrl,
            reference=ref,
            duration=self.duration,
            dt=self.dt,
            faults=faults,
            disturbance=dist,
            q0=q0,
            v0=v0,
            plant=true_arm,
            actuators=None if preset is None else preset.actuators,
            sensors=None if preset is None else preset.sensors,
            name=f"{c.name} on {r.source}, {self.fault_kind or 'healthy'}",
        )

    @property
    def id(self) -> str:
        """A hash of everything that defines the run (for resuming)."""
        d = asdict(self)
        d.pop("keep_series")
        blob = json.dumps(d, sort_keys=True, default=str)
        return hashlib.sha1(blob.encode()).hexdigest()[:16]

    def params(self) -> dict[str, Any]:
        """The row's parameter columns."""
        return {
            "scenario": self.id,
            "robot": self.robot.source,
            "plant": _plant_label(self.robot),
            "reference": self.robot.reference.get("kind", ""),
            "controller": self.controller.name,
            "fault_kind": self.fault_kind or "none",
            "fault_joint": "" if self.fault_joint is None else str(self.fault_joint),
            "factor": math.nan if self.factor is None else float(self.factor),
            "onset": math.nan if self.onset is None else float(self.onset),
            "duration": self.duration,
            "dt": self.dt,
        }


@dataclass(frozen=True)
class Campaign:
    """A declarative fault campaign (see the module docstring for its TOML form)."""

    name: str
    robots: tuple[RobotSpec, ...]
    controllers: tuple[ControllerSpec, ...]
    faults: FaultSet
    duration: float
    dt: float
    disturbance: Mapping[str, Any] | None = None
    seed: int = 0
    position_band: float = 0.02
    speed_band: float = 0.1
    min_hold: float = 1.0

    def __post_init__(self) -> None:
        where = f"campaign {self.name!r}"
        if not self.robots:
            raise CampaignError(f"{where}: [[robots]] is empty; expected at least one robot")
        if not self.controllers:
            raise CampaignError(f"{where}: [[controllers]] is empty; expected at least one")
        for c in self.controllers:
            if c.kind not in CONTROLLER_KINDS:
                raise CampaignError(
                    f"{where}: controller {c.name!r} has kind = {c.kind!r}; expected one of "
                    f"{', '.join(CONTROLLER_KINDS)}"
                )
        if len({c.name for c in self.controllers}) != len(self.controllers):
            raise CampaignError(f"{where}: controller names must be unique")
        for kind in self.faults.kinds:
            if kind not in FAULT_KINDS:
                raise CampaignError(
                    f"{where}: faults.kind = {kind!r}; expected one of {', '.join(FAULT_KINDS)}"
                )
        for r in self.robots:
            kind = r.reference.get("kind")
            if kind not in REFERENCE_KINDS:
                raise CampaignError(
                    f"{where}: robot {r.source!r} has reference kind = {kind!r}; expected one "
                    f"of {', '.join(REFERENCE_KINDS)}"
                )
        for key in ("duration", "dt", "position_band", "speed_band"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise CampaignError(f"{where}: campaign.{key} = {value!r}; expected a number > 0")
        if not (isinstance(self.min_hold, (int, float)) and self.min_hold >= 0):
            raise CampaignError(f"{where}: campaign.min_hold = {self.min_hold!r}; expected >= 0")
        for c in self.controllers:
            try:
                if c.gains != "for_robot":
                    build_gains(c.kind, c.gains)
                check_options(c.kind, c.options, for_robot=c.gains == "for_robot")
            except FtcPinError as exc:
                raise CampaignError(f"{where}: controller {c.name!r}: {exc}") from None

    def check(self) -> None:
        """Validate the whole plan before any run: every robot loads, every fault joint exists,
        every controller builds on every robot.

        Raises:
            CampaignError: naming the robot, controller or fault at fault.
        """
        where = f"campaign {self.name!r}"
        f = self.faults
        for r in self.robots:
            try:
                robot = _robot(r.source, r.gravity, tuple(r.locked_joints))
            except FtcPinError as exc:
                raise CampaignError(f"{where}: robot {r.source!r}: {exc}") from None
            for j in f.joints:
                try:
                    robot.joint_index(j)
                except FtcPinError as exc:
                    raise CampaignError(f"{where}: faults.joints: {exc}") from None
            try:
                ref = _reference(r, robot)
            except FtcPinError as exc:
                raise CampaignError(f"{where}: robot {r.source!r} reference: {exc}") from None
            try:
                _plant(r, robot, self.dt)
            except (FtcPinError, KeyError, TypeError, ValueError) as exc:
                raise CampaignError(f"{where}: robot {r.source!r} plant: {exc}") from None
            if ref.n != robot.nv:
                raise CampaignError(
                    f"{where}: robot {r.source!r} has {robot.nv} joints; its reference has {ref.n}"
                )
            for c in self.controllers:
                try:
                    build_controller(c.kind, robot, self.dt, c.gains, c.options)
                except FtcPinError as exc:
                    raise CampaignError(
                        f"{where}: controller {c.name!r} on {r.source!r}: {exc}"
                    ) from None
        for kind in f.kinds:
            for value in f.factors or ((None,) if kind == "locked" else ()):
                try:
                    make_fault(kind, f.joints[0] if f.joints else 0, value, 0.0)
                except FtcPinError as exc:
                    raise CampaignError(f"{where}: faults.factors: {exc}") from None

    # ------------------------------------------------------------- expansion
    def fault_list(self) -> list[tuple[str | None, str | int | None, float | None, float | None]]:
        """(kind, joint, factor, onset) of every fault: healthy, grid, then random draws."""
        f = self.faults
        out: list[tuple[str | None, str | int | None, float | None, float | None]] = []
        if f.healthy:
            out.append((None, None, None, None))
        for kind in f.kinds:
            for j in f.joints:
                for factor in f.factors:
                    for onset in f.onsets:
                        out.append((kind, j, float(factor), float(onset)))
        if f.random_count:
            if not f.joints:
                raise CampaignError(f"campaign {self.name!r}: random faults need faults.joints")
            rng = np.random.default_rng(self.seed)
            for kind in f.kinds:
                for _ in range(f.random_count):
                    j = f.joints[int(rng.integers(len(f.joints)))]
                    out.append(
                        (
                            kind,
                            j,
                            float(np.round(rng.uniform(*f.random_factor), 6)),
                            float(np.round(rng.uniform(*f.random_onset), 6)),
                        )
                    )
        return out

    def scenarios(self, *, keep_series: bool = False) -> list[ScenarioSpec]:
        """Every (robot, controller, fault) combination, in a stable order."""
        out = []
        for r in self.robots:
            for c in self.controllers:
                for kind, joint, factor, onset in self.fault_list():
                    out.append(
                        ScenarioSpec(
                            robot=r,
                            controller=c,
                            fault_kind=kind,
                            fault_joint=joint,
                            factor=factor,
                            onset=onset,
                            duration=self.duration,
                            dt=self.dt,
                            disturbance=self.disturbance,
                            position_band=self.position_band,
                            speed_band=self.speed_band,
                            min_hold=self.min_hold,
                            keep_series=keep_series,
                        )
                    )
        return out


@lru_cache(maxsize=8)
def _robot(source: str, gravity: float | None, locked: tuple[str, ...]) -> Robot:
    return load_robot(source, locked_joints=locked, gravity=gravity)


PLANT_PRESETS = ("ideal", "franka_like", "from_urdf")


def _plant_label(spec: RobotSpec) -> str:
    p = dict(spec.plant)
    label = str(p.get("preset", "ideal"))
    if "payload" in p:
        pl = dict(p["payload"])
        label += f" + {pl.get('mass')} kg payload"
    return label


def _plant(spec: RobotSpec, robot: Robot, dt: float) -> tuple[Robot | None, PlantPreset | None]:
    """The true arm (None: the model) and the actuator/sensor preset (None: ideal)."""
    p = dict(spec.plant)
    if not p:
        return None, None
    unknown = sorted(set(p) - {"preset", "payload", "seed"})
    if unknown:
        raise CampaignError(f"robot {spec.source!r}: unknown plant key {unknown[0]!r}")
    name = p.get("preset", "ideal")
    seed = int(p.get("seed", 0))
    if name == "ideal":
        preset = None
    elif name == "franka_like":
        preset = franka_like(seed)
    elif name == "from_urdf":
        preset = from_urdf(robot, dt, seed=seed)
    else:
        raise CampaignError(
            f"robot {spec.source!r}: plant.preset = {name!r}; expected one of "
            f"{', '.join(PLANT_PRESETS)}"
        )
    if preset is not None and abs(preset.dt - dt) > 1e-12 * dt:
        raise CampaignError(f"robot {spec.source!r}: preset {name} runs at {preset.dt} s, not {dt}")
    true_arm = None
    if "payload" in p:
        pl = dict(p["payload"])
        true_arm = payload_at(
            robot, str(pl["link"]), float(pl["mass"]), com=tuple(pl.get("com", (0.0, 0.0, 0.0)))
        )
    return true_arm, preset


def _reference(spec: RobotSpec, robot: Robot) -> Reference:
    ref = dict(spec.reference)
    kind = ref.pop("kind")
    if kind == "paper":
        return Sinusoid.paper()
    if kind == "sinusoid":
        return Sinusoid(n=robot.nv, **ref)
    return MinimumJerkPath(PANDA_WAYPOINTS, float(ref.get("segment", 2.5)))
