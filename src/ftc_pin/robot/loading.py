"""Loading a URDF (a file or a known name) into a :class:`~ftc_pin.robot.model.Robot`.

Names are bundled (the paper's arm) or point into example-robot-data, which
ships its URDFs and meshes as data with no Python module.
"""

from __future__ import annotations

import numbers
import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import ArgumentError, JointNotFoundError, UrdfError
from .data import example_robot_data_dir
from .meshes import MeshResolver, warn_missing_meshes
from .model import Robot
from .urdf_check import UrdfSummary, check_urdf
from .urdf_links import UrdfWarning, caller_stacklevel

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
    "kinova": _Preset(
        "kinova_description/robots/kinova.urdf",
        "example-robot-data",
        (),
        "Kinova Jaco 2 (j2s6s200), 6 DOF",
    ),
}


def _bundled_path(name: str) -> Path:
    return Path(str(resources.files("ftc_pin") / "urdf" / name))


def _known() -> str:
    return ", ".join(BUNDLED_ROBOTS)


def _resolve_source(source: object) -> tuple[Path, str, tuple[str, ...], list[str]]:
    """Map a name or path to (urdf file, name, preset locked joints, preset package dirs)."""
    if isinstance(source, str) and source in BUNDLED_ROBOTS:
        preset = BUNDLED_ROBOTS[source]
        if preset.origin == "bundled":
            path = _bundled_path(preset.relative_path)
            return path, source, preset.locked, [str(path.parent)]
        share = example_robot_data_dir()
        path = share / "example-robot-data" / "robots" / preset.relative_path
        return path, source, preset.locked, [str(share)]
    if isinstance(source, bytes) or not isinstance(source, (str, os.PathLike)):
        raise ArgumentError(
            "source",
            source,
            "a path to a .urdf file (str or os.PathLike) or a robot name: " + _known(),
        )
    path = Path(source)
    if path.suffix.lower() != ".urdf" and not path.exists():
        raise UrdfError(
            str(source),
            "is neither a .urdf file nor a known robot name; known names are: " + _known(),
        )
    return path, "", (), []


def _check_gravity(gravity: object) -> float | None:
    expected = "a finite magnitude >= 0 [m/s^2] along -z (a real number), or None for 9.81"
    if gravity is None:
        return None
    if isinstance(gravity, bool) or not isinstance(gravity, numbers.Real):
        raise ArgumentError("gravity", gravity, expected)
    g = float(gravity)
    if not np.isfinite(g) or g < 0.0:
        raise ArgumentError("gravity", gravity, expected)
    return g


def _check_package_dirs(package_dirs: object) -> list[str]:
    expected = "a folder (str or os.PathLike) or a sequence of folders"
    if isinstance(package_dirs, (str, os.PathLike)):
        return [str(package_dirs)]
    if isinstance(package_dirs, (bytes, Mapping)) or not isinstance(package_dirs, Iterable):
        raise ArgumentError("package_dirs", package_dirs, expected)
    out = list(package_dirs)
    for d in out:
        if not isinstance(d, (str, os.PathLike)):
            raise ArgumentError("package_dirs", package_dirs, expected)
    return [str(d) for d in out]


def _requested_locks(locked_joints: object) -> dict[str, object]:
    """``locked_joints`` as ``{name: position as given}`` (a sequence locks at 0)."""
    expected = "a joint name, a sequence of joint names, or a mapping {name: position}"
    if isinstance(locked_joints, str):
        return {locked_joints: 0.0}
    if isinstance(locked_joints, Mapping):
        items = dict(locked_joints)
    elif isinstance(locked_joints, Iterable) and not isinstance(locked_joints, bytes):
        items = dict.fromkeys(locked_joints, 0.0)
    else:
        raise ArgumentError("locked_joints", locked_joints, expected)
    for k in items:
        if not isinstance(k, str):
            raise ArgumentError("locked_joints", locked_joints, expected + " (names are str)")
    return items


def _lock_position(name: str, value: object) -> float:
    expected = "a finite position [rad or m] (a real number)"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentError(f"locked_joints[{name!r}]", value, expected)
    pos = float(value)
    if not np.isfinite(pos):
        raise ArgumentError(f"locked_joints[{name!r}]", value, expected)
    return pos


def load_robot(
    source: str | Path,
    *,
    locked_joints: Iterable[str] | Mapping[str, float] = (),
    gravity: float | None = None,
    package_dirs: Sequence[str | Path] = (),
    allow_outside_limits: bool = False,
    armature: Mapping[str, float] | None = None,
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
        package_dirs: extra folders to resolve ``package://`` mesh URIs,
            searched before ``ROS_PACKAGE_PATH``, the folders above the URDF
            and the installed example-robot-data (see :mod:`ftc_pin.robot.meshes`).
        allow_outside_limits: lock a joint at a position outside its
            ``<limit lower upper>`` (with a warning) instead of refusing it.
        armature: rotor inertia reflected through the gear [kg m^2], by joint
            name (Pinocchio's ``model.armature``: added to the mass matrix's
            diagonal by CRBA, RNEA and ABA). URDF has no field for it, and a
            geared arm's rotors can outweigh its wrist links many times over.

    Returns:
        A :class:`Robot`.

    Raises:
        UrdfError: the file is missing or invalid (the message names the file,
            line and element at fault), or its mass matrix is singular (the
            message names the joint whose links carry no mass).
        UnsupportedJointError: a joint type ftc_pin does not support.
        JointNotFoundError: a name in ``locked_joints`` is not a joint of the URDF.
        ArgumentError: an argument of the wrong type or value (``gravity``, a
            lock position that is not a finite number or is outside the limits).

    Warns:
        UserWarning: mesh files that cannot be found (the dynamics are unaffected).
        UrdfWarning: a degenerate but physically valid inertia on a moving link.
    """
    path, name, preset_locked, preset_pkg = _resolve_source(source)
    g = _check_gravity(gravity)
    user_pkg = _check_package_dirs(package_dirs)
    requested = _requested_locks(locked_joints)
    if not isinstance(allow_outside_limits, bool):
        raise ArgumentError("allow_outside_limits", allow_outside_limits, "True or False")
    summary = check_urdf(path, locked=(*preset_locked, *requested))
    resolver = MeshResolver(path, [*user_pkg, *preset_pkg])
    mesh_paths = resolver.resolve_all(summary.mesh_files)
    warn_missing_meshes(path, mesh_paths)
    try:
        model = pin.buildModelFromXML(summary.xml)
    except (RuntimeError, ValueError) as exc:  # pragma: no cover - pre-check catches known cases
        raise UrdfError(path, f"Pinocchio could not build a model: {exc}") from None
    if g is not None:
        model.gravity.linear = np.array([0.0, 0.0, -g])

    lock = {
        **dict.fromkeys(preset_locked, 0.0),
        **{k: _lock_position(k, v) for k, v in requested.items()},
    }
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
                _check_lock_limits(
                    path, summary, jname, pos, model, joint.idx_q, allow_outside_limits
                )
                q_ref[joint.idx_q] = pos
            ids.append(jid)
        if len(ids) == len(movable):
            raise UrdfError(
                path, "locked_joints locks every movable joint; nothing would be left to control"
            )
        model = pin.buildReducedModel(model, ids, q_ref)
    arm = _set_armature(model, armature, path)
    robot = Robot(
        model,
        name=name or summary.robot_name,
        urdf_path=path.resolve(),
        package_dirs=resolver.package_dirs(),
        summary=summary,
    )
    robot._mesh_paths = mesh_paths
    _check_mass_matrix(robot, path, summary)
    extra_locks = {k: v for k, v in lock.items() if k not in preset_locked or v != 0.0}
    robot._lock_positions = dict(lock)
    # a path is pickled absolute, so that a worker started elsewhere finds the file
    src = source if isinstance(source, str) and source in BUNDLED_ROBOTS else str(path.resolve())
    robot._recipe = (
        _reload,
        (
            src,
            extra_locks,
            g,
            tuple(str(Path(p).resolve()) for p in user_pkg),
            allow_outside_limits,
            arm,
        ),
    )
    return robot


def _set_armature(model, armature: Mapping[str, float] | None, path: Path) -> dict[str, float]:
    if armature is None:
        return {}
    if not isinstance(armature, Mapping):
        raise ArgumentError("armature", armature, "a mapping {joint name: rotor inertia [kg m^2]}")
    names = [model.names[j] for j in range(1, model.njoints)]
    out = {}
    for jname, value in armature.items():
        if jname not in names:
            raise JointNotFoundError(jname, names, f"armature of {path}")
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ArgumentError(f"armature[{jname!r}]", value, "a number >= 0 kg m^2") from None
        if not (np.isfinite(x) and x >= 0):
            raise ArgumentError(f"armature[{jname!r}]", value, "a number >= 0 kg m^2")
        joint = model.joints[model.getJointId(jname)]
        model.armature[joint.idx_v : joint.idx_v + joint.nv] = x
        out[jname] = x
    return out


def _check_lock_limits(
    path: Path,
    summary: UrdfSummary,
    jname: str,
    pos: float,
    model: pin.Model,
    iq: int,
    allow: bool,
) -> None:
    lo = float(model.lowerPositionLimit[iq])
    hi = float(model.upperPositionLimit[iq])
    if lo <= pos <= hi:
        return
    msg = f"lock position {pos:g} is outside the joint's range [{lo:g}, {hi:g}]"
    line = summary.joint_lines.get(jname)
    if not allow:
        raise ArgumentError(
            f"locked_joints[{jname!r}]",
            pos,
            f"a position inside the range [{lo:g}, {hi:g}] of joint {jname!r} "
            f"({path}:{line}); pass allow_outside_limits=True to load_robot to lock it there",
        )
    where = f"{path}:{line}" if line is not None else str(path)
    warnings.warn(
        f"{where}: joint {jname!r}: {msg}; locked there because allow_outside_limits=True",
        UrdfWarning,
        stacklevel=caller_stacklevel(),
    )


#: Relative size (to the largest) below which an eigenvalue of H counts as zero.
_H_RTOL = 1e-10


def _check_mass_matrix(robot: Robot, path: Path, summary: UrdfSummary) -> None:
    """H(q) is positive definite at the neutral and 3 seeded random configurations.

    Raises:
        UrdfError: naming the joint whose links carry no mass (or no inertia
            about its axis), with the URDF line of that joint.
    """
    lo = np.where(np.isfinite(robot.lower_position_limit), robot.lower_position_limit, -np.pi)
    hi = np.where(np.isfinite(robot.upper_position_limit), robot.upper_position_limit, np.pi)
    rng = np.random.default_rng(0)
    configs = [robot.neutral(), *(rng.uniform(lo, hi) for _ in range(3))]
    for q in configs:
        H = robot.mass_matrix(q)
        if not np.all(np.isfinite(H)):
            raise _non_finite_h_error(robot, path, summary, q, H)
        w, vecs = np.linalg.eigh(H)
        if w[0] > _H_RTOL * max(float(w[-1]), 0.0):
            continue
        raise _singular_h_error(robot, path, summary, q, H, w, vecs)


def _moved(robot: Robot, jname: str) -> tuple[str, float]:
    """The links joint ``jname`` moves (after fixed joints are merged) and their mass."""
    model = robot.model
    subtree = set(model.subtrees[model.getJointId(jname)])
    mass = sum(model.inertias[k].mass for k in subtree)
    bodies = [
        f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint in subtree
    ]
    return ", ".join(repr(b) for b in bodies) or "none", float(mass)


def _non_finite_h_error(robot, path, summary, q, H) -> UrdfError:
    i = int(np.flatnonzero(~np.all(np.isfinite(H), axis=1))[-1])
    jname = robot.joint_names[i]
    moved, mass = _moved(robot, jname)
    qs = np.array2string(np.asarray(q), precision=3, separator=", ")
    return UrdfError(
        path,
        f"the mass matrix H(q) is not finite at q = {qs}: the links it moves ({moved}, "
        f"{mass:.3g} kg) have a mass or inertia too large to compute with; expected "
        "masses [kg] and inertias [kg m^2] of a real arm",
        element=f"joint {jname!r}",
        line=summary.joint_lines.get(jname),
    )


def _singular_h_error(robot, path, summary, q, H, w, vecs) -> UrdfError:
    diag = np.diag(H)
    tiny = _H_RTOL * max(float(np.max(np.abs(diag))), 0.0)
    flat = np.flatnonzero(~(diag > tiny))
    # the last such joint is the deepest: its links are the ones to fix
    i = int(flat[-1]) if flat.size else int(np.argmax(np.abs(vecs[:, 0])))
    jname = robot.joint_names[i]
    moved, mass = _moved(robot, jname)
    if flat.size and mass <= 0.0:
        reason = f"the links it moves ({moved}) carry no mass"
    elif flat.size:
        reason = (
            f"the links it moves ({moved}, {mass:.3g} kg) carry no inertia about its axis "
            "(e.g. a point mass on the axis or a negligible dummy mass)"
        )
    else:
        reason = f"its motion is not independent of the other joints' (links it moves: {moved})"
    qs = np.array2string(np.asarray(q), precision=3, separator=", ")
    return UrdfError(
        path,
        f"the mass matrix H(q) is singular at q = {qs} (smallest eigenvalue {w[0]:.3g}): "
        f"{reason}; expected every moving joint to carry mass: give a link it moves a "
        "positive <inertial>, make the joint fixed, or lock it with locked_joints=",
        element=f"joint {jname!r}",
        line=summary.joint_lines.get(jname),
    )


def _reload(
    source: str,
    locks: dict[str, float],
    gravity: float | None,
    pkg: tuple[str, ...],
    allow_outside_limits: bool = False,
    armature: dict[str, float] | None = None,
):
    return load_robot(
        source,
        locked_joints=locks,
        gravity=gravity,
        package_dirs=pkg,
        allow_outside_limits=allow_outside_limits,
        armature=armature or None,
    )
