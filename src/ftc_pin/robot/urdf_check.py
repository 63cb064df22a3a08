"""Pre-check of a URDF file before Pinocchio sees it.

Pinocchio's parser reports little more than "does not contain a valid URDF
model" and accepts physically impossible inertias. This module parses the file
with a hardened lxml parser (no entity expansion, no network, no DTD, a size
cap) and checks, element by element, what ftc_pin relies on. Every problem
raises :class:`~ftc_pin.exceptions.UrdfError` naming the file, the line, the
element and what was expected.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lxml import etree

from ..exceptions import UnsupportedJointError, UrdfError
from .urdf_links import (
    UrdfWarning,
    _check_geometry,
    _check_inertial,
    _check_origins,
    _floats,
)

__all__ = [
    "MAX_JOINTS",
    "MAX_LINKS",
    "MAX_URDF_BYTES",
    "SUPPORTED_JOINT_TYPES",
    "UrdfSummary",
    "UrdfWarning",
    "check_urdf",
]

#: Largest URDF file accepted [bytes]. Real arm descriptions are well under 1 MB.
MAX_URDF_BYTES = 20 * 1024 * 1024

#: Most movable (revolute, continuous, prismatic) joints accepted. An arm has 6-7, a
#: humanoid about 60; Pinocchio's model data grows so fast with the joint count that
#: 500 joints exhaust 8 GB in ``createData`` (a raw MemoryError), and more crash it.
MAX_JOINTS = 200

#: Most ``<link>`` elements accepted (fixed joints included): urdfdom and Pinocchio walk
#: the tree recursively, and a chain of about 4000 links crashes the process.
MAX_LINKS = 1000

#: Joint types ftc_pin simulates; ``fixed`` joints are merged by Pinocchio.
SUPPORTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")

_LIMITED_TYPES = ("revolute", "prismatic")
_MOVABLE_TYPES = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class UrdfSummary:
    """What the pre-check learned about a URDF file.

    Attributes:
        path: the file.
        robot_name: the ``<robot name>`` attribute.
        movable_joints: names of the revolute, continuous and prismatic joints,
            in file order.
        mesh_files: every ``<mesh filename>`` referenced, as written.
        xml: the URDF text (parsed once, handed to Pinocchio as a string).
        joint_lines: line of every ``<joint>`` element, by joint name.
        link_lines: line of every ``<link>`` element, by link name.
    """

    path: Path
    robot_name: str
    movable_joints: tuple[str, ...]
    mesh_files: tuple[str, ...]
    xml: str
    joint_lines: Mapping[str, int] = field(default_factory=dict)
    link_lines: Mapping[str, int] = field(default_factory=dict)


def _parser() -> etree.XMLParser:
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_comments=True,
        remove_pis=True,
    )


#: children the URDF allows once: urdfdom (and so Pinocchio) reads the first and drops
#: the others without a word, so a second <mass> or <limit> would be silently ignored
ONCE = {
    "link": ("inertial",),
    "inertial": ("origin", "mass", "inertia"),
    "joint": ("origin", "parent", "child", "axis", "limit", "dynamics", "mimic", "calibration",
              "safety_controller"),
}  # fmt: skip


def _check_once(path: Path, el: etree._Element, what: str) -> None:
    """Refuse a child that :data:`ONCE` allows once and ``el`` has twice (or more)."""
    for tag in ONCE[el.tag]:
        found = el.findall(tag)
        if len(found) > 1:
            raise UrdfError(
                path,
                f"has {len(found)} <{tag}> elements in one <{el.tag}>; the URDF allows one, and "
                f"urdfdom would use the first and drop the others silently: keep one",
                element=what,
                line=found[1].sourceline,
            )


def _check_joint(
    path: Path,
    joint: etree._Element,
    links: set[str],
    locked: frozenset[str],
    mimics: tuple[str, ...] = (),
) -> tuple[str, str]:
    name = joint.get("name")
    if not name:
        raise UrdfError(path, "has no name attribute", element="<joint>", line=joint.sourceline)
    what = f"joint {name!r}"
    _check_once(path, joint, what)
    jtype = joint.get("type")
    if jtype not in SUPPORTED_JOINT_TYPES:
        raise UnsupportedJointError(
            path,
            f"type {jtype!r} is not supported; ftc_pin handles fixed-base arms with "
            f"joint types {', '.join(SUPPORTED_JOINT_TYPES)}",
            element=what,
            line=joint.sourceline,
        )
    if joint.find("mimic") is not None and name not in locked:
        raise UnsupportedJointError(
            path,
            "<mimic> joints are not supported (each joint must be actuated on its own); "
            "remove the <mimic> element or lock the joint with locked_joints="
            + repr([m for m in mimics if m not in locked] or [name]),
            element=what,
            line=joint.find("mimic").sourceline,
        )
    mimic = joint.find("mimic")
    if mimic is not None:
        if not mimic.get("joint"):
            raise UrdfError(
                path,
                "<mimic> has no joint attribute; expected <mimic joint=...>",
                element=what,
                line=mimic.sourceline,
            )
        for attr in ("multiplier", "offset"):
            _floats(path, mimic, attr, 1, what + " <mimic>", np.zeros(1))
    safety = joint.find("safety_controller")
    if safety is not None:
        _floats(path, safety, "k_velocity", 1, what + " <safety_controller>")
        for attr in ("soft_lower_limit", "soft_upper_limit", "k_position"):
            _floats(path, safety, attr, 1, what + " <safety_controller>", np.zeros(1))
    calibration = joint.find("calibration")
    if calibration is not None:
        for attr in ("rising", "falling"):
            _floats(path, calibration, attr, 1, what + " <calibration>", np.zeros(1))
    for tag in ("parent", "child"):
        el = joint.find(tag)
        if el is None or not el.get("link"):
            raise UrdfError(path, f"has no <{tag} link=...>", element=what, line=joint.sourceline)
        if el.get("link") not in links:
            raise UrdfError(
                path,
                f"<{tag} link={el.get('link')!r}> names a link that is not defined",
                element=what,
                line=el.sourceline,
            )
    _check_origins(path, joint, what)
    limit = joint.find("limit")
    if jtype in _LIMITED_TYPES:
        if limit is None:
            raise UrdfError(
                path,
                f"a {jtype} joint needs <limit lower=... upper=... effort=... velocity=...>; "
                "use type 'continuous' for an unlimited revolute joint",
                element=what,
                line=joint.sourceline,
            )
        for attr in ("effort", "velocity"):
            (val,) = _floats(path, limit, attr, 1, what + " <limit>")
            if val < 0.0:
                raise UrdfError(
                    path,
                    f"<limit {attr}={val:g}>: expected a value >= 0 (0 means not given)",
                    element=what,
                    line=limit.sourceline,
                )
        (lo,) = _floats(path, limit, "lower", 1, what + " <limit>", np.zeros(1))
        (hi,) = _floats(path, limit, "upper", 1, what + " <limit>", np.zeros(1))
        if not lo < hi:
            absent = [a for a in ("lower", "upper") if limit.get(a) is None]
            raise UrdfError(
                path,
                f"<limit lower={lo:g} upper={hi:g}>: expected lower < upper"
                + (
                    f" ({' and '.join(absent)} absent, which URDF reads as 0; use type "
                    "'continuous' for an unlimited revolute joint)"
                    if absent
                    else ""
                ),
                element=what,
                line=limit.sourceline,
            )
    elif limit is not None and jtype == "continuous":
        for attr in ("effort", "velocity"):
            (val,) = _floats(path, limit, attr, 1, what + " <limit>", np.zeros(1))
            if val < 0.0:
                raise UrdfError(
                    path,
                    f"<limit {attr}={val:g}>: expected a value >= 0 (0 means not given)",
                    element=what,
                    line=limit.sourceline,
                )
    if jtype != "fixed":
        axis = joint.find("axis")
        if axis is not None:
            vec = _floats(path, axis, "xyz", 3, what + " <axis>")
            if np.linalg.norm(vec) < 1e-12:
                raise UrdfError(
                    path, "<axis xyz> is the zero vector", element=what, line=axis.sourceline
                )
        dyn = joint.find("dynamics")
        if dyn is not None:
            for attr in ("damping", "friction"):
                if dyn.get(attr) is not None:
                    (val,) = _floats(path, dyn, attr, 1, what + " <dynamics>")
                    if val < 0.0:
                        raise UrdfError(
                            path,
                            f"<dynamics {attr}={val:g}>: expected a value >= 0",
                            element=what,
                            line=dyn.sourceline,
                        )
    return name, jtype


def check_urdf(path: str | Path, locked: Iterable[str] = ()) -> UrdfSummary:
    """Parse and check a URDF file; raise :class:`UrdfError` on the first problem.

    Args:
        path: the ``.urdf`` file.
        locked: names of joints that will be locked; a ``<mimic>`` is accepted on them.

    Returns:
        A :class:`UrdfSummary`.

    Raises:
        UrdfError: the file is missing, too large, not well-formed XML, not a
            URDF, has more than :data:`MAX_JOINTS` movable joints or
            :data:`MAX_LINKS` links (checked before Pinocchio builds anything, even
            for joints that will be locked), or has an element that is invalid (a
            number urdfdom cannot read, such as ``" 2.6 "``, included; see the message).
        UnsupportedJointError: a joint type other than revolute, continuous,
            prismatic or fixed, or a ``<mimic>`` joint.
    """
    path = Path(path)
    if not path.exists():
        raise UrdfError(path, "file does not exist")
    if not path.is_file():
        raise UrdfError(path, "is not a file")
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise UrdfError(
            path, f"file is {size} bytes; URDF files larger than {MAX_URDF_BYTES} are refused"
        )
    if size == 0:
        raise UrdfError(path, "file is empty; expected a <robot> XML document")
    try:
        tree = etree.parse(str(path), _parser())
    except etree.XMLSyntaxError as exc:
        line = exc.lineno if exc.lineno else None
        raise UrdfError(path, f"not well-formed XML: {exc.msg}", line=line) from None
    docinfo = tree.docinfo
    if docinfo.internalDTD is not None or docinfo.doctype:
        raise UrdfError(
            path, "has a <!DOCTYPE> declaration; URDF files must not declare DTDs or entities"
        )
    root = tree.getroot()
    if root.tag != "robot":
        raise UrdfError(
            path, f"root element is <{root.tag}>; expected <robot>", line=root.sourceline
        )
    for el in root.iter():
        if isinstance(el, etree._Entity):
            raise UrdfError(path, "uses an XML entity; expected plain URDF", line=el.sourceline)
    robot_name = root.get("name") or ""
    if not robot_name.strip():  # urdfdom refuses it with C++ text on stderr
        raise UrdfError(
            path,
            'has no name attribute; expected <robot name="...">',
            element="<robot>",
            line=root.sourceline,
        )

    links: set[str] = set()
    link_lines: dict[str, int] = {}
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise UrdfError(path, "has no name attribute", element="<link>", line=link.sourceline)
        if name in links:
            raise UrdfError(
                path, "is defined twice", element=f"link {name!r}", line=link.sourceline
            )
        links.add(name)
        link_lines[name] = link.sourceline
        _check_once(path, link, f"link {name!r}")
        for inertial in link.findall("inertial"):
            _check_once(path, inertial, f"link {name!r}")
    if not links:
        raise UrdfError(path, "has no <link>; expected at least one", line=root.sourceline)
    n_movable = sum(j.get("type") in _MOVABLE_TYPES for j in root.findall("joint"))
    if n_movable > MAX_JOINTS:
        raise UrdfError(
            path,
            f"has {n_movable} movable joints; at most {MAX_JOINTS} are accepted "
            "(ftc_pin.robot.urdf_check.MAX_JOINTS): an arm has 6-7, a humanoid about 60, "
            "and Pinocchio's data for hundreds of joints does not fit in memory",
        )
    if len(links) > MAX_LINKS:
        raise UrdfError(
            path,
            f"has {len(links)} links; at most {MAX_LINKS} are accepted "
            "(ftc_pin.robot.urdf_check.MAX_LINKS), since Pinocchio walks the tree recursively",
        )

    locked = frozenset(locked)
    movable: list[str] = []
    seen: set[str] = set()
    children: dict[str, str] = {}
    parents: dict[str, tuple[str, str]] = {}
    joint_lines: dict[str, int] = {}
    moving_links: set[str] = set()
    mimics = tuple(j.get("name", "") for j in root.findall("joint") if j.find("mimic") is not None)
    for joint in root.findall("joint"):
        name, jtype = _check_joint(path, joint, links, locked, mimics)
        joint_lines.setdefault(name, joint.sourceline)
        if name in seen:
            raise UrdfError(
                path, "is defined twice", element=f"joint {name!r}", line=joint.sourceline
            )
        seen.add(name)
        child = joint.find("child").get("link")
        if child in children:
            raise UrdfError(
                path,
                f"link {child!r} is already the child of joint {children[child]!r}; "
                "a URDF must be a tree",
                element=f"joint {name!r}",
                line=joint.sourceline,
            )
        children[child] = name
        parents[child] = (name, joint.find("parent").get("link"))
        if jtype != "fixed":
            movable.append(name)
            if name not in locked:
                moving_links.add(child)
    roots = links - set(children)
    if len(roots) != 1:
        raise UrdfError(
            path,
            f"expected exactly one root link, found {len(roots)}: {', '.join(sorted(roots))}",
        )
    if not movable:
        raise UrdfError(
            path,
            "has no movable joint (revolute, continuous or prismatic); nothing to control",
        )
    # every link reaches the root; links welded to it by fixed (or locked) joints are
    # fixed to the world
    grounded: set[str] = set()
    for lname in sorted(links):
        cur, seen_links, welded = lname, {lname}, True
        while cur in parents:
            welded = welded and cur not in moving_links
            jname, cur = parents[cur]
            if cur in seen_links:
                raise UrdfError(
                    path,
                    f"the joints form a loop through link {cur!r}; a URDF must be a tree",
                    element=f"joint {jname!r}",
                    line=joint_lines.get(jname),
                )
            seen_links.add(cur)
        if welded:
            grounded.add(lname)
    for link in root.findall("link"):
        lname = link.get("name")
        _check_inertial(path, link, lname, lname in moving_links, lname in grounded)
        _check_geometry(path, link, lname)
    meshes = tuple(m.get("filename", "") for m in root.iter("mesh"))
    xml = etree.tostring(root, encoding="unicode")
    return UrdfSummary(
        path, robot_name, tuple(movable), meshes, xml, dict(joint_lines), dict(link_lines)
    )
