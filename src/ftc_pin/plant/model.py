"""The true arm: a plant whose inertial parameters and friction differ from the controller's model.

A :class:`PlantChange` describes how the real arm differs from the nominal
:class:`~ftc_pin.Robot` the controller was designed on: payloads welded to
links, scaled or shifted masses, centres of mass and inertias, other joint
friction, and seeded random perturbations within stated bounds.
:func:`make_plant` applies it to the robot's URDF (read and written with
``yourdfpy``), writes the result as a new URDF and loads it as a new
:class:`~ftc_pin.Robot` with the same joints, locks and gravity. Every plant is
therefore a URDF file that another engine (MuJoCo) or a colleague can load;
:func:`export_urdf` writes a self-contained copy.

Order of the operations, per link of the URDF (in file order)::

    mass'    = mass    * mass_scale[link]    * (1 + mass_spread    * u_m)
    inertia' = inertia * inertia_scale[link] * (1 + inertia_spread * u_I)
    com'     = com + com_offset[link]        + com_spread * (u_x, u_y, u_z)

with ``u`` drawn uniformly in [-1, 1) (five draws per link, always in the
same order, from ``numpy.random.default_rng(seed)``), then the payloads are
added as new links welded to theirs by fixed joints, then the joint friction
is set. ``inertia`` is the rotational inertia about the centre of mass; scaling
the mass alone keeps it, which is physically valid. Payloads are exact: the
perturbations never apply to them.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from lxml import etree

from .._atomic import write_bytes
from ..exceptions import ArgumentError, JointNotFoundError, UrdfError
from ..robot.loading import load_robot
from ..robot.meshes import MeshResolver
from ..robot.model import Robot
from .change import POINT_MASS_INERTIA, Payload, PlantChange, _Vec3
from .errors import LinkNotFoundError

if TYPE_CHECKING:  # yourdfpy (with trimesh and scipy) is imported when a plant is made
    import yourdfpy

__all__ = [
    "POINT_MASS_INERTIA",
    "LinkNotFoundError",
    "Payload",
    "PlantChange",
    "export_urdf",
    "make_plant",
    "payload_at",
    "perturbed",
]


def _read_urdf(robot: Robot) -> yourdfpy.URDF:
    """``robot.urdf_path`` parsed by yourdfpy; meshes are written back as absolute files."""
    import yourdfpy

    found = getattr(robot, "_mesh_paths", None)
    resolver = MeshResolver(robot.urdf_path, robot.package_dirs)

    def absolute(fname: str) -> str:
        path = found.get(fname) if found else None
        if path is None:
            path = resolver.resolve(fname)
        return fname if path is None else str(Path(path).resolve())

    return yourdfpy.URDF.load(
        str(robot.urdf_path),
        filename_handler=absolute,
        build_scene_graph=False,
        load_meshes=False,
        build_collision_scene_graph=False,
        load_collision_meshes=False,
    )


def _factor(value: float | Mapping[str, float], link: str) -> float:
    if isinstance(value, Mapping):
        return float(value.get(link, 1.0))
    return float(value)


def _check_link_names(change: PlantChange, links: list, robot: Robot) -> None:
    names = [link.name for link in links]
    massive = [
        link.name for link in links if link.inertial is not None and (link.inertial.mass or 0) > 0
    ]
    for what in ("mass_scale", "inertia_scale", "com_offset"):
        value = getattr(change, what)
        if not isinstance(value, Mapping):
            continue
        for key, v in value.items():
            if key not in names:
                raise LinkNotFoundError(key, names, f"{what} of robot {robot.name!r}")
            if key not in massive:
                raise ArgumentError(
                    f"{what}[{key!r}]",
                    v,
                    f"a link with mass (link {key!r} has none, so the change would do "
                    f"nothing); links with mass: {', '.join(massive)}",
                )
    for i, p in enumerate(change.payloads):
        if p.link not in names:
            raise LinkNotFoundError(p.link, names, f"payloads[{i}].link of robot {robot.name!r}")
    for what in ("damping", "coulomb"):
        value = getattr(change, what)
        if isinstance(value, Mapping):
            for key in value:
                if key not in robot.joint_names:
                    raise JointNotFoundError(key, robot.joint_names, f"{what} of the plant")


def _translation(xyz) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


def _apply_change(urdf: yourdfpy.URDF, robot: Robot, change: PlantChange) -> None:
    import yourdfpy

    links = urdf.robot.links
    _check_link_names(change, links, robot)
    rng = np.random.default_rng(change.seed) if change.seed is not None else None
    for link in links:
        # five draws per link, in file order, whatever the spreads: a seed means one plant
        u = rng.uniform(-1.0, 1.0, size=5) if rng is not None else np.zeros(5)
        inertial = link.inertial
        if inertial is None:
            continue
        ms = _factor(change.mass_scale, link.name) * (1.0 + change.mass_spread * u[0])
        inertia_s = _factor(change.inertia_scale, link.name) * (1.0 + change.inertia_spread * u[1])
        shift = np.asarray(change.com_offset.get(link.name, (0.0, 0.0, 0.0)), dtype=float)
        shift = shift + change.com_spread * u[2:]
        if inertial.mass is not None:
            inertial.mass = float(inertial.mass) * ms
        if inertial.inertia is not None:
            inertial.inertia = np.asarray(inertial.inertia, dtype=float) * inertia_s
        if np.any(shift):
            origin = np.eye(4) if inertial.origin is None else np.array(inertial.origin)
            origin[:3, 3] += shift
            inertial.origin = origin

    link_names = {link.name for link in links}
    joint_names = {joint.name for joint in urdf.robot.joints}
    for i, p in enumerate(change.payloads):
        name = f"{p.link}_payload{i}"
        while name in link_names or f"{name}_joint" in joint_names:
            name += "_"
        links.append(
            yourdfpy.Link(
                name=name,
                inertial=yourdfpy.Inertial(
                    origin=_translation(p.com), mass=p.mass, inertia=p.inertia_matrix()
                ),
            )
        )
        urdf.robot.joints.append(
            yourdfpy.Joint(
                name=f"{name}_joint", type="fixed", parent=p.link, child=name, origin=np.eye(4)
            )
        )
        link_names.add(name)
        joint_names.add(f"{name}_joint")

    joints = {joint.name: joint for joint in urdf.robot.joints}
    for what, attr in (("damping", "damping"), ("coulomb", "friction")):
        value = getattr(change, what)
        if value is None:
            continue
        for jname in robot.joint_names:
            if isinstance(value, Mapping) and jname not in value:
                continue
            x = float(value[jname]) if isinstance(value, Mapping) else float(value)
            joint = joints[jname]
            if joint.dynamics is None:
                joint.dynamics = yourdfpy.Dynamics()
            setattr(joint.dynamics, attr, x)


def _joint_motion(joint, position: float) -> np.ndarray:
    """The transform a revolute, continuous or prismatic joint adds at ``position``."""
    axis = np.array([1.0, 0.0, 0.0] if joint.axis is None else joint.axis, dtype=float)
    axis /= np.linalg.norm(axis)
    T = np.eye(4)
    if joint.type == "prismatic":
        T[:3, 3] = axis * position
        return T
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    T[:3, :3] = np.eye(3) + math.sin(position) * K + (1.0 - math.cos(position)) * (K @ K)
    return T


def _freeze_locked(urdf: yourdfpy.URDF, locks: Mapping[str, float]) -> None:
    """Turn each locked joint into a fixed joint at its lock position."""
    joints = {joint.name: joint for joint in urdf.robot.joints}
    for jname, pos in locks.items():
        joint = joints[jname]
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
        joint.origin = origin @ _joint_motion(joint, float(pos))
        joint.type = "fixed"
        joint.axis = None
        joint.limit = None
        joint.dynamics = None
        joint.mimic = None
        joint.calibration = None
        joint.safety_controller = None


def _to_xml(urdf: yourdfpy.URDF, note: str) -> bytes:
    root = urdf.write_xml().getroot()
    root.insert(0, etree.Comment(" " + note.replace("--", "- -") + " "))
    return etree.tostring(root, xml_declaration=True, pretty_print=True, encoding="utf-8")


def _write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (readers never
    see a partial file); nothing is written when the file already holds ``data``.

    Raises:
        ArgumentError: ``path`` cannot be written (its folder cannot be made or
            written in), naming the path and the reason.
    """
    try:
        _write_file(path, data)
    except OSError as exc:
        raise ArgumentError(
            "path",
            str(path),
            f"a file ftc_pin can write: {exc.strerror or type(exc).__name__}"
            + (f" ({exc.filename})" if exc.filename and str(exc.filename) != str(path) else ""),
        ) from None


def _write_file(path: Path, data: bytes) -> None:
    with contextlib.suppress(OSError):
        if path.is_file() and path.read_bytes() == data:
            return
    write_bytes(path, data)


def _cache_dir() -> Path:
    return Path(tempfile.gettempdir()) / "ftc_pin_plants"


def _output_path(path: str | os.PathLike | None, data: bytes) -> Path:
    if path is None:
        return _cache_dir() / f"{hashlib.sha1(data).hexdigest()}.urdf"
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise ArgumentError("path", path, "a file path (str or os.PathLike), or None")
    out = Path(path).expanduser().resolve()
    if out.is_dir():
        raise ArgumentError("path", path, "a file path, not a folder")
    return out


def _check_robot(robot: object) -> Robot:
    if not isinstance(robot, Robot):
        raise ArgumentError("robot", robot, "an ftc_pin.Robot (from load_robot)")
    return robot


# ------------------------------------------------------------------ builders
def make_plant(robot: Robot, change: PlantChange, *, path: str | Path | None = None) -> Robot:
    """The true arm: ``robot`` with ``change`` applied, as a new :class:`~ftc_pin.Robot`.

    The changed URDF is written to ``path``, or to
    ``<tempdir>/ftc_pin_plants/<sha1 of its text>.urdf`` (so the same change
    of the same robot is the same file), atomically, with every mesh as an
    absolute file. It is loaded with the robot's locked joints, gravity and
    package folders; the plant has the robot's joints in the same order.

    The plant pickles as "the robot's recipe plus ``change``": a worker process
    rebuilds the robot, then the plant (rewriting the file if it is gone).

    Args:
        robot: the nominal arm (the controller's model).
        change: what differs in the true arm.
        path: where to write the plant's URDF [file]; ``None`` for the cache.

    Returns:
        The plant, a :class:`~ftc_pin.Robot` with ``name`` = ``robot.name``.

    Raises:
        LinkNotFoundError: a link of ``change`` is not in the URDF (the message
            lists the valid ones).
        JointNotFoundError: a joint of ``damping``/``coulomb`` is not a joint
            of ``robot``.
        ArgumentError: ``robot``, ``change`` or ``path`` of the wrong kind, a
            ``path`` that cannot be written, or a per-link change on a link without mass.
        UrdfError: the changed URDF does not load with the same joints.
    """
    robot = _check_robot(robot)
    if not isinstance(change, PlantChange):
        raise ArgumentError("change", change, "a PlantChange")
    urdf = _read_urdf(robot)
    _apply_change(urdf, robot, change)
    note = (
        f"ftc_pin plant of robot {robot.name!r} from {robot.urdf_path} "
        f"(gravity {robot.gravity:g} m/s^2 along -z, locked joints {robot._lock_positions}); "
        f"{change!r}"
    )
    data = _to_xml(urdf, note)
    out = _output_path(path, data)
    _write_atomic(out, data)
    armature = {j: float(a) for j, a in zip(robot.joint_names, robot.armature) if a}
    plant = load_robot(
        out,
        locked_joints=dict(robot._lock_positions),
        gravity=robot.gravity,
        package_dirs=robot.package_dirs,
        allow_outside_limits=True,  # the nominal robot's locks were accepted already
        armature=armature or None,  # URDF cannot carry it: the robot's rotors stay
    )
    if plant.joint_names != robot.joint_names:  # pragma: no cover - a payload adds no joint
        raise UrdfError(
            out,
            f"the plant's joints {list(plant.joint_names)} differ from the robot's "
            f"{list(robot.joint_names)}",
        )
    plant.name = robot.name
    plant._plant_change = change
    base_recipe = getattr(robot, "_recipe", None)
    if base_recipe is not None:  # else: load_robot's recipe (reload the written file)
        plant._recipe = (_rebuild_plant, (base_recipe, change, None if path is None else str(out)))
    return plant


def _rebuild_plant(base_recipe: tuple, change: PlantChange, path: str | None) -> Robot:
    """Unpickle a plant: rebuild the nominal robot from its recipe, then the plant."""
    build, args = base_recipe
    return make_plant(build(*args), change, path=path)


def export_urdf(robot: Robot, path: str | Path, *, freeze_locked: bool = True) -> Path:
    """Write ``robot`` (a plant or a nominal arm) as a self-contained URDF.

    The file is the robot's URDF as read by yourdfpy, every mesh an absolute
    file. With ``freeze_locked`` (the default), each locked joint becomes a
    fixed joint at its lock position, so that any URDF loader sees exactly the
    robot's degrees of freedom: ``load_robot(path, gravity=robot.gravity)``
    gives the same joints and the same dynamics. Gravity is not part of a URDF
    (a comment in the file states it).

    Args:
        robot: the arm to export.
        path: the file to write [file].
        freeze_locked: make locked joints fixed; ``False`` keeps them movable
            (then load it with ``locked_joints=robot._lock_positions``).

    Returns:
        The absolute path written.

    Raises:
        ArgumentError: ``robot`` or ``path`` of the wrong kind.
    """
    robot = _check_robot(robot)
    if path is None:
        raise ArgumentError("path", path, "a file path (str or os.PathLike)")
    if not isinstance(freeze_locked, bool):
        raise ArgumentError("freeze_locked", freeze_locked, "True or False")
    urdf = _read_urdf(robot)
    if freeze_locked:
        _freeze_locked(urdf, robot._lock_positions)
    locks = "frozen as fixed joints" if freeze_locked else "left movable"
    note = (
        f"ftc_pin export of robot {robot.name!r} from {robot.urdf_path}; gravity "
        f"{robot.gravity:g} m/s^2 along -z; locked joints {robot._lock_positions} {locks}"
    )
    data = _to_xml(urdf, note)
    out = _output_path(path, data)
    _write_atomic(out, data)
    return out


def payload_at(
    robot: Robot,
    link: str,
    mass: float,
    com: _Vec3 = (0.0, 0.0, 0.0),
    inertia: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    *,
    path: str | Path | None = None,
) -> Robot:
    """``robot`` carrying one payload (see :class:`Payload` for the units).

    Args:
        robot: the nominal arm.
        link: the URDF link the payload is welded to.
        mass: [kg].
        com: its centre of mass [m] in the frame of ``link``.
        inertia: (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2] about its centre of
            mass; zeros for a point mass.
        path: where to write the plant's URDF; ``None`` for the cache.

    Returns:
        The plant (:func:`make_plant`).
    """
    payload = Payload(link, mass, com, inertia)
    return make_plant(robot, PlantChange(payloads=(payload,)), path=path)


def perturbed(
    robot: Robot,
    seed: int,
    mass: float = 0.1,
    com: float = 0.01,
    inertia: float = 0.1,
    *,
    path: str | Path | None = None,
) -> Robot:
    """``robot`` with every link's inertial parameters perturbed at random, reproducibly.

    Args:
        robot: the nominal arm.
        seed: the same seed gives the same plant.
        mass: relative spread of each link's mass [-]: factor in [1 - mass, 1 + mass].
        com: spread of each centre of mass [m]: shift in [-com, com]^3.
        inertia: relative spread of each link's inertia [-].
        path: where to write the plant's URDF; ``None`` for the cache.

    Returns:
        The plant (:func:`make_plant`).
    """
    change = PlantChange(seed=seed, mass_spread=mass, com_spread=com, inertia_spread=inertia)
    return make_plant(robot, change, path=path)
