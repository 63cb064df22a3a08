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
from ...sim.loop import check_loop
from ...sim.scenario import Scenario
from ..panda import PANDA_WAYPOINTS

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

#: references a campaign's robot may track
REFERENCE_KINDS = ("paper", "sinusoid", "panda_path")

#: the largest plan a campaign accepts: robots x controllers x faults scenarios (and the
#: largest ``faults.random.count``, checked before anything is drawn); split larger plans
MAX_SCENARIOS = 100_000

#: the fewest control periods a run may have: ``duration / dt >= MIN_STEPS``
MIN_STEPS = 10

#: rough wall time of one simulated control period on one core [µs]:
#: ``STEP_US + STEP_US_PER_DOF * n`` for an n-joint arm. Measured on the bundled
#: campaigns (two_link at 1e-4 s: about 80 µs; the Panda at 1e-3 s: about 130 µs) on a
#: loaded 2-core machine; only good for an order of magnitude (:meth:`Campaign.estimate`).
STEP_US = 60.0
STEP_US_PER_DOF = 10.0

#: rough size of one row (its JSON file, and its line of the table) [bytes]
ROW_BYTES = 1_000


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
class CampaignEstimate:
    """A rough forecast of a campaign's cost (:meth:`Campaign.estimate`).

    Attributes:
        scenarios: runs in the plan.
        steps: simulated control periods, all runs together.
        cpu_seconds: one core's time for all of them [s] (:data:`STEP_US`: rough).
        rows_bytes: the rows on disk and the table in memory [bytes].
        run_bytes: the time series one run holds in memory, in each worker [bytes].
        series_bytes: with ``keep_series``, the series on disk (uncompressed) [bytes].
    """

    scenarios: int
    steps: int
    cpu_seconds: float
    rows_bytes: int
    run_bytes: int
    series_bytes: int

    def wall_seconds(self, workers: int = 1) -> float:
        """The wall time on ``workers`` processes [s], as rough as :attr:`cpu_seconds`."""
        return self.cpu_seconds / max(1, int(workers))

    def describe(self, workers: int = 1) -> str:
        """One line: sizes, time on ``workers`` processes and memory."""
        series = f", series {_size(self.series_bytes)} on disk" if self.series_bytes else ""
        return (
            f"{self.scenarios} scenarios, {self.steps:.3g} control periods: roughly "
            f"{_duration(self.wall_seconds(workers))} on {max(1, int(workers))} process(es) "
            f"(a rough {STEP_US:g} + {STEP_US_PER_DOF:g} n µs per period of an n-joint arm), "
            f"rows {_size(self.rows_bytes)}, {_size(self.run_bytes)} per run in each "
            f"worker{series}"
        )


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000:
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} TB"


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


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

    def __post_init__(self) -> None:
        try:
            self._validate()
        except CampaignError as exc:
            raise CampaignError(f"campaign {self.name!r}: {exc}") from None

    def _validate(self) -> None:
        """Every value and the values together; errors name the key (no prefix)."""
        from .toml import (  # the one place of the value checks (toml imports this module)
            boolean,
            disturbance_table,
            joint_list,
            number,
            numbers,
            pair,
            plant_table,
            reference_table,
            text,
            text_list,
            whole,
        )

        if not self.robots:
            raise CampaignError("[[robots]] is empty; expected at least one robot")
        if not self.controllers:
            raise CampaignError("[[controllers]] is empty; expected at least one")
        for c in self.controllers:
            if c.kind not in CONTROLLER_KINDS:
                raise CampaignError(
                    f"controller {c.name!r} has kind = {c.kind!r}; expected one of "
                    f"{', '.join(CONTROLLER_KINDS)}"
                )
        if len({c.name for c in self.controllers}) != len(self.controllers):
            raise CampaignError("controller names must be unique")
        f = self.faults
        if isinstance(f.kinds, str) or not f.kinds:
            raise CampaignError(
                f"faults.kind = {f.kinds!r}; expected one or a list of {', '.join(FAULT_KINDS)}"
            )
        for kind in f.kinds:
            if kind not in FAULT_KINDS:
                raise CampaignError(
                    f"faults.kind = {kind!r}; expected one of {', '.join(FAULT_KINDS)}"
                )
        for i, r in enumerate(self.robots):
            kind = r.reference.get("kind") if isinstance(r.reference, Mapping) else None
            if kind not in REFERENCE_KINDS:
                raise CampaignError(
                    f"robot {r.source!r} has reference kind = {kind!r}; expected one "
                    f"of {', '.join(REFERENCE_KINDS)}"
                )
            key = f"robots[{i}]"
            text(r.source, f"{key}.source")
            if r.gravity is not None:
                number(r.gravity, f"{key}.gravity")
            text_list(r.locked_joints, f"{key}.locked_joints")
            reference_table(r.reference, f"{key}.reference")
            boolean(r.start_on_reference, f"{key}.start_on_reference")
            plant_table(r.plant, f"{key}.plant")
        for key in ("duration", "dt", "position_band", "speed_band"):
            value = getattr(self, key)
            if not (
                isinstance(value, (int, float))
                and not isinstance(value, bool)
                and math.isfinite(value)
                and value > 0
            ):
                raise CampaignError(f"campaign.{key} = {value!r}; expected a number > 0")
        number(self.min_hold, "campaign.min_hold", minimum=0.0, unit="s")
        whole(self.seed, "campaign.seed")
        if self.disturbance is not None:
            disturbance_table(self.disturbance, "disturbance")
        joint_list(f.joints, "faults.joints")
        numbers(f.factors, "faults.factors")
        numbers(f.onsets, "faults.onsets", finite=False)
        whole(f.random_count, "faults.random.count", maximum=MAX_SCENARIOS)
        pair(f.random_factor, "faults.random.factor")
        pair(f.random_onset, "faults.random.onset")
        boolean(f.healthy, "faults.healthy")
        self._validate_together()
        for c in self.controllers:
            try:
                if c.gains != "for_robot":
                    build_gains(c.kind, c.gains)
                check_options(c.kind, c.options, for_robot=c.gains == "for_robot")
            except FtcPinError as exc:
                raise CampaignError(f"controller {c.name!r}: {exc}") from None

    def _validate_together(self) -> None:
        """The checks between values: time step, onsets, factor ranges, size."""
        T, dt, f = float(self.duration), float(self.dt), self.faults
        periods = T / dt
        n = round(periods)
        if n < MIN_STEPS or not math.isclose(n * dt, T, rel_tol=1e-9, abs_tol=1e-12):
            raise CampaignError(
                f"campaign.dt = {self.dt!r} with campaign.duration = {self.duration!r} "
                f"({periods:.4g} periods); expected a period that divides the duration into a "
                f"whole number of at least {MIN_STEPS} periods"
            )
        span = f"[0, duration = {self.duration!r}) s"
        for k, t in enumerate(f.onsets):
            if not (math.isfinite(t) and 0.0 <= t < T):
                raise CampaignError(f"faults.onsets[{k}] = {t!r}; expected a finite time in {span}")
        j0 = f.joints[0] if f.joints else 0
        valued = [k for k in f.kinds if k != "locked"]
        for k, value in enumerate(f.factors):
            for kind in valued:
                if not _valid_factor(kind, j0, value):
                    raise CampaignError(
                        f"faults.factors[{k}] = {value!r}; expected for a {kind} fault "
                        f"{FAULT_KINDS[kind]}"
                    )
        grid = (f.joints, f.factors, f.onsets)
        if (f.factors or f.onsets) and not all(grid):
            empty = ("joints", "factors", "onsets")[[bool(g) for g in grid].index(False)]
            raise CampaignError(
                f"faults.{empty} is empty, so the grid faults.joints x faults.factors x "
                "faults.onsets has no fault; give all three or none"
            )
        if f.random_count:
            if not f.joints:
                raise CampaignError(
                    f"faults.random.count = {f.random_count}: random faults need faults.joints"
                )
            lo, hi = f.random_onset
            if not (0.0 <= lo and round(hi, 6) < T):
                raise CampaignError(
                    f"faults.random.onset = {[lo, hi]!r}; expected [low, high] within {span}"
                )
            lo, hi = f.random_factor
            for kind in valued:
                if not all(_valid_factor(kind, j0, round(x, 6)) for x in (lo, hi)):
                    raise CampaignError(
                        f"faults.random.factor = {[lo, hi]!r}; expected [low, high] within the "
                        f"range of a {kind} fault: {FAULT_KINDS[kind]}"
                    )
        total, (nr, nc, nf) = self._size()
        if total > MAX_SCENARIOS:
            raise CampaignError(
                f"the plan has {total} scenarios ({nr} robots x {nc} controllers x {nf} faults); "
                f"the limit is MAX_SCENARIOS = {MAX_SCENARIOS}: split it into smaller campaigns"
            )
        if total == 0:
            raise CampaignError(
                "the plan has no scenario; expected faults.joints, factors and onsets, "
                "faults.random.count > 0 or faults.healthy = true"
            )

    def _size(self) -> tuple[int, tuple[int, int, int]]:
        """(scenarios, (robots, controllers, faults)), counted without expanding the plan."""
        f = self.faults
        k = len(f.kinds)
        faults = int(bool(f.healthy)) + k * len(f.joints) * len(f.factors) * len(f.onsets)
        if f.random_count and f.joints:
            faults += k * int(f.random_count)
        nr, nc = len(self.robots), len(self.controllers)
        return nr * nc * faults, (nr, nc, faults)

    def estimate(self, *, keep_series: bool = False) -> CampaignEstimate:
        """A rough forecast of the plan's size, time and memory (loads the robots).

        The time uses :data:`STEP_US` and :data:`STEP_US_PER_DOF`, measured once
        and rough (a loaded machine, a realistic plant or a stiff controller
        change it severalfold); the memory counts about 16 values per joint and
        per period held by one run, and 5 per joint and period for kept series.
        """
        total, (_, nc, nf) = self._size()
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
            try:
                _plant(r, robot, self.dt)
            except FtcPinError as exc:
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
                    ).scenario()
                    check_loop(s.robot, s.controller, s.reference, s.dt, s.duration)
                except FtcPinError as exc:
                    raise CampaignError(
                        f"{where}: controller {c.name!r} on {r.source!r}: {exc}"
                    ) from None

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
    return MinimumJerkPath(PANDA_WAYPOINTS, ref.get("segment", 2.5))


def _valid_factor(kind: str, joint: str | int, value: float) -> bool:
    """Whether :func:`~ftc_pin.faults.make_fault` accepts ``value`` for ``kind``."""
    try:
        make_fault(kind, joint, value, 0.0)
    except FtcPinError:
        return False
    return True
