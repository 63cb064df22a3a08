"""Loading a URDF (a file or a known name) into a :class:`~ftc_pin.robot.model.Robot`.

Names are bundled (the paper's arm) or point into example-robot-data, which
ships its URDFs and meshes as data with no Python module.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import JointNotFoundError, UrdfError
from .model import Robot
from .urdf_check import check_urdf, warn_missing_meshes

__all__ = ["BUNDLED_ROBOTS", "example_robot_data_dir", "load_robot"]


@dataclass(frozen=True)
class _Preset:
    """A robot known by name: where its URDF is and which joints to lock."""

    relative_path: str
    origin: str  # "bundled" or "example-robot-data"
    locked: tuple[str, ...] = ()
    description: str = ""


#: Robots that :func:`load_robot` knows by name.
BUNDLED_ROBOTS: Mapping[str, _Preset] = {
    "two_link": _Preset("two_link.urdf", "bundled", (), "the paper's planar 2R arm, eq. (45)"),
    "panda": _Preset(
        "panda_description/urdf/panda.urdf",
        "example-robot-data",
        ("panda_finger_joint1", "panda_finger_joint2"),
        "Franka Emika Panda, 7 DOF, fingers locked",
    ),
    "ur3": _Preset("ur_description/urdf/ur3_robot.urdf", "example-robot-data", (), "UR3, 6 DOF"),
    "ur5": _Preset("ur_description/urdf/ur5_robot.urdf", "example-robot-data", (), "UR5, 6 DOF"),
    "ur10": _Preset("ur_description/urdf/ur10_robot.urdf", "example-robot-data", (), "UR10, 6 DOF"),
    "z1": _Preset("z1_description/urdf/z1.urdf", "example-robot-data", (), "Unitree Z1 arm"),
    "double_pendulum": _Preset(
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
        "example-robot-data",
        (),
        "double pendulum, continuous joints",
    ),
}


def example_robot_data_dir() -> Path:
    """The ``share`` folder that holds example-robot-data's ``robots/`` tree.

    example-robot-data 6 ships its URDFs and meshes as package data (through
    cmeel) and no Python module, so the folder is found from the installed
    distribution's metadata.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a dependency
        raise UrdfError(
            "example-robot-data", "package is not installed; pip install example-robot-data"
        ) from None
    share = Path(str(dist.locate_file("cmeel.prefix/share")))
    if not (share / "example-robot-data" / "robots").is_dir():  # pragma: no cover
        raise UrdfError(share, "example-robot-data's robots/ folder was not found here")
    return share


def _bundled_path(name: str) -> Path:
    return Path(str(resources.files("ftc_pin") / "urdf" / name))


def _resolve_source(source: str | Path) -> tuple[Path, str, tuple[str, ...], list[str]]:
    """Map a name or path to (urdf file, name, preset locked joints, package dirs)."""
    if isinstance(source, str) and source in BUNDLED_ROBOTS:
        preset = BUNDLED_ROBOTS[source]
        if preset.origin == "bundled":
            path = _bundled_path(preset.relative_path)
            return path, source, preset.locked, [str(path.parent)]
        share = example_robot_data_dir()
        path = share / "example-robot-data" / "robots" / preset.relative_path
        return path, source, preset.locked, [str(share)]
    path = Path(source)
    if path.suffix.lower() != ".urdf" and not path.exists():
        raise UrdfError(
            str(source),
            "is neither a .urdf file nor a known robot name; known names are: "
            + ", ".join(BUNDLED_ROBOTS),
        )
    return path, "", (), [str(path.parent.resolve())]


def load_robot(
    source: str | Path,
    *,
    locked_joints: Iterable[str] | Mapping[str, float] = (),
    gravity: float | None = None,
    package_dirs: Sequence[str | Path] = (),
) -> Robot:
    """Load a fixed-base arm from a URDF file or by name.

    Args:
        source: a path to a ``.urdf`` file, or a robot name: ``"two_link"`` (the
            bundled paper arm), ``"panda"`` (fingers locked), ``"ur3"``,
            ``"ur5"``, ``"ur10"``, ``"z1"``, ``"double_pendulum"``
            (example-robot-data).
        locked_joints: joints to remove from the model, by name; a sequence
            locks them at 0, a mapping ``{name: position}`` at the given
            position [rad or m]. Added to a preset's own locked joints.
        gravity: magnitude of gravity along -z [m/s^2]; ``None`` keeps
            Pinocchio's 9.81. The paper uses 9.8.
        package_dirs: extra folders to resolve ``package://`` mesh URIs.

    Returns:
        A :class:`Robot`.

    Raises:
        UrdfError: the file is missing or invalid (the message names the file,
            line and element at fault).
        UnsupportedJointError: a joint type ftc_pin does not support.
        JointNotFoundError: a name in ``locked_joints`` is not a joint of the URDF.
    """
    path, name, preset_locked, pkg = _resolve_source(source)
    pkg = pkg + [str(p) for p in package_dirs]
    requested = list(locked_joints) if not isinstance(locked_joints, str) else [locked_joints]
    summary = check_urdf(path, locked=(*preset_locked, *requested))
    warn_missing_meshes(summary, pkg)
    try:
        model = pin.buildModelFromXML(summary.xml)
    except (RuntimeError, ValueError) as exc:  # pragma: no cover - pre-check catches known cases
        raise UrdfError(path, f"Pinocchio could not build a model: {exc}") from None
    if gravity is not None:
        g = float(gravity)
        if not np.isfinite(g) or g < 0.0:
            raise UrdfError(path, f"gravity = {gravity!r}: expected a finite magnitude >= 0 m/s^2")
        model.gravity.linear = np.array([0.0, 0.0, -g])

    if isinstance(locked_joints, Mapping):
        lock = {
            **dict.fromkeys(preset_locked, 0.0),
            **{k: float(v) for k, v in locked_joints.items()},
        }
    else:
        if isinstance(locked_joints, str):
            locked_joints = (locked_joints,)
        lock = dict.fromkeys((*preset_locked, *locked_joints), 0.0)
    if lock:
        movable = list(summary.movable_joints)
        q_ref = pin.neutral(model)
        ids = []
        for jname, pos in lock.items():
            if jname not in movable:
                raise JointNotFoundError(jname, movable, f"locked_joints of {path}")
            jid = model.getJointId(jname)
            joint = model.joints[jid]
            if joint.nq == 2 and joint.nv == 1:  # continuous
                q_ref[joint.idx_q : joint.idx_q + 2] = (np.cos(pos), np.sin(pos))
            else:
                q_ref[joint.idx_q] = pos
            ids.append(jid)
        if len(ids) == len(movable):
            raise UrdfError(
                path, "locked_joints locks every movable joint; nothing would be left to control"
            )
        model = pin.buildReducedModel(model, ids, q_ref)
    robot = Robot(
        model,
        name=name or summary.robot_name,
        urdf_path=path,
        package_dirs=pkg,
        summary=summary,
    )
    extra_locks = {k: v for k, v in lock.items() if k not in preset_locked or v != 0.0}
    robot._lock_positions = dict(lock)
    # a path is pickled absolute, so that a worker started elsewhere finds the file
    src = source if isinstance(source, str) and source in BUNDLED_ROBOTS else str(path.resolve())
    robot._recipe = (
        _reload,
        (src, extra_locks, gravity, tuple(str(Path(p).resolve()) for p in package_dirs)),
    )
    return robot


def _reload(source: str, locks: dict[str, float], gravity: float | None, pkg: tuple[str, ...]):
    return load_robot(source, locked_joints=locks, gravity=gravity, package_dirs=pkg)
