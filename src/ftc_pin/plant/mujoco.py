"""MuJoCo as an independent plant engine (``pip install 'ftc_pin[mujoco]'``).

:class:`MujocoEngine` integrates the true arm with MuJoCo instead of
Pinocchio: MuJoCo builds its own model from the same URDF, computes its own
mass matrix and bias forces (its own CRB and RNE) and steps with its own
integrator. It answers the question "is this result an artefact of
simulating the plant with the controller's own dynamics code?".

What is shared with :class:`~ftc_pin.plant.engine.PinocchioEngine`, on purpose,
so that the two engines differ only in their rigid-body dynamics and their
integration code:

- the URDF and the robot's locked joints (preset or ``locked_joints=``),
  which become fixed joints at their lock positions;
- gravity, ``(0, 0, -robot.gravity)`` [m/s^2];
- the applied torque ``tau`` [N m], held over the control period;
- the disturbance tau_d(t, q, v) [N m] and the URDF friction
  F(v) = damping v + coulomb sgn(v) [N m], applied as generalized forces by
  this module. MuJoCo's own joint damping, friction loss (a soft-constraint
  model, not the same law), armature, springs, joint limits, actuator force
  limits and contacts are all switched off.

The state-dependent forces (disturbance, friction, lock) are evaluated at
every stage of MuJoCo's integrator, with that stage's time and state, through
MuJoCo's ``mjcb_passive`` callback, exactly as Pinocchio's RK4 evaluates them
at each of its stages. Holding them constant over a step instead (writing
them into ``qfrc_applied`` once per step) would make the friction term
first-order accurate: on the two-link arm with damping 0.5 N m s/rad and
Coulomb friction 0.2 N m that alone moves the trajectory by 5e-4 rad
(2e-3 rad/s) in 0.5 s at dt = 1 ms, against 1e-15 rad with the stage-wise
evaluation. ``mjcb_passive`` is a process-wide MuJoCo hook, and a Python
callback there makes MuJoCo's model compiler fail; so this module installs
its dispatcher only while an engine advances (it routes each ``MjData`` to its
engine and any other ``MjData`` to the callback installed before it) and
restores the previous callback afterwards. Engines may advance in several
threads at once, but no thread should compile a MuJoCo model meanwhile.
Without friction, disturbance or lock no callback is installed at all.

Locked joints (the ``lock`` mask of a :class:`~ftc_pin.LockedJoint` fault)
are held exactly, like Pinocchio's engine does: at every stage a generalized
force on the locked joints is computed from MuJoCo's mass matrix and bias
forces so that their acceleration is zero and the free joints obey the
reduced dynamics H_ff a_f = (tau + tau_d - F - C v - G)_f; their position
and zero velocity are then restored after each step, which removes the
round-off drift (the lock force makes their acceleration zero to round-off).
Resetting the velocity of a freely accelerating joint after each step would
not do: the free joints would then feel the full, unconstrained coupling, an
O(1) error in their accelerations.

Joint vectors are in the :class:`~ftc_pin.Robot`'s order; MuJoCo's ``qpos``
and ``qvel`` are mapped to it by joint name.
"""

from __future__ import annotations

import numbers
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from typing import Any

import numpy as np

from ..disturbances import Disturbance
from ..exceptions import GainError
from ..robot.model import Robot
from .engine import Engine
from .mujoco_model import (
    MUJOCO_INTEGRATORS,
    MujocoError,
    _import_mujoco,
    mujoco_model,
    mujoco_urdf,
)

__all__ = ["MUJOCO_INTEGRATORS", "MujocoEngine", "MujocoError", "mujoco_model", "mujoco_urdf"]


def _joint_indices(model: Any, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's qpos and qvel index of each of the robot's joints, in the robot's order.

    Raises:
        MujocoError: the joint sets differ (the message lists what each lacks),
            or MuJoCo made a joint that is not a hinge or a slide.
    """
    mj = _import_mujoco()
    kinds = {int(mj.mjtJoint.mjJNT_HINGE), int(mj.mjtJoint.mjJNT_SLIDE)}
    names = [model.joint(j).name for j in range(model.njnt)]
    bad = [n for j, n in enumerate(names) if int(model.jnt_type[j]) not in kinds]
    if bad:
        raise MujocoError(
            f"{robot.urdf_path}: MuJoCo made joints that are not revolute or prismatic: "
            f"{', '.join(bad)} (a floating base?); the plant must be a fixed-base arm"
        )
    missing = [n for n in robot.joint_names if n not in names]
    extra = [n for n in names if n not in robot.joint_names]
    if missing or extra:
        raise MujocoError(
            f"{robot.urdf_path}: MuJoCo's model does not have the plant's joints: "
            f"missing in MuJoCo: {', '.join(missing) or 'none'}; "
            f"in MuJoCo but not in the plant: {', '.join(extra) or 'none'} "
            f"(plant joints: {', '.join(robot.joint_names)})"
        )
    ids = [names.index(n) for n in robot.joint_names]
    iq = np.array([model.jnt_qposadr[j] for j in ids], dtype=int)
    iv = np.array([model.jnt_dofadr[j] for j in ids], dtype=int)
    return iq, iv


# --------------------------------------------------------- the stage callback
#: id of an MjData being advanced -> the engine's force function for it
_STAGE_FORCES: dict[int, Callable[[Any, Any], None]] = {}
#: [callback installed before the dispatcher, number of advances under way]
_hook_state: list[Any] = [None, 0]
_hook_lock = threading.Lock()


def _dispatch(model: Any, data: Any) -> None:
    """The process-wide ``mjcb_passive`` while an engine advances: route ``data``."""
    fn = _STAGE_FORCES.get(data._address)
    if fn is not None:
        fn(model, data)
        return
    previous = _hook_state[0]
    if previous is not None:
        previous(model, data)


@contextmanager
def _passive_hook(mj: Any, address: int, forces: Callable[[Any, Any], None]) -> Iterator[None]:
    """Route MuJoCo's ``mjcb_passive`` for the MjData at ``address`` to ``forces``.

    The dispatcher is installed only while some engine advances and the
    previous callback is restored after the last one: a Python ``mjcb_passive``
    makes MuJoCo's model compiler fail (its internal MjData has no Python
    object), so it must not stay installed.
    """
    with _hook_lock:
        if _hook_state[1] == 0:
            current = mj.get_mjcb_passive()
            _hook_state[0] = None if current is _dispatch else current
            mj.set_mjcb_passive(_dispatch)
        _hook_state[1] += 1
        _STAGE_FORCES[address] = forces
    try:
        yield
    finally:
        with _hook_lock:
            _STAGE_FORCES.pop(address, None)
            _hook_state[1] -= 1
            if _hook_state[1] == 0:
                mj.set_mjcb_passive(_hook_state[0])
                _hook_state[0] = None


def _full_mass_matrix(mj: Any, model: Any, data: Any) -> Callable[[Any, Any, np.ndarray], None]:
    """``fill(model, data, out)``: the dense mass matrix, across ``mj_fullM``'s signatures.

    ``mj_fullM(m, d, dst)`` in recent MuJoCo, ``mj_fullM(m, dst, M)`` before.
    """
    out = np.zeros((model.nv, model.nv))
    try:
        mj.mj_fullM(model, data, out)
    except TypeError:
        return lambda m, d, dst: mj.mj_fullM(m, dst, d.qM)
    return lambda m, d, dst: mj.mj_fullM(m, d, dst)


# ------------------------------------------------------------------ the engine
class MujocoEngine(Engine):
    """The plant on MuJoCo: same URDF, MuJoCo's own dynamics and integrator.

    See the module docstring for what is shared with the Pinocchio engine and
    what is MuJoCo's own. Each control period ``dt`` is ``substeps`` MuJoCo
    steps of ``dt / substeps`` [s].

    Args:
        robot: the true arm (the plant). Its URDF is loaded into MuJoCo, with
            the robot's locked joints fixed at their lock positions.
        disturbance: tau_d(t, q, v) [N m] added to the applied torque, or None;
            evaluated at every integrator stage.
        substeps: MuJoCo steps per control period (>= 1).
        integrator: ``"RK4"`` (default; the same classic RK4 as Pinocchio's
            engine), ``"Euler"`` (MuJoCo's semi-implicit Euler, also accepted
            as ``"semi_implicit_euler"``), ``"implicitfast"`` or ``"implicit"``;
            case-insensitive.

    Attributes:
        model: the ``mujoco.MjModel`` (:func:`mujoco_model`).
        data: the ``mujoco.MjData`` that holds the state between calls.

    Raises:
        MujocoError: ``mujoco`` is not installed (the message says
            ``pip install 'ftc_pin[mujoco]'``), MuJoCo cannot compile the URDF,
            or its joints are not the plant's (the message names the differences).
        GainError: an unknown integrator or a bad ``substeps``.
    """

    name = "mujoco"

    def __init__(
        self,
        robot: Robot,
        disturbance: Disturbance | None = None,
        substeps: int = 1,
        integrator: str = "RK4",
    ) -> None:
        mj = _import_mujoco()
        key = str(integrator).lower()
        if key not in MUJOCO_INTEGRATORS:
            raise GainError(
                "integrator",
                integrator,
                "'RK4', 'Euler' (or 'semi_implicit_euler'), 'implicitfast' or 'implicit'",
            )
        if isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral) or substeps < 1:
            raise GainError("substeps", substeps, "a whole number >= 1")
        super().__init__(robot, disturbance, substeps)
        self._mj = mj
        self.integrator = key
        self.model = mujoco_model(robot)
        self.model.opt.integrator = getattr(mj.mjtIntegrator, MUJOCO_INTEGRATORS[key])
        self.data = mj.MjData(self.model)
        self._iq, self._iv = _joint_indices(self.model, robot)
        self._friction = robot.friction if robot.has_friction else None
        self._fill_mass = _full_mass_matrix(mj, self.model, self.data)
        nv = int(self.model.nv)
        self._M = np.zeros((nv, nv))
        self._bias = np.zeros(nv)
        self._lock: np.ndarray | None = None
        self._bad = [
            int(getattr(mj.mjtWarning, w))
            for w in ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL")
        ]
        self._address = int(self.data._address)

    def advance(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt: float,
        lock: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The state at t + dt from (q, v) at t [s, rad or m, rad/s or m/s] (new arrays).

        Args:
            t: time at the start of the period [s].
            q, v: joint positions and velocities, in the robot's order.
            tau: the applied torque [N m or N], held over the period.
            dt: the control period [s].
            lock: boolean mask of the joints held still (velocity 0 on entry), or None.

        Returns:
            (q, v) at t + dt, in the robot's order; all NaN when MuJoCo flagged a
            NaN, infinite or huge (> 1e10) acceleration or state during the
            period, so that the simulation loop reports the divergence.
        """
        mj, m, d = self._mj, self.model, self.data
        iq, iv = self._iq, self._iv
        m.opt.timestep = dt / self.substeps
        d.time = t
        d.qpos[iq] = q
        d.qvel[iv] = v
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[iv] = tau
        held = None
        self._lock = None
        if lock is not None and np.any(lock):
            self._lock = np.asarray(lock, dtype=bool).copy()
            held = (iq[self._lock], iv[self._lock], np.asarray(q, dtype=float)[self._lock])
        staged = self.disturbance is not None or self._friction is not None or held is not None
        hook = _passive_hook(mj, self._address, self._stage_forces) if staged else nullcontext()
        before = [int(d.warning[w].number) for w in self._bad]
        with hook:
            for _ in range(self.substeps):
                mj.mj_step(m, d)
                if held is not None:
                    d.qpos[held[0]] = held[2]
                    d.qvel[held[1]] = 0.0
        if any(int(d.warning[w].number) > n for w, n in zip(self._bad, before)):
            # MuJoCo found a NaN or a value beyond 1e10: let the loop report it
            nan = np.full(self.robot.nv, np.nan)
            return nan, nan.copy()
        return d.qpos[iq].copy(), d.qvel[iv].copy()

    def _stage_forces(self, model: Any, data: Any) -> None:
        """Add tau_d - F(v) and the lock force to ``qfrc_passive`` at one integrator stage."""
        iq, iv = self._iq, self._iv
        vv = data.qvel[iv]
        f = None
        if self.disturbance is not None:
            f = np.asarray(self.disturbance(float(data.time), data.qpos[iq], vv.copy()), float)
        if self._friction is not None:
            fr = self._friction(vv)
            f = -fr if f is None else f - fr
        if f is not None:
            data.qfrc_passive[iv] += f
        lock = self._lock
        if lock is None:
            return
        self._fill_mass(model, data, self._M)
        self._mj.mj_rne(model, data, 0, self._bias)
        H = self._M[np.ix_(iv, iv)]
        r = (data.qfrc_applied + data.qfrc_passive - self._bias)[iv]
        free = ~lock
        a_free = np.linalg.solve(H[np.ix_(free, free)], r[free]) if free.any() else r[free]
        data.qfrc_passive[iv[lock]] += H[np.ix_(lock, free)] @ a_free - r[lock]
