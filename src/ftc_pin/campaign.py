"""Fault campaigns: many faults, several controllers, one table.

A :class:`Campaign` describes robots, controllers, references, a fault set (a
grid and/or random samples with a seed), a disturbance, a duration and a time
step. It expands into independent :class:`ScenarioSpec` objects, each run by
:func:`run_scenario` into one row. :func:`run_campaign` runs them on a local
process pool or on a Dask cluster. Each row is written atomically as soon as
it is computed, so an interrupted campaign resumes where it stopped. A
scenario that fails or diverges becomes a row marked as such and never stops
the others.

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
    kind = "adaptive_dsmc"          # adaptive_dsmc, fixed_dsmc, computed_torque, sliding_mode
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
import os
import sys
import time
from collections.abc import Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from .exceptions import DivergenceError, FtcPinError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "Campaign",
    "CampaignError",
    "CampaignResult",
    "ControllerSpec",
    "FaultSet",
    "RobotSpec",
    "ScenarioSpec",
    "run_campaign",
    "run_scenario",
]

CONTROLLER_KINDS = ("adaptive_dsmc", "fixed_dsmc", "computed_torque", "sliding_mode")
FAULT_KINDS = ("loss_of_effectiveness", "stuck", "bias", "locked")
REFERENCE_KINDS = ("paper", "sinusoid", "panda_path")


class CampaignError(FtcPinError, ValueError):
    """A campaign description is malformed; the message names the file and the key."""


# ------------------------------------------------------------------ description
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
    """

    source: str
    gravity: float | None = None
    locked_joints: tuple[str, ...] = ()
    reference: Mapping[str, Any] = field(default_factory=lambda: {"kind": "paper"})
    start_on_reference: bool = False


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
        if not (self.duration > 0 and self.dt > 0):
            raise CampaignError(f"{where}: duration and dt must be > 0")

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

    # ------------------------------------------------------------------ TOML
    @classmethod
    def from_toml(cls, path: str | Path) -> Campaign:
        """Read a campaign file; unknown keys and bad values name the key and the file."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise CampaignError(f"{path}: cannot read the campaign file ({exc.strerror})") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise CampaignError(f"{path}: not valid TOML: {exc}") from None
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<dict>") -> Campaign:
        """Build a campaign from the TOML structure (a dict)."""

        def check(table: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
            if not isinstance(table, Mapping):
                raise CampaignError(f"{source}: {where} must be a table, got {table!r}")
            unknown = sorted(set(table) - set(allowed))
            if unknown:
                raise CampaignError(
                    f"{source}: unknown key {where + '.' if where else ''}{unknown[0]!r}; "
                    f"expected one of {', '.join(sorted(allowed))}"
                )

        def need(table: Mapping[str, Any], key: str, where: str) -> Any:
            if key not in table:
                raise CampaignError(f"{source}: missing key {where}.{key}")
            return table[key]

        check(data, ("campaign", "robots", "controllers", "faults", "disturbance"), "")
        head = data.get("campaign", {})
        check(
            head,
            ("name", "duration", "dt", "seed", "position_band", "speed_band", "min_hold"),
            "campaign",
        )
        robots = []
        for i, r in enumerate(need(data, "robots", "")):
            where = f"robots[{i}]"
            check(
                r, ("source", "gravity", "locked_joints", "reference", "start_on_reference"), where
            )
            ref = dict(r.get("reference", {"kind": "paper"}))
            robots.append(
                RobotSpec(
                    source=str(need(r, "source", where)),
                    gravity=r.get("gravity"),
                    locked_joints=tuple(r.get("locked_joints", ())),
                    reference=ref,
                    start_on_reference=bool(r.get("start_on_reference", False)),
                )
            )
        controllers = []
        for i, c in enumerate(need(data, "controllers", "")):
            where = f"controllers[{i}]"
            check(c, ("name", "kind", "gains", "options"), where)
            controllers.append(
                ControllerSpec(
                    name=str(need(c, "name", where)),
                    kind=str(need(c, "kind", where)),
                    gains=c.get("gains", "default"),
                    options=dict(c.get("options", {})),
                )
            )
        fd = data.get("faults", {})
        check(fd, ("kind", "joints", "factors", "onsets", "random", "healthy"), "faults")
        rnd = fd.get("random", {})
        check(rnd, ("count", "factor", "onset"), "faults.random")
        kinds = fd.get("kind", "loss_of_effectiveness")
        faults = FaultSet(
            kinds=(kinds,) if isinstance(kinds, str) else tuple(str(k) for k in kinds),
            joints=tuple(fd.get("joints", ())),
            factors=tuple(float(x) for x in fd.get("factors", ())),
            onsets=tuple(float(x) for x in fd.get("onsets", ())),
            random_count=int(rnd.get("count", 0)),
            random_factor=tuple(rnd.get("factor", (0.1, 1.0))),  # type: ignore[arg-type]
            random_onset=tuple(rnd.get("onset", (1.0, 1.0))),  # type: ignore[arg-type]
            healthy=bool(fd.get("healthy", False)),
        )
        dist = data.get("disturbance")
        if dist is not None:
            check(dist, ("kind", "amplitude"), "disturbance")
            if dist.get("kind", "sinusoidal_velocity") != "sinusoidal_velocity":
                raise CampaignError(
                    f"{source}: disturbance.kind = {dist.get('kind')!r}; expected "
                    "'sinusoidal_velocity'"
                )
        try:
            return cls(
                name=str(head.get("name", Path(source).stem)),
                robots=tuple(robots),
                controllers=tuple(controllers),
                faults=faults,
                duration=float(need(head, "duration", "campaign")),
                dt=float(need(head, "dt", "campaign")),
                disturbance=dict(dist) if dist is not None else None,
                seed=int(head.get("seed", 0)),
                position_band=float(head.get("position_band", 0.02)),
                speed_band=float(head.get("speed_band", 0.1)),
                min_hold=float(head.get("min_hold", 1.0)),
            )
        except CampaignError as exc:
            raise CampaignError(f"{source}: {exc}") from None


# ------------------------------------------------------------------ one scenario
@lru_cache(maxsize=8)
def _robot(source: str, gravity: float | None, locked: tuple[str, ...]):
    from .robot import load_robot

    return load_robot(source, locked_joints=locked, gravity=gravity)


def _gains(spec: ControllerSpec):
    from .baselines import CTCGains, SMCGains
    from .gains import DSMCGains

    cls = {
        "adaptive_dsmc": DSMCGains,
        "fixed_dsmc": DSMCGains,
        "computed_torque": CTCGains,
        "sliding_mode": SMCGains,
    }[spec.kind]
    if isinstance(spec.gains, str):
        preset = getattr(cls, spec.gains, None)
        if preset is None or not callable(preset) or spec.gains.startswith("_"):
            raise CampaignError(
                f"controller {spec.name!r}: {cls.__name__} has no preset {spec.gains!r}"
            )
        return preset()
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in spec.gains.items()}
    return cls(**values)


def _controller(spec: ControllerSpec, robot, dt: float):
    from .baselines import ComputedTorquePD, FixedDSMC, SlidingModeControl
    from .controller import AdaptiveDSMC

    cls = {
        "adaptive_dsmc": AdaptiveDSMC,
        "fixed_dsmc": FixedDSMC,
        "computed_torque": ComputedTorquePD,
        "sliding_mode": SlidingModeControl,
    }[spec.kind]
    return cls(robot, _gains(spec), dt, **dict(spec.options))


def _reference(spec: RobotSpec, robot):
    from .references import MinimumJerkPath, Sinusoid
    from .scenarios import PANDA_WAYPOINTS

    ref = dict(spec.reference)
    kind = ref.pop("kind")
    if kind == "paper":
        return Sinusoid.paper()
    if kind == "sinusoid":
        return Sinusoid(n=robot.nv, **ref)
    return MinimumJerkPath(PANDA_WAYPOINTS, float(ref.get("segment", 2.5)))


def _fault(spec: ScenarioSpec):
    from .faults import BiasActuator, LockedJoint, LossOfEffectiveness, Step, StuckActuator

    if spec.fault_kind is None:
        return ()
    sched = Step(spec.onset)
    j = spec.fault_joint
    if spec.fault_kind == "loss_of_effectiveness":
        return (LossOfEffectiveness(j, schedule=sched, factor=spec.factor),)
    if spec.fault_kind == "stuck":
        return (StuckActuator(j, schedule=sched, value=spec.factor),)
    if spec.fault_kind == "bias":
        return (BiasActuator(j, schedule=sched, bias=spec.factor),)
    return (LockedJoint(j, schedule=sched),)


def run_scenario(spec: ScenarioSpec, series_dir: str | None = None) -> dict[str, Any]:
    """Run one scenario and return its row; failures become rows, never exceptions."""
    from .disturbances import SinusoidalVelocityDisturbance
    from .metrics import settling_time
    from .simulate import simulate

    row = spec.params()
    t0 = time.perf_counter()
    metrics = {
        "status": "ok",
        "error": "",
        "recovered": False,
        "fault_tolerance_time": math.nan,
        "rms_before": math.nan,
        "max_before": math.nan,
        "rms_after": math.nan,
        "max_after": math.nan,
        "peak_torque": math.nan,
        "saturation_time": math.nan,
        "chattering": math.nan,
        "energy": math.nan,
    }
    try:
        robot = _robot(spec.robot.source, spec.robot.gravity, tuple(spec.robot.locked_joints))
        ctrl = _controller(spec.controller, robot, spec.dt)
        ref = _reference(spec.robot, robot)
        dist = None
        if spec.disturbance is not None:
            dist = SinusoidalVelocityDisturbance(float(spec.disturbance.get("amplitude", 0.2)))
        q0 = v0 = None
        if spec.robot.start_on_reference:
            q0, v0, _ = ref.evaluate(0.0)
        res = simulate(
            robot,
            ctrl,
            ref,
            duration=spec.duration,
            dt=spec.dt,
            faults=_fault(spec),
            disturbance=dist,
            q0=q0,
            v0=v0,
            progress=False,
        )
        onset = spec.onset if spec.onset is not None else 0.0
        end = float(res.t[-1])
        ft = [
            settling_time(
                res,
                j,
                start=onset,
                position_band=spec.position_band,
                speed_band=spec.speed_band,
                min_hold=spec.min_hold,
            )
            for j in range(robot.nv)
        ]
        worst = max(ft)
        before = (max(0.0, onset - 5.0), onset) if onset > 0 else (0.0, 0.0)
        lim = robot.effort_limit
        saturated = np.any(np.abs(res.tau_cmd) >= lim * (1 - 1e-9), axis=1)
        metrics.update(
            recovered=bool(math.isfinite(worst)),
            fault_tolerance_time=float(worst),
            rms_before=float(res.rms_error(*before).max()),
            max_before=float(res.max_error(*before).max()),
            rms_after=float(res.rms_error(onset, end).max()),
            max_after=float(res.max_error(onset, end).max()),
            peak_torque=float(np.abs(res.tau_cmd).max()),
            saturation_time=float(saturated.sum() * spec.dt),
            chattering=float(res.chattering_index(onset, end).max()),
            energy=float(res.control_energy().sum()),
        )
        if spec.keep_series and series_dir is not None:
            _write_atomic_npz(
                Path(series_dir) / f"{spec.id}.npz",
                t=res.t,
                q=res.q,
                v=res.v,
                q_ref=res.q_ref,
                tau_cmd=res.tau_cmd,
                tau_applied=res.tau_applied,
            )
    except DivergenceError as exc:
        metrics.update(status="diverged", error=str(exc))
    except Exception as exc:  # a failed scenario is a row, not a crash
        metrics.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    row.update(metrics)
    row["wall_time"] = time.perf_counter() - t0
    return row


def _write_atomic_npz(path: Path, **arrays: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)


def _write_atomic_json(path: Path, obj: Mapping[str, Any]) -> None:
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, default=float))
    os.replace(tmp, path)


# ------------------------------------------------------------------ a campaign
@dataclass
class CampaignResult:
    """What :func:`run_campaign` did: the table and where it is."""

    table: Any  # pandas.DataFrame
    out_dir: Path
    computed: list[str]
    reused: list[str]
    wall_time: float

    def summary(self):
        """Per controller: recovery rate, median fault-tolerance time, median post-fault RMS."""
        return summarize(self.table)


def _rows_dir(out: Path) -> Path:
    return out / "rows"


def load_rows(out_dir: str | Path):
    """The table of every row written so far in ``out_dir`` (a pandas DataFrame)."""
    import pandas as pd

    rows = []
    for p in sorted(_rows_dir(Path(out_dir)).glob("*.json")):
        rows.append(json.loads(p.read_text()))
    df = pd.DataFrame(rows)
    if len(df):
        df = df.sort_values(
            ["robot", "controller", "fault_joint", "factor", "onset", "scenario"]
        ).reset_index(drop=True)
    return df


def write_table(out_dir: str | Path):
    """Write ``results.csv`` and ``results.parquet`` from the rows; return the DataFrame."""
    out = Path(out_dir)
    df = load_rows(out)
    tmp = out / "results.csv.tmp"
    df.to_csv(tmp, index=False)
    os.replace(tmp, out / "results.csv")
    tmp = out / "results.parquet.tmp"
    df.to_parquet(tmp, index=False)
    os.replace(tmp, out / "results.parquet")
    return df


def run_campaign(
    campaign: Campaign,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    keep_series: bool = False,
    progress: bool | None = None,
) -> CampaignResult:
    """Run every scenario not yet in ``out_dir`` and write the table.

    Args:
        campaign: the description.
        out_dir: ``rows/`` (one JSON file per scenario, written atomically),
            ``results.csv``, ``results.parquet`` and, on request, ``series/``.
        workers: local processes (default: all cores); ignored with ``scheduler``.
        scheduler: a Dask scheduler address (``tcp://host:8786``): the scenarios
            go to that cluster through ``dask.distributed``.
        keep_series: also keep each run's time series (``series/<id>.npz``).
        progress: progress bar (None: only on a terminal).
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    _rows_dir(out).mkdir(parents=True, exist_ok=True)
    (out / "campaign.json").write_text(json.dumps(asdict(campaign), indent=1, default=str))
    specs = campaign.scenarios(keep_series=keep_series)
    ids = [s.id for s in specs]
    if len(set(ids)) != len(ids):
        raise CampaignError(f"campaign {campaign.name!r} has duplicate scenarios")
    done = {p.stem for p in _rows_dir(out).glob("*.json")}
    todo = [s for s in specs if s.id not in done]
    reused = [s.id for s in specs if s.id in done]
    series = str(out / "series") if keep_series else None
    computed: list[str] = []
    bar = tqdm(
        total=len(todo),
        desc=f"campaign {campaign.name}",
        unit="run",
        disable=None if progress is None else not progress,
    )

    def store(row: Mapping[str, Any]) -> None:
        _write_atomic_json(_rows_dir(out) / f"{row['scenario']}.json", row)
        computed.append(str(row["scenario"]))
        bar.update(1)

    try:
        if todo and scheduler is not None:
            from dask.distributed import Client
            from dask.distributed import as_completed as dask_as_completed

            with Client(scheduler) as client:
                futures = [
                    client.submit(run_scenario, s, series, key=f"ftc-pin-{s.id}", pure=False)
                    for s in todo
                ]
                for fut in dask_as_completed(futures):
                    store(fut.result())
        elif todo:
            n = workers or os.cpu_count() or 1
            with ProcessPoolExecutor(n, mp_context=get_context("spawn")) as pool:
                futures = [pool.submit(run_scenario, s, series) for s in todo]
                for fut in as_completed(futures):
                    store(fut.result())
    finally:
        bar.close()
    df = write_table(out)
    return CampaignResult(df, out, computed, reused, time.perf_counter() - t0)


# ------------------------------------------------------------------ report
def summarize(df):
    """Per robot and controller: runs, recovery rate, median fault-tolerance time, median RMS."""
    import pandas as pd

    faulted = df[df["fault_kind"] != "none"]
    rows = []
    for (robot, ctrl), g in faulted.groupby(["robot", "controller"], sort=True):
        ok = g[g["status"] == "ok"]
        rec = g["recovered"].astype(bool)
        rows.append(
            {
                "robot": robot,
                "controller": ctrl,
                "runs": len(g),
                "diverged or failed": int((g["status"] != "ok").sum()),
                "recovery rate": float(rec.mean()) if len(g) else math.nan,
                "median fault-tolerance time [s]": float(
                    ok.loc[ok["recovered"].astype(bool), "fault_tolerance_time"].median()
                ),
                "median post-fault RMS [rad]": float(ok["rms_after"].median()),
                "median peak torque [N m]": float(ok["peak_torque"].median()),
            }
        )
    return pd.DataFrame(rows)


def report(out_dir: str | Path, *, figures: bool = True) -> list[Path]:
    """Write ``summary.md``, ``summary.csv`` and plots from a campaign folder."""
    out = Path(out_dir)
    if not _rows_dir(out).is_dir():
        raise CampaignError(f"{out}: no rows/ folder; run the campaign first")
    df = write_table(out)
    summary = summarize(df)
    files = [out / "summary.csv", out / "summary.md"]
    summary.to_csv(files[0], index=False)
    lines = ["| " + " | ".join(summary.columns) + " |", "|" + "---|" * len(summary.columns)]
    for _, r in summary.iterrows():
        cells = []
        for v in r.values:
            cells.append(f"{v:.3g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    files[1].write_text("\n".join(lines) + "\n")
    if figures:
        files += _plots(df, out)
    return files


def _plots(df, out: Path) -> list[Path]:
    from .plotting import _STYLE, _plt

    plt = _plt()
    files = []
    faulted = df[df["fault_kind"] != "none"]
    markers = "osD^vP*X"
    for robot, g in faulted.groupby("robot"):
        joints = sorted(g["fault_joint"].unique())
        ncol = min(4, len(joints))
        nrow = -(-len(joints) // ncol)
        ctrls = sorted(g["controller"].unique())
        with plt.rc_context(_STYLE):
            fig, axes = plt.subplots(
                nrow,
                ncol,
                figsize=(3.3 * ncol, 2.6 * nrow + 0.6),
                squeeze=False,
                sharey=True,
                layout="constrained",
            )
            for ax in axes.flat[len(joints) :]:
                ax.set_visible(False)
            for ax, j in zip(axes.flat, joints):
                gj = g[g["fault_joint"] == j]
                for i, ctrl in enumerate(ctrls):
                    gc = gj[gj["controller"] == ctrl]
                    if not len(gc):
                        continue
                    # random draws are binned to 0.1; a small offset keeps equal curves apart
                    rate = gc.groupby(gc["factor"].round(1))["recovered"].mean()
                    off = (i - (len(ctrls) - 1) / 2) * 0.012
                    ax.plot(
                        rate.index + off,
                        rate.values,
                        marker=markers[i % len(markers)],
                        ls="-",
                        color=f"C{i}",
                        ms=4,
                        lw=1.0,
                        label=ctrl,
                    )
                ax.set_title(str(j), fontsize=9)
                ax.set_xlabel("fault factor e")
                ax.set_ylim(-0.05, 1.05)
            for ax in axes[:, 0]:
                ax.set_ylabel("recovered (fraction)")
            handles, labels = axes.flat[0].get_legend_handles_labels()
            fig.legend(
                handles, labels, loc="outside lower center", ncol=min(len(ctrls), 5), fontsize=8
            )
            fig.suptitle(
                f"{robot}: recovery against fault factor "
                f"(|z| and |z'| back in their bands for good)"
            )
            p = out / f"recovery_vs_factor_{Path(str(robot)).stem}.png"
            fig.savefig(p)
            plt.close(fig)
            files.append(p)
            fig, ax = plt.subplots(figsize=(6.0, 3.0), layout="constrained")
            data, labels = [], []
            for ctrl, gc in g.groupby("controller"):
                ft = gc.loc[gc["recovered"].astype(bool), "fault_tolerance_time"]
                data.append(ft.to_numpy(dtype=float))
                labels.append(f"{ctrl} (n={len(ft)})")
            ax.boxplot(data, orientation="horizontal", tick_labels=labels)
            ax.set_xlabel("fault-tolerance time of recovered runs [s]")
            fig.suptitle(f"{robot}: fault-tolerance time")
            p = out / f"fault_tolerance_time_{Path(str(robot)).stem}.png"
            fig.savefig(p)
            plt.close(fig)
            files.append(p)
    return files
