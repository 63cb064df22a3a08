"""A run on disk: one Parquet file per :class:`~ftc_pin.SimulationResult`, simulated or real.

One row per control period; an (N, n) signal becomes n columns named
``field/joint`` (``q/panda_joint1``), a controller state ``state/name/i``, an
extra signal ``extra/name/i``.
The file's key-value metadata ``ftc_pin`` holds, as JSON: the format version,
dt, the robot (name, URDF, joints), the faults as plain data, the reference's
period, the safety report, the tick timing's deadline and gc setting, and the
result's ``meta`` (source, controller, gains, model, software versions).
pandas, polars or DuckDB read the table as it is;
:func:`load_result` gives back a :class:`~ftc_pin.SimulationResult` whose
metrics, diagnosis, plots and replay work as on the original.

Loading never unpickles: faults and schedules are rebuilt from an allow-list
of ftc_pin's own classes.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import FtcPinError, GainError
from ..references import Tabulated
from ..robot.model import Robot
from ..runtime.safety import SafetyLimits, SafetyReport, Trip
from ..runtime.timing import TickTiming
from .result import SimulationResult

__all__ = ["FORMAT", "LogError", "load_result", "save_result"]

FORMAT = "ftc_pin.run/1"

_SIGNALS = ("q", "v", "q_ref", "v_ref", "a_ref", "tau_cmd", "tau_applied", "q_meas", "v_meas")
_FLAGS = ("fault_active", "saturated", "rate_limited")


class LogError(FtcPinError, ValueError):
    """A run's log cannot be written or read; the message names the file and what is wrong."""


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise LogError(
            f"saving a run needs pyarrow ({exc}): pip install 'ftc_pin[franka]'"
        ) from None
    return pa, pq


# ----------------------------------------------------------- plain data
def _fault_classes() -> dict[str, type]:
    from ..faults import actuator, schedules, sensor

    out: dict[str, type] = {}
    for mod in (actuator, schedules, sensor):
        for name in dir(mod):
            obj = getattr(mod, name)
            if (
                isinstance(obj, type)
                and dataclasses.is_dataclass(obj)
                and obj.__module__ == mod.__name__
            ):
                out[name] = obj
    return out


def _to_data(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        fields = {f.name: _to_data(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
        return {"type": type(obj).__name__, "fields": fields}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, (tuple, list)):
        return [_to_data(x) for x in obj]
    if isinstance(obj, dict):
        return {str(k): _to_data(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)
    return obj


def _from_data(data: Any, classes: dict[str, type]) -> Any:
    if isinstance(data, dict) and set(data) == {"type", "fields"}:
        cls = classes.get(data["type"])
        if cls is None:
            raise LogError(f"unknown fault or schedule type {data['type']!r}")
        return cls(**{k: _from_data(v, classes) for k, v in data["fields"].items()})
    if isinstance(data, list):
        return tuple(_from_data(x, classes) for x in data)
    if data in ("inf", "-inf", "nan"):
        return float(data)
    return data


def _trip_data(t: Trip) -> dict:
    return {k: _to_data(v) for k, v in dataclasses.asdict(t).items()}


def _trip(d: dict) -> Trip:
    return Trip(**{k: (float(v) if k in ("t", "value", "limit") else v) for k, v in d.items()})


# ------------------------------------------------------------------- save
def _flatten(prefix: str, arr: np.ndarray) -> dict[str, np.ndarray]:
    """One column ``prefix/i`` per entry of a row of ``arr`` (shape (N, ...))."""
    flat = arr.reshape(arr.shape[0], -1)
    return {f"{prefix}/{i}": flat[:, i] for i in range(flat.shape[1])}


def _unflatten(cols: dict, prefix: str, shape: list[int], rows: int) -> np.ndarray:
    """The array of shape (rows, *shape) that :func:`_flatten` wrote."""
    width = int(np.prod(shape)) if shape else 1
    flat = np.column_stack([cols[f"{prefix}/{i}"] for i in range(width)])
    return np.ascontiguousarray(flat.reshape((rows, *shape)))


def save_result(result: SimulationResult, path: str | Path) -> Path:
    """Write ``result`` to ``path`` (Parquet); returns the path written.

    Raises:
        LogError: the folder does not exist or the file cannot be written.
    """
    pa, pq = _pa()
    path = Path(path)
    if not path.parent.exists():
        raise LogError(f"{path}: the folder {path.parent} does not exist")
    names = result.robot.joint_names
    cols: dict[str, np.ndarray] = {"t": np.asarray(result.t)}
    for field in (*_SIGNALS, *_FLAGS):
        arr = getattr(result, field)
        if arr is None:
            continue
        if field in ("q_meas", "v_meas") and arr is getattr(result, field[0]):
            continue
        for j, name in enumerate(names):
            cols[f"{field}/{name}"] = np.asarray(arr[:, j])
    for key, arr in result.extras.items():
        arr = np.asarray(arr)
        if arr.ndim == 0 or arr.shape[0] != len(result.t):
            raise LogError(f"{path}: extras[{key!r}] has shape {arr.shape}: one row per sample")
        cols.update(_flatten(f"extra/{key}", arr))
    for key, arr in result.controller_states.items():
        cols.update(_flatten(f"state/{key}", np.asarray(arr)))
    shapes = {k: list(np.shape(v)[1:]) for k, v in result.controller_states.items()}
    timing = result.timing
    if timing is not None:
        cols["timing/tick"] = timing.tick
        cols["timing/cycle"] = timing.cycle
    safety = result.safety
    if safety is not None and safety.rate_limited is not None:
        for j, name in enumerate(names):
            cols[f"safety/rate_limited/{name}"] = safety.rate_limited[:, j]
            cols[f"safety/clipped/{name}"] = safety.clipped[:, j]
    meta = {
        "format": FORMAT,
        "dt": result.dt,
        "substeps": result.substeps,
        "integrator": result.integrator,
        "robot": {
            "name": result.robot.name,
            "urdf": str(result.robot.urdf_path),
            "joints": list(names),
            "gravity": result.robot.gravity,
            "locked": {
                k: float(v) for k, v in getattr(result.robot, "_lock_positions", {}).items()
            },
            "armature": {j: float(a) for j, a in zip(names, result.robot.armature) if a},
        },
        "plant": None if result.plant is None else result.plant.name,
        "faults": _to_data(list(result.faults)),
        "period": result.reference.period,
        "controller": result.controller,
        "backend": dict(result.backend),
        "states": shapes,
        "extras": {k: list(np.shape(v)[1:]) for k, v in result.extras.items()},
        "safety": None
        if safety is None
        else {
            "mode": safety.mode,
            "limits": _to_data(safety.limits),
            "trips": [_trip_data(t) for t in safety.trips],
            "stopped": safety.stopped,
        },
        "timing": None if timing is None else {"deadline": timing.deadline, "gc": timing.gc},
        "meta": _to_data(dict(result.meta)),
    }
    table = pa.table(cols).replace_schema_metadata({"ftc_pin": json.dumps(meta, default=str)})
    try:
        pq.write_table(table, path)
    except OSError as exc:
        raise LogError(f"{path}: cannot write the run: {exc}") from None
    return path


# ------------------------------------------------------------------- load
def _robot_for(meta: dict, robot: Robot | None, path: Path) -> Robot:
    joints = tuple(meta["robot"]["joints"])
    if robot is not None:
        if robot.joint_names != joints:
            raise LogError(
                f"{path}: the run's joints are {joints}; the robot given has {robot.joint_names}"
            )
        return robot
    from ..robot.loading import load_robot

    tried = []
    spec = meta["robot"]
    for source in (spec["name"], spec["urdf"]):
        try:
            r = load_robot(
                source,
                gravity=spec.get("gravity"),
                locked_joints=spec.get("locked") or (),
                armature=spec.get("armature") or None,
                allow_outside_limits=True,  # the run's own locks were accepted when it ran
            )
        except (FtcPinError, OSError) as exc:
            tried.append(f"{source!r}: {exc}")
            continue
        if r.joint_names == joints:
            return r
        tried.append(f"{source!r} has joints {r.joint_names}")
    raise LogError(
        f"{path}: cannot rebuild the run's robot (joints {joints}); pass robot=load_robot(...). "
        + "; ".join(tried)
    )


def load_result(path: str | Path, robot: Robot | None = None) -> SimulationResult:
    """Read a run written by :func:`save_result` (or ``SimulationResult.save``).

    Args:
        path: the Parquet file.
        robot: the arm the run used (default: rebuilt from the saved name or URDF).

    Raises:
        LogError: the file is missing, is not a run of this format, or the robot
            cannot be rebuilt (the message says which).
    """
    pa, pq = _pa()
    path = Path(path)
    if path.is_dir():
        raise LogError(f"{path}: is a folder; give the run's .parquet file")
    if not path.is_file():
        raise LogError(f"{path}: no such file")
    try:
        table = pq.read_table(path)
    except Exception as exc:
        raise LogError(f"{path}: not a Parquet file ({exc})") from None
    raw = (table.schema.metadata or {}).get(b"ftc_pin")
    if raw is None:
        raise LogError(f"{path}: not an ftc_pin run (no 'ftc_pin' metadata)")
    meta = json.loads(raw)
    if meta.get("format") != FORMAT:
        raise LogError(f"{path}: format {meta.get('format')!r}; this version reads {FORMAT!r}")
    arm = _robot_for(meta, robot, path)
    names = arm.joint_names
    cols = {name: table.column(name).to_numpy() for name in table.column_names}

    def matrix(prefix: str) -> np.ndarray | None:
        keys = [f"{prefix}/{n}" for n in names]
        if keys[0] not in cols:
            return None
        return np.ascontiguousarray(np.column_stack([cols[k] for k in keys]))

    t = np.asarray(cols["t"], dtype=float)
    sig = {f: matrix(f) for f in (*_SIGNALS, *_FLAGS)}
    for f in ("q_meas", "v_meas"):
        if sig[f] is None:
            sig[f] = sig[f[0]]
    states = {k: _unflatten(cols, f"state/{k}", s, len(t)) for k, s in meta["states"].items()}
    extras = {k: _unflatten(cols, f"extra/{k}", s, len(t)) for k, s in meta["extras"].items()}
    classes = _fault_classes()
    faults = _from_data(meta["faults"], classes)
    safety = None
    if meta["safety"] is not None:
        s = meta["safety"]
        lim = _from_data(s["limits"], {"SafetyLimits": SafetyLimits})
        safety = SafetyReport(
            s["mode"],
            lim,
            tuple(_trip(d) for d in s["trips"]),
            matrix("safety/rate_limited"),
            matrix("safety/clipped"),
            bool(s["stopped"]),
        )
    timing = None
    if meta["timing"] is not None and "timing/tick" in cols:
        timing = TickTiming(
            cols["timing/tick"],
            cols["timing/cycle"],
            meta["timing"]["deadline"],
            meta["timing"]["gc"],
        )
    ref = Tabulated(t, sig["q_ref"], sig["v_ref"], sig["a_ref"], meta["period"])
    if sig["q"] is None or sig["tau_cmd"] is None:
        raise LogError(f"{path}: the run has no q or tau_cmd columns")
    for arr in (*[a for a in sig.values() if a is not None], *states.values(), *extras.values()):
        arr.setflags(write=False)
    try:
        return SimulationResult(
            robot=arm,
            t=t,
            q=sig["q"],
            v=sig["v"],
            q_ref=sig["q_ref"],
            v_ref=sig["v_ref"],
            a_ref=sig["a_ref"],
            tau_cmd=sig["tau_cmd"],
            tau_applied=sig["tau_applied"],
            fault_active=sig["fault_active"].astype(bool),
            faults=tuple(faults),
            controller_states=states,
            dt=float(meta["dt"]),
            substeps=int(meta["substeps"]),
            integrator=meta["integrator"],
            reference=ref,
            controller=meta["controller"],
            backend=meta["backend"],
            q_meas=sig["q_meas"],
            v_meas=sig["v_meas"],
            saturated=sig["saturated"],
            rate_limited=sig["rate_limited"],
            plant=arm,
            safety=safety,
            timing=timing,
            extras=extras,
            meta=meta["meta"],
        )
    except (TypeError, GainError) as exc:  # pragma: no cover - a corrupted file
        raise LogError(f"{path}: {exc}") from None
