"""MuJoCo's model of a plant: the same URDF, compiled so that MuJoCo keeps every body and inertia.

Used by :class:`ftc_pin.plant.mujoco.MujocoEngine`; ``mujoco`` is imported lazily
(``pip install 'ftc_pin[mujoco]'``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from ..exceptions import FtcPinError
from ..robot.model import Robot

__all__ = ["MUJOCO_INTEGRATORS", "MujocoError", "mujoco_model", "mujoco_urdf"]

#: integrator names :class:`MujocoEngine` accepts (case-insensitive) and MuJoCo's integrator
MUJOCO_INTEGRATORS: dict[str, str] = {
    "rk4": "mjINT_RK4",
    "euler": "mjINT_EULER",  # semi-implicit Euler: v += h a, then q += h v
    "semi_implicit_euler": "mjINT_EULER",
    "implicitfast": "mjINT_IMPLICITFAST",
    "implicit": "mjINT_IMPLICIT",
}

#: MuJoCo's URDF compiler options: keep every body and inertia as written, no meshes
_COMPILER = {
    "fusestatic": "false",
    "discardvisual": "true",
    "balanceinertia": "false",
    "inertiafromgeom": "false",
    "boundmass": "0",
    "boundinertia": "0",
    "strippath": "false",
}

_INSTALL_HINT = "pip install 'ftc_pin[mujoco]'"


class MujocoError(FtcPinError, RuntimeError):
    """MuJoCo is not installed, or it could not build the same plant as Pinocchio."""


def _import_mujoco() -> Any:
    """The ``mujoco`` module, or :class:`MujocoError` saying which extra to install."""
    try:
        import mujoco
    except ImportError as exc:
        raise MujocoError(
            f"the MuJoCo plant engine needs the 'mujoco' package ({exc}); "
            f"install it with: {_INSTALL_HINT}"
        ) from None
    return mujoco


# ----------------------------------------------------------------- the model
def _floats(text: str | None, default: tuple[float, float, float]) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    return np.array([float(x) for x in text.split()], dtype=float)


def _fmt(x: np.ndarray) -> str:
    return " ".join(repr(float(c)) for c in x)


def _fix_joint(joint: etree._Element, position: float) -> None:
    """Turn a movable URDF joint into a fixed one at ``position`` [rad or m].

    The fixed joint's origin is the joint's origin composed with its motion
    at ``position``: a rotation about the (normalised) axis for a revolute or
    continuous joint, a translation along it for a prismatic joint.
    """
    kind = joint.get("type")
    origin = joint.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0))
    rpy = _floats(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0))
    axis_el = joint.find("axis")
    axis = _floats(None if axis_el is None else axis_el.get("xyz"), (1.0, 0.0, 0.0))
    axis = axis / np.linalg.norm(axis)
    R = pin.rpy.rpyToMatrix(rpy)
    if kind in ("revolute", "continuous"):
        R = R @ pin.exp3(position * axis)
    elif kind == "prismatic":
        xyz = xyz + R @ (position * axis)
    for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
        for child in joint.findall(tag):
            joint.remove(child)
    if origin is None:
        origin = etree.SubElement(joint, "origin")
    origin.set("xyz", _fmt(xyz))
    origin.set("rpy", _fmt(pin.rpy.matrixToRpy(R)))
    joint.set("type", "fixed")


def _inertia_in_link_frame(inertial: etree._Element) -> None:
    """Rewrite a link's ``<inertial>`` with ``rpy = 0``: the same tensor, in the link's axes.

    The inertia tensor [kg m^2] about the centre of mass is rotated from the
    ``<origin rpy>`` frame into the link frame (I' = R I R^T, exact to
    round-off). MuJoCo before 3.14 ignores the ``rpy`` of an ``<inertial>``
    (a link with one would get an unrotated tensor); every version reads a
    full tensor in the link frame correctly.
    """
    el = inertial.find("inertia")
    origin = inertial.find("origin")
    if el is None or origin is None or origin.get("rpy") is None:
        return
    R = pin.rpy.rpyToMatrix(_floats(origin.get("rpy"), (0.0, 0.0, 0.0)))
    if np.array_equal(R, np.eye(3)):
        return
    names = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    ixx, iyy, izz, ixy, ixz, iyz = (float(el.get(k, "0")) for k in names)
    inertia = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
    values = (
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    )
    for k, value in zip(names, values):
        el.set(k, repr(float(value)))
    origin.set("rpy", "0 0 0")


def mujoco_urdf(robot: Robot) -> str:
    """The robot's URDF as MuJoCo is given it: the same kinematics and inertias.

    ``<visual>`` and ``<collision>`` elements (and ``<gazebo>``,
    ``<transmission>``) are removed, so no mesh is loaded; the robot's locked
    joints become fixed joints at their lock positions; each link's inertia
    is written in the link's axes (``<inertial><origin rpy>`` folded into the
    tensor, which MuJoCo before 3.14 would ignore); a ``<mujoco>``
    element sets MuJoCo's URDF compiler so that it keeps every body and every
    inertia as written (``fusestatic="false"``, ``balanceinertia="false"``,
    ``inertiafromgeom="false"``, no mass or inertia bounds).

    Args:
        robot: the plant; its ``urdf_path`` is read.

    Returns:
        The URDF text.

    Raises:
        MujocoError: the file cannot be read, or a locked joint is not in it.
    """
    path = Path(robot.urdf_path)
    parser = etree.XMLParser(
        resolve_entities=False, no_network=True, load_dtd=False, remove_comments=True
    )
    try:
        root = etree.fromstring(path.read_bytes(), parser)
    except (OSError, etree.XMLSyntaxError) as exc:
        raise MujocoError(f"{path}: cannot be read for MuJoCo: {exc}") from None
    for el in list(root.iter("visual", "collision")):
        el.getparent().remove(el)
    for el in list(root.iter("gazebo", "transmission", "mujoco")):
        el.getparent().remove(el)
    for inertial in root.iter("inertial"):
        _inertia_in_link_frame(inertial)
    joints = {j.get("name"): j for j in root.findall("joint")}
    for name, position in robot._lock_positions.items():
        if name not in joints:
            raise MujocoError(
                f"{path}: the robot locks joint {name!r}, which the file does not have; "
                f"its joints are: {', '.join(joints)}"
            )
        _fix_joint(joints[name], float(position))
    mjc = etree.Element("mujoco")
    etree.SubElement(mjc, "compiler", _COMPILER)
    root.insert(0, mjc)
    return etree.tostring(root, encoding="unicode")


def mujoco_model(robot: Robot) -> Any:
    """The plant as a ``mujoco.MjModel``, set up as :class:`MujocoEngine` uses it.

    Fixed base; gravity ``(0, 0, -robot.gravity)`` [m/s^2]; armature the
    robot's own (``Robot.armature``, 0 unless loaded with one), joint
    damping, friction loss and stiffness 0; joint limits, actuator force
    limits, contacts, equality and all other constraints off; MuJoCo's
    automatic reset on a bad state off (a diverging run shows as NaN, which
    the simulation loop reports). The integrator is RK4 and the time step
    MuJoCo's default: :class:`MujocoEngine` sets both.

    Args:
        robot: the plant (a :class:`~ftc_pin.Robot`); its URDF is compiled by
            MuJoCo from :func:`mujoco_urdf`.

    Returns:
        A ``mujoco.MjModel`` whose hinge and slide joints are the robot's
        joints (by name; the order may differ).

    Raises:
        MujocoError: ``mujoco`` is not installed (the message says which extra
            to install), or MuJoCo cannot compile the URDF.
    """
    mj = _import_mujoco()
    text = mujoco_urdf(robot)
    try:
        model = mj.MjModel.from_xml_string(text)
    except ValueError as exc:
        raise MujocoError(f"{robot.urdf_path}: MuJoCo could not compile the URDF: {exc}") from None
    model.opt.gravity[:] = (0.0, 0.0, -float(robot.gravity))
    model.opt.integrator = mj.mjtIntegrator.mjINT_RK4
    model.dof_armature[:] = 0.0
    for jname, arm in zip(robot.joint_names, robot.armature):
        if arm:  # the rotor inertia the controller's model carries (load_robot(armature=))
            jid = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, jname)
            model.dof_armature[model.jnt_dofadr[jid]] = arm
    model.dof_damping[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    model.jnt_stiffness[:] = 0.0
    model.jnt_limited[:] = 0
    if hasattr(model, "jnt_actfrclimited"):
        model.jnt_actfrclimited[:] = 0
    bits = mj.mjtDisableBit
    flags = (
        bits.mjDSBL_CONSTRAINT
        | bits.mjDSBL_CONTACT
        | bits.mjDSBL_LIMIT
        | bits.mjDSBL_EQUALITY
        | bits.mjDSBL_FRICTIONLOSS
    )
    if hasattr(bits, "mjDSBL_AUTORESET"):
        flags |= bits.mjDSBL_AUTORESET
    model.opt.disableflags |= int(flags)
    return model
