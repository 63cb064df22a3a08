"""What makes a plant differ from the model: payloads, scaled or perturbed inertias, friction.

Frozen, validated, picklable descriptions; :func:`ftc_pin.plant.model.make_plant` applies them.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..exceptions import ArgumentError

__all__ = ["POINT_MASS_INERTIA", "Payload", "PlantChange"]


#: Rotational inertia [kg m^2] written on each principal axis of a payload given
#: with a zero inertia (a point mass): the URDF pre-check and MuJoCo refuse a
#: body with mass and no inertia. Its effect on H(q) is at most this value per entry.
POINT_MASS_INERTIA = 1e-9

_Vec3 = tuple[float, float, float]


# --------------------------------------------------------------------- checks
def _real(name: str, value: object, expected: str) -> float:
    """``value`` as a finite float, or :class:`ArgumentError` naming it."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ArgumentError(name, value, expected)
    x = float(value)
    if not math.isfinite(x):
        raise ArgumentError(name, value, expected)
    return x


def _positive(name: str, value: object, unit: str = "") -> float:
    expected = f"a finite number > 0{f' [{unit}]' if unit else ''}"
    x = _real(name, value, expected)
    if x <= 0.0:
        raise ArgumentError(name, value, expected)
    return x


def _nonnegative(name: str, value: object, unit: str = "") -> float:
    expected = f"a finite number >= 0{f' [{unit}]' if unit else ''}"
    x = _real(name, value, expected)
    if x < 0.0:
        raise ArgumentError(name, value, expected)
    return x


def _vector(name: str, value: object, n: int, unit: str) -> tuple[float, ...]:
    expected = f"{n} finite numbers [{unit}]"
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ArgumentError(name, value, expected)
    items = tuple(value)
    if len(items) != n:
        raise ArgumentError(name, value, expected)
    return tuple(_real(f"{name}[{i}]", v, expected) for i, v in enumerate(items))


def _inertia_matrix(ixx: float, iyy: float, izz: float, ixy: float, ixz: float, iyz: float):
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _check_inertia(name: str, inertia: tuple[float, ...]) -> None:
    """A zero tensor (point mass), or positive definite with the triangle inequality."""
    if not any(inertia):
        return
    eig = np.linalg.eigvalsh(_inertia_matrix(*inertia))
    scale = float(np.max(np.abs(eig)))
    a, b, c = eig
    if a <= 0.0:
        raise ArgumentError(
            name,
            inertia,
            "(ixx, iyy, izz, ixy, ixz, iyz) [kg m^2] of a positive definite tensor about the "
            f"centre of mass, or all zeros for a point mass (eigenvalues {eig.round(12)})",
        )
    if a + b < c - 1e-9 * scale:
        raise ArgumentError(
            name,
            inertia,
            "principal moments satisfying the triangle inequality (each at most the sum of the "
            f"other two); got {a:.4g}, {b:.4g}, {c:.4g} kg m^2",
        )


class _FrozenMap(Mapping):
    """A read-only, hashable, picklable ``{name: value}`` (values are floats or tuples)."""

    __slots__ = ("_d",)

    def __init__(self, items: Mapping | Iterable = ()) -> None:
        self._d = dict(items)

    def __getitem__(self, key: str) -> Any:
        return self._d[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._d.items())))

    def __repr__(self) -> str:
        return repr(self._d)

    def __reduce__(self):
        return (_FrozenMap, (self._d,))


def _names_map(name: str, value: object, check) -> _FrozenMap:
    if not isinstance(value, Mapping):
        raise ArgumentError(name, value, "a mapping {name: value}")
    out = {}
    for key, v in value.items():
        if not isinstance(key, str) or not key:
            raise ArgumentError(name, value, "a mapping whose keys are link or joint names (str)")
        out[key] = check(f"{name}[{key!r}]", v)
    return _FrozenMap(out)


def _float_or_map(name: str, value: object, check) -> float | _FrozenMap:
    if isinstance(value, Mapping):
        return _names_map(name, value, check)
    return check(name, value)


# -------------------------------------------------------------------- changes
@dataclass(frozen=True)
class Payload:
    """A rigid body welded to a link of the arm (a tool, a grasped object).

    It is written into the URDF as a new link, child of ``link`` through a
    fixed joint; Pinocchio merges it into the body of the joint that moves
    ``link``.

    Attributes:
        link: the URDF link it is attached to (any link, also a massless frame
            such as ``panda_hand_tcp``).
        mass: [kg], > 0.
        com: its centre of mass [m], in the frame of ``link``.
        inertia: (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2], about its centre of
            mass, in the axes of ``link``. All zeros (the default) is a point
            mass; it is written with :data:`POINT_MASS_INERTIA` on the diagonal.

    Raises:
        ArgumentError: a negative, zero or non-finite mass, a non-finite
            centre of mass, or an inertia that is not a valid tensor.
    """

    link: str
    mass: float
    com: _Vec3 = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not isinstance(self.link, str) or not self.link:
            raise ArgumentError("Payload.link", self.link, "a link name (str)")
        object.__setattr__(self, "mass", _positive("Payload.mass", self.mass, "kg"))
        object.__setattr__(self, "com", _vector("Payload.com", self.com, 3, "m"))
        inertia = _vector("Payload.inertia", self.inertia, 6, "kg m^2")
        _check_inertia("Payload.inertia", inertia)
        object.__setattr__(self, "inertia", inertia)

    def inertia_matrix(self) -> np.ndarray:
        """The 3x3 rotational inertia about the centre of mass as written [kg m^2]."""
        if not any(self.inertia):
            return np.eye(3) * POINT_MASS_INERTIA
        return _inertia_matrix(*self.inertia)


@dataclass(frozen=True)
class PlantChange:
    """How the true arm differs from the nominal robot. The default changes nothing.

    Link names are those of the URDF (``robot.model`` merges links welded by
    fixed joints; the names here are before that merge). Joint names are
    those of ``robot.joint_names``.

    Attributes:
        payloads: rigid bodies welded to links (see :class:`Payload`).
        mass_scale: factor [-] on the mass of every link (a float) or of the
            named links (a mapping ``{link: factor}``), > 0.
        com_offset: ``{link: (dx, dy, dz)}`` [m], added to the link's centre of
            mass, in the link's frame.
        inertia_scale: factor [-] on the rotational inertia about the centre of
            mass, of every link (a float) or of the named links, > 0.
        damping: viscous friction [N m s/rad] (``<dynamics damping>``) of every
            joint (a float) or of the named joints; ``None`` keeps the URDF's.
        coulomb: Coulomb friction [N m] (``<dynamics friction>``) of every
            joint or of the named joints; ``None`` keeps the URDF's.
        seed: seed of the random perturbations; the same seed always gives the
            same plant. Needed when a spread is not zero.
        mass_spread: each link's mass is multiplied by an independent factor
            drawn uniformly in [1 - mass_spread, 1 + mass_spread]; in [0, 1).
        com_spread: each link's centre of mass is shifted by a uniform draw in
            [-com_spread, com_spread]^3 [m], in the link's frame; >= 0.
        inertia_spread: each link's inertia is multiplied by an independent
            factor drawn uniformly in [1 - inertia_spread, 1 + inertia_spread];
            in [0, 1).

    Raises:
        ArgumentError: a negative, zero (scales) or non-finite value, a spread
            outside its range, or a spread without a seed; the message names
            the value.
    """

    payloads: tuple[Payload, ...] = ()
    mass_scale: float | Mapping[str, float] = 1.0
    com_offset: Mapping[str, _Vec3] = field(default_factory=_FrozenMap)
    inertia_scale: float | Mapping[str, float] = 1.0
    damping: float | Mapping[str, float] | None = None
    coulomb: float | Mapping[str, float] | None = None
    seed: int | None = None
    mass_spread: float = 0.0
    com_spread: float = 0.0
    inertia_spread: float = 0.0

    def __post_init__(self) -> None:
        setf = object.__setattr__
        payloads = self.payloads
        if isinstance(payloads, Payload):
            payloads = (payloads,)
        if isinstance(payloads, (str, bytes, Mapping)) or not isinstance(payloads, Iterable):
            raise ArgumentError("payloads", payloads, "a sequence of Payload")
        payloads = tuple(payloads)
        for i, p in enumerate(payloads):
            if not isinstance(p, Payload):
                raise ArgumentError(f"payloads[{i}]", p, "a Payload")
        setf(self, "payloads", payloads)

        def scale(name: str, v: object) -> float:
            return _positive(name, v)

        setf(self, "mass_scale", _float_or_map("mass_scale", self.mass_scale, scale))
        setf(self, "inertia_scale", _float_or_map("inertia_scale", self.inertia_scale, scale))
        setf(
            self,
            "com_offset",
            _names_map("com_offset", self.com_offset, lambda n, v: _vector(n, v, 3, "m")),
        )
        for name, unit in (("damping", "N m s/rad"), ("coulomb", "N m")):
            value = getattr(self, name)
            if value is not None:
                setf(
                    self,
                    name,
                    _float_or_map(name, value, lambda n, v, u=unit: _nonnegative(n, v, u)),
                )
        for name in ("mass_spread", "inertia_spread"):
            x = _real(name, getattr(self, name), "a finite number in [0, 1)")
            if not 0.0 <= x < 1.0:
                raise ArgumentError(name, getattr(self, name), "a finite number in [0, 1)")
            setf(self, name, x)
        setf(self, "com_spread", _nonnegative("com_spread", self.com_spread, "m"))
        seed = self.seed
        if seed is not None:
            if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral):
                raise ArgumentError("seed", seed, "an integer >= 0, or None")
            if int(seed) < 0:
                raise ArgumentError("seed", seed, "an integer >= 0, or None")
            setf(self, "seed", int(seed))
        elif self.mass_spread or self.com_spread or self.inertia_spread:
            raise ArgumentError(
                "seed",
                None,
                "an integer >= 0 when a spread is not zero (mass_spread="
                f"{self.mass_spread:g}, com_spread={self.com_spread:g}, "
                f"inertia_spread={self.inertia_spread:g})",
            )


# ------------------------------------------------------------- URDF rewriting
