"""Pre-check of a URDF file before Pinocchio sees it.

Pinocchio's parser reports little more than "does not contain a valid URDF
model" and accepts physically impossible inertias. This module parses the file
with a hardened lxml parser (no entity expansion, no network, no DTD, a size
cap) and checks, element by element, what ftc_pin relies on. Every problem
raises :class:`~ftc_pin.exceptions.UrdfError` naming the file, the line, the
element and what was expected.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from ..exceptions import UnsupportedJointError, UrdfError

__all__ = ["MAX_URDF_BYTES", "SUPPORTED_JOINT_TYPES", "UrdfSummary", "check_urdf"]

#: Largest URDF file accepted [bytes]. Real arm descriptions are well under 1 MB.
MAX_URDF_BYTES = 20 * 1024 * 1024

#: Joint types ftc_pin simulates; ``fixed`` joints are merged by Pinocchio.
SUPPORTED_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")

_LIMITED_TYPES = ("revolute", "prismatic")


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
    """

    path: Path
    robot_name: str
    movable_joints: tuple[str, ...]
    mesh_files: tuple[str, ...]
    xml: str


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


def _floats(path: Path, el: etree._Element, attr: str, n: int, what: str) -> np.ndarray:
    raw = el.get(attr)
    if raw is None:
        raise UrdfError(path, f"missing attribute {attr!r}", element=what, line=el.sourceline)
    try:
        vals = np.array([float(x) for x in raw.split()], dtype=float)
    except ValueError:
        raise UrdfError(
            path, f"attribute {attr}={raw!r} is not {n} number(s)", element=what, line=el.sourceline
        ) from None
    if vals.size != n or not np.all(np.isfinite(vals)):
        raise UrdfError(
            path,
            f"attribute {attr}={raw!r} must be {n} finite number(s)",
            element=what,
            line=el.sourceline,
        )
    return vals


def _check_inertial(path: Path, link: etree._Element, name: str) -> None:
    inertial = link.find("inertial")
    if inertial is None:
        return
    what = f"link {name!r} <inertial>"
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise UrdfError(path, "has no <mass>", element=what, line=inertial.sourceline)
    (mass,) = _floats(path, mass_el, "value", 1, what + " <mass>")
    if mass < 0.0:
        raise UrdfError(
            path,
            f"mass is {mass:g} kg; expected a mass >= 0",
            element=what + " <mass>",
            line=mass_el.sourceline,
        )
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        if mass > 0.0:
            raise UrdfError(
                path, "has a mass but no <inertia>", element=what, line=inertial.sourceline
            )
        return
    vals = {
        k: _floats(path, inertia_el, k, 1, what + " <inertia>")[0]
        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    }
    inertia = np.array(
        [
            [vals["ixx"], vals["ixy"], vals["ixz"]],
            [vals["ixy"], vals["iyy"], vals["iyz"]],
            [vals["ixz"], vals["iyz"], vals["izz"]],
        ]
    )
    if mass == 0.0 and not np.any(inertia):
        return
    eig = np.linalg.eigvalsh(inertia)
    scale = max(float(np.max(np.abs(eig))), 1e-300)
    if mass > 0.0 and eig[0] <= 0.0 or eig[0] < -1e-12 * scale:
        raise UrdfError(
            path,
            f"inertia is not positive definite (eigenvalues {np.array2string(eig, precision=4)} "
            "kg m^2); expected all eigenvalues > 0"
            + (
                " (a point mass needs a small positive inertia, e.g. 1e-9 on the diagonal)"
                if not np.any(inertia)
                else ""
            ),
            element=what + " <inertia>",
            line=inertia_el.sourceline,
        )
    tol = 1e-9 * scale
    a, b, c = eig
    if a + b < c - tol:
        raise UrdfError(
            path,
            f"principal moments {a:.4g}, {b:.4g}, {c:.4g} kg m^2 violate the triangle "
            "inequality (each moment must be at most the sum of the other two)",
            element=what + " <inertia>",
            line=inertia_el.sourceline,
        )


def _check_joint(
    path: Path, joint: etree._Element, links: set[str], locked: frozenset[str]
) -> tuple[str, str]:
    name = joint.get("name")
    if not name:
        raise UrdfError(path, "has no name attribute", element="<joint>", line=joint.sourceline)
    what = f"joint {name!r}"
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
            "remove the <mimic> element or lock the joint with locked_joints=",
            element=what,
            line=joint.find("mimic").sourceline,
        )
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
    if jtype in _LIMITED_TYPES:
        limit = joint.find("limit")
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
        lo = float(limit.get("lower", "0"))
        hi = float(limit.get("upper", "0"))
        if not lo < hi:
            raise UrdfError(
                path,
                f"<limit lower={lo:g} upper={hi:g}>: expected lower < upper",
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
            URDF, or has an element that is invalid (see the message).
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
    robot_name = root.get("name") or path.stem

    links: set[str] = set()
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise UrdfError(path, "has no name attribute", element="<link>", line=link.sourceline)
        if name in links:
            raise UrdfError(
                path, "is defined twice", element=f"link {name!r}", line=link.sourceline
            )
        links.add(name)
    if not links:
        raise UrdfError(path, "has no <link>; expected at least one", line=root.sourceline)
    for link in root.findall("link"):
        _check_inertial(path, link, link.get("name"))

    movable: list[str] = []
    seen: set[str] = set()
    children: dict[str, str] = {}
    for joint in root.findall("joint"):
        name, jtype = _check_joint(path, joint, links, frozenset(locked))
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
        if jtype != "fixed":
            movable.append(name)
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
    meshes = tuple(m.get("filename", "") for m in root.iter("mesh"))
    xml = etree.tostring(root, encoding="unicode")
    return UrdfSummary(path, robot_name, tuple(movable), meshes, xml)


def warn_missing_meshes(summary: UrdfSummary, package_dirs: list[str]) -> list[str]:
    """Warn (once per file) about mesh files that cannot be found; return them.

    Meshes matter only to a viewer: dynamics load without them.
    """
    missing = []
    for fname in dict.fromkeys(summary.mesh_files):
        if not _resolve_mesh(fname, summary.path.parent, package_dirs):
            missing.append(fname)
    if missing:
        shown = ", ".join(missing[:3]) + (" ..." if len(missing) > 3 else "")
        warnings.warn(
            f"{summary.path}: {len(missing)} mesh file(s) not found ({shown}); "
            "dynamics are unaffected, but a viewer will not show those links",
            stacklevel=3,
        )
    return missing


def _resolve_mesh(fname: str, base: Path, package_dirs: list[str]) -> bool:
    if fname.startswith("package://"):
        rel = fname[len("package://") :]
        return any((Path(d) / rel).exists() for d in package_dirs) or any(
            (Path(d) / rel.split("/", 1)[-1]).exists() for d in package_dirs
        )
    if fname.startswith("file://"):
        fname = fname[len("file://") :]
    p = Path(fname)
    return (p if p.is_absolute() else base / p).exists()
