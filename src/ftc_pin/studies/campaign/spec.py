"""Fault campaigns: many faults, several controllers, one table.

A :class:`Campaign` describes robots, controllers, references, a fault set (a
grid and/or random samples with a seed), a disturbance, a duration and a time
step. It expands into independent :class:`ScenarioSpec` objects: plain,
picklable data with a stable ``id``, each the recipe of one :class:`~ftc_pin.Scenario`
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
    min_hold = 1.0                  # recovered = back in the bands >= 1 s before the motion ends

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
from typing import Any

import numpy as np

from ...control.registry import build_controller
from ...exceptions import CampaignError, FtcPinError
from ...faults.actuator import ActuatorFault
from ...faults.spec import make_fault
from ...references import Reference
from ...robot.model import Robot
from ...sim.loop import check_loop
from ...sim.scenario import Scenario
from ..controllers import ControllerSpec
from ..rigs import Rig
from ..rows import Judging, Window, window_of
from .build import plant_label as _plant_label
from .build import reference as _reference
from .build import rig as _rig
from .build import robot as _robot
from .estimate import ROW_BYTES, STEP_US, STEP_US_PER_DOF, CampaignEstimate
from .validate import (
    HEALTHY_FROM,
    MIN_STEPS,
    check_speed,
    check_together,
    check_values,
    check_window,
    plan_size,
)
from .values import MAX_SCENARIOS, REFERENCE_KINDS, multisine_table

__all__ = [
    "MAX_SCENARIOS",
    "MIN_STEPS",
    "REFERENCE_KINDS",
    "Campaign",
    "CampaignEstimate",
    "ControllerSpec",
    "FaultSet",
    "RobotSpec",
    "ScenarioSpec",
]


@dataclass(frozen=True)
class RobotSpec:
    """A robot of the campaign and the reference it tracks.

    Attributes:
        source: a name or a URDF path (as :func:`ftc_pin.load_robot`).
        gravity: gravity along -z [m/s^2], or None for 9.81.
        locked_joints: joints to lock at 0.
        reference: ``{"kind": "paper"}``, ``{"kind": "sinusoid", "amplitude": ..,
            "frequency": .., "offset": ..}``, ``{"kind": "panda_path", "segment": 2.5}``
            or the benchmark's ``{"kind": "multisine", "path": 7, "home": [..]}``
            (:func:`~ftc_pin.studies.paths.multisine`; a whole ``path`` and numeric
            ``home`` are stored as an int and floats, so that equal paths have equal ids).
        start_on_reference: start at the reference's initial state (else at rest at 0).
        plant: the true plant, ``{}`` for the ideal loop, else a table with
            ``preset`` (one of :data:`~ftc_pin.studies.rigs.RIG_PRESETS`: ``"ideal"``,
            ``"franka_like"``, ``"from_urdf"``, or the benchmark's robot-faithful
            ``"faithful"`` and ``"faithful_limited"``, built by the one plant
            builder :func:`~ftc_pin.studies.rigs.build_rig`),
            ``payload`` (``{link, mass, com}``, unmodelled by the controller),
            ``spread`` (the seed of the true link parameters' spread, as the
            benchmark's), ``friction`` (``"panda"``: the identified Panda
            friction that no model has; ``"none"``; by default ``"panda"`` on
            the faithful presets of the Panda, else ``"none"``) and ``seed`` (of
            the sensor noise; refused with the ideal preset, which has none).
            ``preset = "ideal"`` is dropped, so it and ``{}`` are the same plant
            and the same scenario ids.
        engine: ``"pinocchio"`` or ``"mujoco"`` (``pip install 'ftc_pin[mujoco]'``).
    """

    source: str
    gravity: float | None = None
    locked_joints: tuple[str, ...] = ()
    reference: Mapping[str, Any] = field(default_factory=lambda: {"kind": "paper"})
    start_on_reference: bool = False
    plant: Mapping[str, Any] = field(default_factory=dict)
    engine: str = "pinocchio"

    def __post_init__(self) -> None:
        # ``preset = "ideal"`` is the default: the same plant, hence the same scenario id
        if isinstance(self.plant, Mapping) and self.plant.get("preset") == "ideal":
            object.__setattr__(
                self, "plant", {k: v for k, v in self.plant.items() if k != "preset"}
            )
        ref = self.reference
        if isinstance(ref, Mapping) and ref.get("kind") == "multisine":
            object.__setattr__(self, "reference", multisine_table(ref))


@dataclass(frozen=True)
class FaultSet:
    """The faults to try: a grid (joints x factors x onsets) and/or random samples.

    Attributes:
        kinds: one or more of ``loss_of_effectiveness`` (factor = e), ``stuck``
            (factor = value [N m]), ``bias`` (factor = bias [N m]) and ``locked``
            (no factor: its grid is joints x onsets, its draws a joint and an
            onset, its rows have factor NaN); the grid and the draws cover each kind.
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
    """One run of a campaign, or of the benchmark (its ``Case.spec``): plain data,
    picklable, with a stable ``id``.

    ``keep_series`` (store the run's time series) and ``label`` (the run's name in
    its messages; default: controller, robot and fault kind) do not change the
    run, so neither is part of its ``id``.
    """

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
    healthy_from: float = HEALTHY_FROM
    keep_series: bool = False
    label: str = ""

    def parts(self) -> tuple[Robot, Rig, Reference, tuple[ActuatorFault, ...]]:
        """What the run is made of but the controller: the model, the plant, the
        reference and the faults (robots and true arms are cached per process)."""
        r = self.robot
        robot = _robot(r.source, r.gravity, tuple(r.locked_joints))
        rig = _rig(r, robot, self.dt, self.disturbance)
        ref = _reference(r, robot)
        faults: tuple[ActuatorFault, ...] = ()
        if self.fault_kind is not None:
            faults = (make_fault(self.fault_kind, self.fault_joint, self.factor, self.onset),)
        return robot, rig, ref, faults

    def scenario(
        self, parts: tuple[Robot, Rig, Reference, tuple[ActuatorFault, ...]] | None = None
    ) -> Scenario:
        """The :class:`~ftc_pin.Scenario` this spec describes, from its :meth:`parts`
        (built here unless given) and its controller."""
        r = self.robot
        robot, rig, ref, faults = parts or self.parts()
        c = self.controller
        ctrl = c.build(robot, self.dt, latency=rig.latency, drive=rig.actuators)
        q0 = v0 = None
        if r.start_on_reference:
            q0, v0, _ = ref.evaluate(0.0)
        return Scenario(
            robot=robot,
            controller=ctrl,
            reference=ref,
            duration=self.duration,
            dt=self.dt,
            faults=faults,
            disturbance=rig.disturbance,
            q0=q0,
            v0=v0,
            plant=None if rig.plant is robot else rig.plant,
            actuators=rig.actuators,
            sensors=rig.sensors,
            engine=r.engine,
            safety=rig.safety,
            robot_gravity=rig.robot_gravity,
            name=self.label or f"{c.name} on {r.source}, {self.fault_kind or 'healthy'}",
        )

    def judging(self) -> tuple[Judging, Window]:
        """The rules and the window this run is judged by (:mod:`ftc_pin.studies.rows`)."""
        r = self.robot
        ref = _reference(r, _robot(r.source, r.gravity, tuple(r.locked_joints)))
        return (
            Judging(self.position_band, self.speed_band, self.min_hold),
            window_of(ref, self.duration, self.healthy_from),
        )

    @property
    def id(self) -> str:
        """A hash of everything that defines the run (for resuming)."""
        d = asdict(self)
        d.pop("keep_series")
        d.pop("label")
        blob = json.dumps(d, sort_keys=True, default=str)
        return hashlib.sha1(blob.encode()).hexdigest()[:16]

    def cost(self) -> float:
        """A rough estimate of the run's time [s] (:data:`STEP_US`), to start long runs first.

        A plant other than the ideal one (stages, a payload) counts twice.
        """
        r = self.robot
        n = _robot(r.source, r.gravity, tuple(r.locked_joints)).nv
        periods = round(self.duration / self.dt)
        return periods * (STEP_US + STEP_US_PER_DOF * n) * 1e-6 * (2.0 if r.plant else 1.0)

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
    """A declarative fault campaign (see the module docstring for its TOML form).

    Every value is checked at construction (its type, range and finiteness, with
    the checks of :mod:`ftc_pin.studies.campaign.toml`), and so are the values
    together: each onset in [0, duration), ``dt`` dividing ``duration`` into at
    least :data:`MIN_STEPS` periods, the fault factors in the range of each kind,
    at most :data:`MAX_SCENARIOS` scenarios. :meth:`check` then loads the robots
    and builds every controller and a scenario on each.
    """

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
    healthy_from: float = HEALTHY_FROM

    def __post_init__(self) -> None:
        try:
            check_values(self)
            check_together(self)
        except CampaignError as exc:
            raise CampaignError(f"campaign {self.name!r}: {exc}") from None

    def estimate(self, *, keep_series: bool = False) -> CampaignEstimate:
        """A rough forecast of the plan's size, time and memory (loads the robots).

        The time uses :data:`STEP_US` and :data:`STEP_US_PER_DOF`, measured once
        and rough (a loaded machine, a realistic plant or a stiff controller
        change it severalfold); the memory counts about 16 values per joint and
        per period held by one run, and 5 per joint and period for kept series.
        """
        total, (_, nc, nf) = plan_size(self)
        periods = round(self.duration / self.dt)
        steps = cpu = run = series = 0
        for r in self.robots:
            n = _robot(r.source, r.gravity, tuple(r.locked_joints)).nv
            runs = nc * nf
            steps += runs * periods
            cpu += runs * periods * (STEP_US + STEP_US_PER_DOF * n) * 1e-6
            run = max(run, (periods + 1) * (1 + 16 * n) * 8)
            if keep_series:
                series += runs * (periods + 1) * (1 + 5 * n) * 8
        return CampaignEstimate(total, steps, cpu, total * ROW_BYTES, run, series)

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
            if r.engine == "mujoco":
                try:
                    import mujoco  # noqa: F401
                except ImportError:
                    raise CampaignError(
                        f'{where}: robot {r.source!r} has engine = "mujoco", which is not '
                        "installed; pip install 'ftc_pin[mujoco]'"
                    ) from None
            try:
                rig = _rig(r, robot, self.dt, self.disturbance)
            except CampaignError as exc:  # it names the robot and the key
                raise CampaignError(f"{where}: {exc}") from None
            except FtcPinError as exc:
                raise CampaignError(f"{where}: robot {r.source!r} plant: {exc}") from None
            if ref.n != robot.nv:
                raise CampaignError(
                    f"{where}: robot {r.source!r} has {robot.nv} joints; its reference has {ref.n}"
                )
            check_window(self, where, r, ref)
            check_speed(self, where, r, ref, robot, rig)
            for c in self.controllers:
                try:
                    build_controller(c.kind, robot, self.dt, c.gains, c.options)
                except FtcPinError as exc:
                    raise CampaignError(
                        f"{where}: controller {c.name!r} on {r.source!r}: {exc}"
                    ) from None
        self._check_unique()
        # one whole scenario per robot and controller, as a run builds it, and the loop's
        # own check of its inputs (the controller's period, the reference's size)
        kind, joint, factor, onset = self.fault_list()[0]
        for r in self.robots:
            for c in self.controllers:
                try:
                    s = ScenarioSpec(
                        r,
                        c,
                        kind,
                        joint,
                        factor,
                        onset,
                        self.duration,
                        self.dt,
                        self.disturbance,
                        self.position_band,
                        self.speed_band,
                        self.min_hold,
                        self.healthy_from,
                    ).scenario()
                    check_loop(s.robot, s.controller, s.reference, s.dt, s.duration)
                except FtcPinError as exc:
                    raise CampaignError(
                        f"{where}: controller {c.name!r} on {r.source!r}: {exc}"
                    ) from None

    def _check_unique(self) -> None:
        """Refuse a plan that describes one scenario twice (two equal robots, equal draws)."""
        seen: dict[str, ScenarioSpec] = {}
        for s in self.scenarios():
            first = seen.setdefault(s.id, s)
            if first is not s:
                fault = "healthy"
                if s.fault_kind is not None:
                    fault = f"{s.fault_kind} on {s.fault_joint!r}, factor {s.factor!r}"
                    fault += f", onset {s.onset!r}"
                r = [i for i, x in enumerate(self.robots) if x == s.robot]
                robots = f"robots{r}" if len(r) > 1 else f"robot {s.robot.source!r}"
                raise CampaignError(
                    f"campaign {self.name!r}: scenario {s.id} ({robots}, controller "
                    f"{s.controller.name!r}, {fault}) is described twice; remove the duplicate "
                    'from [[robots]] (an omitted plant, plant = {} and preset = "ideal" are '
                    "the same plant), the grid or the random draws"
                )

    # ------------------------------------------------------------- expansion
    def fault_list(self) -> list[tuple[str | None, str | int | None, float | None, float | None]]:
        """(kind, joint, factor, onset) of every fault: healthy, grid, then random draws."""
        f = self.faults
        out: list[tuple[str | None, str | int | None, float | None, float | None]] = []
        if f.healthy:
            out.append((None, None, None, None))
        for kind in f.kinds:
            # a locked joint has no factor: one fault per joint and onset, factor None
            factors = (None,) if kind == "locked" else tuple(float(x) for x in f.factors)
            for j in f.joints:
                for factor in factors:
                    for onset in f.onsets:
                        out.append((kind, j, factor, float(onset)))
        if f.random_count:
            rng = np.random.default_rng(self.seed)
            for kind in f.kinds:
                for _ in range(f.random_count):
                    j = f.joints[int(rng.integers(len(f.joints)))]
                    factor = float(np.round(rng.uniform(*f.random_factor), 6))  # drawn anyway
                    onset = float(np.round(rng.uniform(*f.random_onset), 6))
                    out.append((kind, j, None if kind == "locked" else factor, onset))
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
                            healthy_from=self.healthy_from,
                            keep_series=keep_series,
                        )
                    )
        return out
