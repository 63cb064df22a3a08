"""Checks of the numbers in a URDF and of each link's <inertial>, <visual> and <collision>.

Used by :func:`ftc_pin.robot.urdf_check.check_urdf`; every problem raises
:class:`~ftc_pin.exceptions.UrdfError` naming the file, the line, the element
and what was expected, and every suspicious value warns with a
:class:`UrdfWarning` naming the same.
"""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path

import numpy as np
from lxml import etree

from ..exceptions import UrdfError

__all__ = ["UrdfWarning", "caller_stacklevel"]

#: Relative tolerance on principal moments (URDFs print inertias with ~6 digits).
_INERTIA_RTOL = 1e-6


class UrdfWarning(UserWarning):
    """A URDF that loads but holds something suspicious; the message names file and line."""


#: a number as urdfdom's ``strToDouble`` (a C++ stream in the classic locale) reads it
#: whole: optional sign, digits with an optional point, optional exponent. Python's
#: ``float`` also takes "1_0", "nan", "inf" and trailing whitespace; urdfdom does not.
_URDFDOM_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: what a C++ stream skips before a number
_CPP_SPACE = " \t\n\r\v\f"


def _floats(
    path: Path,
    el: etree._Element,
    attr: str,
    n: int,
    what: str,
    default: np.ndarray | None = None,
) -> np.ndarray:
    """``n`` finite numbers from ``el.get(attr)``; ``default`` when the attribute is absent.

    Each number must be one urdfdom reads (:data:`_URDFDOM_NUMBER`): urdfdom
    drops an element whose number it cannot read (a mass, a limit) with a C++
    message on stderr, and the model would load without it, silently wrong.
    """
    raw = el.get(attr)
    if raw is None:
        if default is not None:
            return default
        raise UrdfError(path, f"missing attribute {attr!r}", element=what, line=el.sourceline)
    try:
        vals = np.array([float(x) for x in raw.split()], dtype=float)
    except ValueError:
        raise UrdfError(
            path,
            f"attribute {attr}={raw!r} is not {n} number(s); expected {n} finite number(s)",
            element=what,
            line=el.sourceline,
        ) from None
    if vals.size != n or not np.all(np.isfinite(vals)):
        raise UrdfError(
            path,
            f"attribute {attr}={raw!r}: expected {n} finite number(s)",
            element=what,
            line=el.sourceline,
        )
    # urdfdom reads one number with strToDouble (leading whitespace skipped, nothing after
    # it), and a vector by splitting on single spaces and reading each piece so
    pieces = [raw] if n == 1 else [x for x in raw.split(" ") if x]
    for piece in pieces:
        if not _URDFDOM_NUMBER.fullmatch(piece.lstrip(_CPP_SPACE)):
            why = (
                "has whitespace after the number"
                if piece.rstrip(_CPP_SPACE) != piece and n == 1
                else "is not a decimal number urdfdom can read"
            )
            raise UrdfError(
                path,
                f"attribute {attr}={raw!r} {why} (urdfdom would drop the element, loading "
                f"the model without it, or refuse the file); expected {n} finite decimal "
                f"number(s) such as "
                f"{' '.join(['1.5'] * n)!r}",
                element=what,
                line=el.sourceline,
            )
    return vals


_ZERO3 = np.zeros(3)


def _check_origins(path: Path, parent: etree._Element, what: str) -> None:
    """Every direct ``<origin xyz rpy>`` child of ``parent`` holds finite numbers."""
    for origin in parent.findall("origin"):
        _floats(path, origin, "xyz", 3, what + " <origin>", _ZERO3)
        _floats(path, origin, "rpy", 3, what + " <origin>", _ZERO3)


_SHAPES = {
    "box": (("size", 3),),
    "cylinder": (("radius", 1), ("length", 1)),
    "sphere": (("radius", 1),),
    "mesh": (),
}


def _check_geometry(path: Path, link: etree._Element, name: str) -> None:
    """``<visual>`` and ``<collision>``: finite origins, one known shape with finite sizes.

    urdfdom drops a visual it cannot parse (with a C++ message on stderr and
    no line number); the pre-check refuses it instead.
    """
    for tag in ("visual", "collision"):
        for el in link.findall(tag):
            what = f"link {name!r} <{tag}>"
            _check_origins(path, el, what)
            geometry = el.find("geometry")
            if geometry is None:
                raise UrdfError(
                    path, "has no <geometry>; expected one", element=what, line=el.sourceline
                )
            shapes = [c for c in geometry if isinstance(c.tag, str)]
            if len(shapes) == 1 and shapes[0].tag == "capsule":
                _warn(
                    path,
                    shapes[0].sourceline,
                    what,
                    "<capsule> is not read by Pinocchio's URDF parser; this geometry will "
                    "not be shown (a <cylinder> with <collision_checking><capsule> is)",
                )
                continue
            if len(shapes) != 1 or shapes[0].tag not in _SHAPES:
                found = ", ".join(f"<{c.tag}>" for c in shapes) or "nothing"
                raise UrdfError(
                    path,
                    f"<geometry> holds {found}; expected exactly one of "
                    + ", ".join(f"<{k}>" for k in _SHAPES),
                    element=what,
                    line=geometry.sourceline,
                )
            shape = shapes[0]
            swhat = f"{what} <{shape.tag}>"
            for attr, n in _SHAPES[shape.tag]:
                vals = _floats(path, shape, attr, n, swhat)
                if np.any(vals < 0.0):
                    raise UrdfError(
                        path,
                        f"attribute {attr}={shape.get(attr)!r}: expected sizes >= 0 [m]",
                        element=swhat,
                        line=shape.sourceline,
                    )
            if shape.tag == "mesh":
                if not shape.get("filename"):
                    raise UrdfError(
                        path,
                        "has no filename attribute; expected <mesh filename=...>",
                        element=swhat,
                        line=shape.sourceline,
                    )
                _floats(path, shape, "scale", 3, swhat, np.ones(3))
            for color in el.iterfind("material/color"):
                _floats(path, color, "rgba", 4, f"{what} <material> <color>")


def caller_stacklevel() -> int:
    """``stacklevel`` for :func:`warnings.warn` that points at the first caller outside
    ``ftc_pin.robot`` (the user's ``load_robot`` line), however deep the warning is raised."""
    here = str(Path(__file__).parent)
    frame = sys._getframe(1)
    level = 1
    while frame is not None and frame.f_code.co_filename.startswith(here):
        frame = frame.f_back
        level += 1
    return level


def _warn(path: Path, line: int | None, element: str, message: str) -> None:
    where = str(path) if line is None else f"{path}:{line}"
    warnings.warn(f"{where}: {element}: {message}", UrdfWarning, stacklevel=caller_stacklevel())


def _check_inertial(
    path: Path, link: etree._Element, name: str, moving: bool, grounded: bool
) -> None:
    """Refuse what no body can have; warn about a degenerate inertia on a moving link.

    Physically valid: mass >= 0, and a positive semi-definite inertia whose
    principal moments satisfy the triangle inequality (a point mass and a thin
    rod are limits of real bodies). A link welded by a fixed (or locked) joint
    is merged into its parent body, so its own degenerate inertia is silent;
    whether the whole model can be simulated is checked on the mass matrix at
    load time. A link welded to the fixed base (``grounded``) never enters the
    dynamics: a physically impossible inertia there is a warning, not an error.

    Args:
        moving: the link is the child of a movable (not locked) joint.
        grounded: the link is the root or welded to it by fixed (or locked) joints.
    """
    inertial = link.find("inertial")
    if inertial is None:
        return
    what = f"link {name!r} <inertial>"
    _check_origins(path, inertial, what)
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise UrdfError(path, "has no <mass>", element=what, line=inertial.sourceline)
    (mass,) = _floats(path, mass_el, "value", 1, what + " <mass>")

    def impossible(problem: str, element: str, line: int) -> None:
        if not grounded:
            raise UrdfError(path, problem, element=element, line=line)
        _warn(
            path,
            line,
            element,
            f"{problem}; ignored, because this link is welded to the fixed base and "
            "does not enter the dynamics",
        )

    if mass < 0.0:
        impossible(
            f"mass is {mass:g} kg; expected a mass >= 0", what + " <mass>", mass_el.sourceline
        )
        return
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
    iwhat = what + " <inertia>"
    line = inertia_el.sourceline
    if not np.any(inertia):
        if mass > 0.0 and moving:
            _warn(
                path,
                line,
                iwhat,
                f"a point mass ({mass:g} kg, zero inertia) on a moving link; accepted, "
                "but check that the URDF means it",
            )
        return
    eig = np.linalg.eigvalsh(inertia)
    scale = float(np.max(np.abs(eig)))
    tol = _INERTIA_RTOL * scale
    shown = np.array2string(eig, precision=4)
    a, b, c = eig
    if a < -tol:
        impossible(
            f"inertia is not positive semi-definite (principal moments {shown} kg m^2); "
            "expected every principal moment >= 0",
            iwhat,
            line,
        )
    elif a + b < c - tol:
        impossible(
            f"principal moments {a:.4g}, {b:.4g}, {c:.4g} kg m^2 violate the triangle "
            "inequality; expected each moment to be at most the sum of the other two",
            iwhat,
            line,
        )
    elif mass == 0.0 and moving:
        _warn(
            path,
            line,
            iwhat,
            f"rotational inertia (principal moments {shown} kg m^2) but zero mass; "
            "accepted as a massless rotor, but no real body has it",
        )
    elif a <= tol and moving:
        _warn(
            path,
            line,
            iwhat,
            f"singular inertia (principal moments {shown} kg m^2: a thin rod) on a "
            "moving link; accepted, but check that the URDF means it",
        )
