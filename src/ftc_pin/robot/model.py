"""Robot model: a URDF loaded into Pinocchio, with the dynamics terms the
controllers and the plant need.

All dynamics are computed by Pinocchio (CRBA, ``computeCoriolisMatrix``,
RNEA, ABA); nothing here is hand-written for a particular arm.

Joint vectors in ftc_pin have one entry per degree of freedom (size
``robot.nv``). For revolute and prismatic joints this is Pinocchio's own
configuration; a continuous joint, which Pinocchio stores as (cos, sin), is
represented by its angle and converted by :meth:`Robot.configuration`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import ArgumentError, DimensionError, JointNotFoundError, NonFiniteError
from .urdf_check import UrdfSummary

__all__ = ["Robot", "model_difference"]

_CONTINUOUS_SHORTNAMES = (
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
)


def _real_array(name: str, x: object, expected: str) -> np.ndarray:
    """``x`` as a float array; refuse strings, bools, complex numbers, ``None`` and objects."""
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError):  # ragged nesting
        raise ArgumentError(name, x, expected) from None
    if raw.dtype.kind in "iuf":
        return raw.astype(float)
    if raw.dtype.kind == "O":  # e.g. Fraction or Decimal convert; None does not
        try:
            if not any(isinstance(v, (bool, np.bool_, str, bytes)) for v in raw.flat):
                return np.array([float(v) for v in raw.flat], dtype=float).reshape(raw.shape)
        except (TypeError, ValueError):
            pass
    raise ArgumentError(name, x, expected)


class Robot:
    """A fixed-base arm loaded into Pinocchio.

    Create one with :func:`load_robot`. The object owns a ``pin.Data`` used by
    its methods; it is not thread-safe (create one robot per thread/process).

    Attributes:
        model: the Pinocchio model (after locking joints).
        data: the Pinocchio data used by this object's methods.
        name: robot name (``<robot name>`` or the preset name).
        urdf_path: the URDF file loaded.
        package_dirs: folders used to resolve ``package://`` mesh URIs.
        joint_names: names of the movable joints, in Pinocchio's order.
        nq: size of Pinocchio's configuration vector.
        nv: number of degrees of freedom; every ftc_pin joint vector has this size.
        effort_limit: [N m or N] per joint, from ``<limit effort>``.
        velocity_limit: [rad/s or m/s] per joint, from ``<limit velocity>``.
        lower_position_limit, upper_position_limit: [rad or m] per joint
            (``-inf``/``+inf`` for continuous joints).
        damping: viscous friction coefficient per joint [N m s/rad], from
            ``<dynamics damping>`` (0 when absent).
        coulomb_friction: Coulomb friction per joint [N m], from
            ``<dynamics friction>`` (0 when absent).
        armature: rotor inertia per joint [kg m^2] (``load_robot(armature=)``; 0 by default).
        gravity: magnitude of gravity along -z [m/s^2].
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        urdf_path: Path,
        package_dirs: Sequence[str],
        summary: UrdfSummary | None = None,
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.name = name
        self.urdf_path = urdf_path
        self.package_dirs = tuple(package_dirs)
        self._summary = summary
        self._lock_positions: dict[str, float] = {}
        self._mesh_paths: dict[str, Path | None] | None = None
        joints = list(model.joints)[1:]
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        self.nq = int(model.nq)
        self.nv = int(model.nv)
        self._continuous = [
            (j.idx_q, j.idx_v) for j in joints if j.shortname() in _CONTINUOUS_SHORTNAMES
        ]
        # Pinocchio q index of every non-continuous dof, and the dof it comes from
        self._plain_idx = np.array(
            [
                (j.idx_q + k, j.idx_v + k)
                for j in joints
                if j.shortname() not in _CONTINUOUS_SHORTNAMES
                for k in range(j.nv)
            ],
            dtype=int,
        ).reshape(-1, 2)
        # per-dof index into Pinocchio's q for the limits (continuous joints: none)
        lower = np.full(self.nv, -np.inf)
        upper = np.full(self.nv, np.inf)
        for j in joints:
            if j.shortname() in _CONTINUOUS_SHORTNAMES:
                continue
            for k in range(j.nv):
                lower[j.idx_v + k] = model.lowerPositionLimit[j.idx_q + k]
                upper[j.idx_v + k] = model.upperPositionLimit[j.idx_q + k]
        self.lower_position_limit = lower
        self.upper_position_limit = upper
        # URDF writes 0 for "not given"; ftc_pin reads that as unlimited
        self.effort_limit = np.array(model.effortLimit, dtype=float).copy()
        self.effort_limit[self.effort_limit <= 0.0] = np.inf
        self.velocity_limit = np.array(model.velocityLimit, dtype=float).copy()
        self.velocity_limit[self.velocity_limit <= 0.0] = np.inf
        self.damping = np.array(model.damping, dtype=float).copy()
        self.armature = np.array(model.armature, dtype=float).copy()
        self.coulomb_friction = np.array(model.friction, dtype=float).copy()
        self.has_friction = bool(np.any(self.damping) or np.any(self.coulomb_friction))
        self.gravity = float(-model.gravity.linear[2])
        for arr in (
            self.lower_position_limit,
            self.upper_position_limit,
            self.effort_limit,
            self.velocity_limit,
            self.damping,
            self.coulomb_friction,
        ):
            arr.setflags(write=False)

    # ------------------------------------------------------------------ helpers
    def __reduce__(self):
        """Pickle as the arguments of :func:`load_robot` (for process pools)."""
        recipe = getattr(self, "_recipe", None)
        if recipe is None:
            raise TypeError("only robots made by load_robot can be pickled")
        return recipe

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.nv}, joints={list(self.joint_names)})"

    def joint_index(self, joint: int | str) -> int:
        """Index (into a joint vector) of a joint given by name or index.

        Raises:
            JointNotFoundError: no such joint, or neither a name (``str``) nor
                an index (``int``; a ``bool`` is refused); the message lists
                the valid names.
        """
        if isinstance(joint, (int, np.integer)) and not isinstance(joint, (bool, np.bool_)):
            if 0 <= int(joint) < self.nv:
                return int(joint)
            raise JointNotFoundError(joint, self.joint_names, f"index must be in [0, {self.nv})")
        if isinstance(joint, str):
            try:
                return self.joint_names.index(joint)
            except ValueError:
                raise JointNotFoundError(joint, self.joint_names, f"robot {self.name!r}") from None
        raise JointNotFoundError(
            joint,
            self.joint_names,
            f"got a {type(joint).__name__}; expected a joint name (str) or an index (int) "
            f"in [0, {self.nv})",
        )

    def check_vector(self, name: str, x: object) -> np.ndarray:
        """Return ``x`` as a float vector of size ``nv``; raise on a bad type, size or NaN.

        Raises:
            ArgumentError: ``x`` is not made of real numbers (strings, bools,
                complex numbers, ``None``, objects).
            DimensionError: ``x`` does not have one entry per joint.
            NonFiniteError: an entry is NaN or infinite (the message names the joint).
        """
        expected = (
            f"a vector of {self.nv} real numbers, one per joint ({', '.join(self.joint_names)})"
        )
        if isinstance(x, np.ndarray) and x.dtype.kind == "f":  # the fast, common case
            arr = np.asarray(x, dtype=float)
        else:
            arr = _real_array(name, x, expected)
        if arr.shape != (self.nv,):
            raise DimensionError(name, arr.shape, (self.nv,))
        if not np.all(np.isfinite(arr)):
            i = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise NonFiniteError(name, i, float(arr[i]), self.joint_names[i])
        return arr

    def check_within_limits(self, name: str, q: object) -> list[str]:
        """Messages for the joints of ``q`` outside their position limits (empty when none).

        Continuous joints have no limits. ``q`` is checked with
        :meth:`check_vector` first (so a bad size or NaN raises).

        Example:
            ``robot.check_within_limits("q0", np.zeros(7))`` on the Panda gives
            ``["q0[3] = 0 is outside the range [-3.0718, -0.0698] of joint 'panda_joint4'
            (by 0.0698)"]``.
        """
        arr = self.check_vector(name, q)
        out = []
        for i in np.flatnonzero(
            (arr < self.lower_position_limit) | (arr > self.upper_position_limit)
        ):
            lo, hi = self.lower_position_limit[i], self.upper_position_limit[i]
            by = lo - arr[i] if arr[i] < lo else arr[i] - hi
            out.append(
                f"{name}[{i}] = {arr[i]:.6g} is outside the range [{lo:.6g}, {hi:.6g}] "
                f"of joint {self.joint_names[i]!r} (by {by:.3g})"
            )
        return out

    def limit_violation(self, q: object) -> np.ndarray:
        """Per joint, the largest excursion beyond the position limits [rad or m]; 0 inside.

        The plant does not enforce joint position limits (no hard stop is
        modelled); this measures how far a trajectory went past them.

        Args:
            q: one configuration (size ``nv``) or a trajectory (shape ``(T, nv)``).

        Returns:
            An array of size ``nv``: ``max_t max(lower - q_t, q_t - upper, 0)``.
            Continuous joints give 0; a NaN in a joint's column gives NaN.

        Raises:
            DimensionError: the last axis of ``q`` is not ``nv`` long.
        """
        arr = np.asarray(q, dtype=float)
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.nv:
            raise DimensionError("q", np.shape(q), ("T", self.nv))
        if arr.shape[0] == 0:
            return np.zeros(self.nv)
        below = self.lower_position_limit - arr
        above = arr - self.upper_position_limit
        excess = np.maximum(np.maximum(below, above), 0.0)
        # np.max propagates NaN; continuous joints (+-inf limits) give -inf -> 0
        return np.max(excess, axis=0)

    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (size ``nq``) for joint coordinates ``q`` (size ``nv``).

        The identity (no copy) for arms without continuous joints.
        """
        if not self._continuous:
            return q
        out = np.empty(self.nq)
        out[self._plain_idx[:, 0]] = q[self._plain_idx[:, 1]]
        for iq, iv in self._continuous:
            out[iq] = np.cos(q[iv])
            out[iq + 1] = np.sin(q[iv])
        return out

    def neutral(self) -> np.ndarray:
        """Joint coordinates of Pinocchio's neutral configuration (zeros)."""
        return np.zeros(self.nv)

    # ----------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """H(q) [kg m^2], full symmetric, by CRBA (pin >= 4.1 fills both triangles)."""
        return pin.crba(self.model, self.data, self.configuration(q)).copy()

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v) such that H' - 2C is skew-symmetric (``computeCoriolisMatrix``)."""
        return pin.computeCoriolisMatrix(self.model, self.data, self.configuration(q), v).copy()

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """G(q) [N m], ``computeGeneralizedGravity``."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.configuration(q)).copy()

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v) v + G(q) [N m], ``nonLinearEffects``."""
        return pin.nonLinearEffects(self.model, self.data, self.configuration(q), v).copy()

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Inverse dynamics H a + C v + G [N m] (friction excluded)."""
        return pin.rnea(self.model, self.data, self.configuration(q), v, a).copy()

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations for torque ``tau`` (friction excluded), by ABA."""
        return pin.aba(self.model, self.data, self.configuration(q), v, tau).copy()

    def friction(self, v: np.ndarray) -> np.ndarray:
        """F(v) = damping v + coulomb sgn(v) [N m], from the URDF ``<dynamics>``."""
        return self.damping * v + self.coulomb_friction * np.sign(v)

    # ------------------------------------------------------------------ summary
    def summary(self) -> str:
        """A human-readable table of the joints and their limits."""
        lines = [
            f"robot {self.name!r} from {self.urdf_path}",
            f"  {self.nv} degrees of freedom, gravity {self.gravity:g} m/s^2 along -z, "
            f"total mass {sum(i.mass for i in self.model.inertias):.4g} kg",
            f"  {'joint':<22}{'lower':>10}{'upper':>10}{'effort':>10}{'velocity':>10}"
            f"{'damping':>10}{'coulomb':>10}",
        ]
        for i, n in enumerate(self.joint_names):
            lines.append(
                f"  {n:<22}{self.lower_position_limit[i]:>10.4g}"
                f"{self.upper_position_limit[i]:>10.4g}"
                f"{self.effort_limit[i]:>10.4g}{self.velocity_limit[i]:>10.4g}"
                f"{self.damping[i]:>10.4g}{self.coulomb_friction[i]:>10.4g}"
            )
        return "\n".join(lines)

    def visual_model(self) -> pin.GeometryModel:
        """Load the visual geometry (meshes) on demand, for a viewer."""
        return self.geometry_model("visual")

    def geometry_model(self, kind: str = "visual") -> pin.GeometryModel:
        """Load the ``"visual"`` or ``"collision"`` geometry on demand, for a viewer.

        The geometry is attached to this robot's (reduced) model: locked joints
        are frozen at the positions they were locked at. Meshes are found as
        :mod:`ftc_pin.robot.meshes` describes; a geometry whose mesh file cannot
        be found is left out (that link is not shown), as the load-time
        warning said.
        """
        gtype = {"visual": pin.GeometryType.VISUAL, "collision": pin.GeometryType.COLLISION}
        if kind not in gtype:
            raise ArgumentError("kind", kind, "'visual' or 'collision'")
        xml = self._geometry_xml(kind)
        full = pin.buildModelFromXML(xml)
        geom = pin.buildGeomFromUrdfString(
            full, xml, gtype[kind], package_dirs=list(self.package_dirs)
        )
        if full.nv == self.nv:
            return geom
        q_ref = pin.neutral(full)
        locked = []
        for name in full.names[1:]:
            if name in self.joint_names:
                continue
            jid = full.getJointId(name)
            joint = full.joints[jid]
            pos = self._lock_positions.get(name, 0.0)
            if joint.nq == 2 and joint.nv == 1:
                q_ref[joint.idx_q : joint.idx_q + 2] = (np.cos(pos), np.sin(pos))
            else:
                q_ref[joint.idx_q] = pos
            locked.append(jid)
        _, reduced_geom = pin.buildReducedModel(full, geom, locked, q_ref)
        return reduced_geom

    def _geometry_xml(self, kind: str) -> str:
        """The URDF text with every mesh as an absolute file, and missing meshes left out."""
        from lxml import etree

        from .meshes import MeshResolver
        from .urdf_check import check_urdf

        summary = self._summary if self._summary is not None else check_urdf(self.urdf_path)
        if self._mesh_paths is None:
            self._mesh_paths = MeshResolver(self.urdf_path, self.package_dirs).resolve_all(
                summary.mesh_files
            )
        parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
        root = etree.fromstring(summary.xml.encode(), parser)
        for link in root.findall("link"):
            for el in link.findall(kind):
                if el.find("geometry/capsule") is not None:  # urdfdom cannot read it
                    link.remove(el)
                    continue
                for mesh in el.iter("mesh"):
                    found = self._mesh_paths.get(mesh.get("filename", ""))
                    if found is None:
                        link.remove(el)
                        break
                    mesh.set("filename", str(found))
        return etree.tostring(root, encoding="unicode")


def model_difference(a: Robot, b: Robot) -> str:
    """The first way two robots' models differ, in a few words; ``""`` when they are the same arm.

    Compares content, not identity (the same URDF loaded twice is the same
    model): the degrees of freedom, the joint names in order, and each body's
    mass, centre of mass and rotational inertia (to 1e-9 relative).
    """
    if (a.nq, a.nv) != (b.nq, b.nv):
        return f"nq, nv = {a.nq}, {a.nv} against {b.nq}, {b.nv}"
    if tuple(a.joint_names) != tuple(b.joint_names):
        return f"joints {list(a.joint_names)} against {list(b.joint_names)}"
    ia, ib = a.model.inertias, b.model.inertias
    if len(ia) != len(ib):  # pragma: no cover - the same movable joints, other bodies
        return f"{len(ia) - 1} bodies against {len(ib) - 1}"
    names = list(a.model.names)
    for i in range(1, len(ia)):
        x, y = ia[i], ib[i]
        body = f"the body of joint {names[i]!r}"
        if not np.isclose(x.mass, y.mass, rtol=1e-9, atol=1e-12):
            return f"{body} has a mass of {x.mass:.6g} kg against {y.mass:.6g} kg"
        if not np.allclose(x.lever, y.lever, rtol=1e-9, atol=1e-12):
            return f"{body} has its centre of mass at {x.lever} against {y.lever}"
        if not np.allclose(x.inertia, y.inertia, rtol=1e-9, atol=1e-12):
            return f"{body} has another rotational inertia"
    return ""
