"""The adaptive dynamic sliding mode controller (DSMC) of the paper, for n joints.

Theorem 4 with the dead-zone adaptive laws (39)-(40), evaluated once per
control period as on a robot: the torque is held over the period (zero-order
hold) and the controller's own states chi, K_hat and xi_hat advance by
explicit Euler. The law itself, equation by equation, is in
:mod:`ftc_pin.control.law`, its only implementation. This module owns the
configuration (validated and frozen at construction), the states and the
model terms: H, C, G come from Pinocchio (CRBA, ``computeCoriolisMatrix``,
``computeGeneralizedGravity``) and F from the URDF's ``<dynamics>``; nothing
is hand-written for a particular arm.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import pinocchio as pin

from .. import _jit
from ..exceptions import DimensionError, FtcPinError, GainError, NonFiniteError
from ..robot.model import Robot
from ..robot.terms import friction as joint_friction
from .base import Controller
from .dsmc_options import DeadZoneNorm, DSMCOptions, Law
from .gains import DSMCGains
from .law import dsmc_step, pack_parameters
from .workspace import design_for, layer_scale_bound

__all__ = ["AdaptiveDSMC", "DSMCOptions", "DeadZoneNorm", "FixedDSMC", "Law"]

_INPUTS = ("q", "v", "q_ref", "v_ref", "a_ref")


class AdaptiveDSMC(Controller):
    """Adaptive dynamic sliding mode fault-tolerant controller (the paper's Theorem 4).

    Args:
        robot: the controller's model of the arm, from :func:`ftc_pin.load_robot`.
        gains: a :class:`~ftc_pin.DSMCGains`; e.g. ``DSMCGains.paper()``.
        dt: control period [s]; the states advance by explicit Euler over it.
        law, boundary_layer, layer_scale, clip_to_effort, dead_zone, adapt,
        leakage, K_max, xi_max: the options of :class:`DSMCOptions` (or pass
            ``options=``).
        options: a ready :class:`DSMCOptions` (then give none of the above).
        backend: ``"auto"`` (default) runs the law compiled where numba is
            installed, ``"python"`` runs the same source as plain Python,
            ``"numba"`` requires the compiled path. Both give identical torques.

    Attributes:
        robot, gains, dt, options: as given (read only).
        backend: ``"numba"`` or ``"python"``: the path that runs.
        chi: the dynamic sliding variable chi [rad/s], shape (nv,).
        K_hat: estimate of the disturbance bound K [N m] (shape (nv,) per joint).
        xi_hat: estimate of xi = 1 / (1 - ||I - E||), 1 = no fault (shape (nv,)
            per joint, where it estimates 1 / e_i).
        time: controller time [s] (number of updates times dt).
    """

    def __init__(
        self,
        robot: Robot,
        gains: DSMCGains,
        dt: float,
        *,
        law: Law = "paper",
        boundary_layer: float | Literal["auto"] | None = None,
        layer_scale: float = 2.0,
        clip_to_effort: bool = False,
        dead_zone: DeadZoneNorm = "inf",
        adapt: bool = True,
        leakage: float = 0.0,
        K_max: float = math.inf,
        xi_max: float = math.inf,
        options: DSMCOptions | None = None,
        backend: Literal["auto", "numba", "python"] = "auto",
    ) -> None:
        super().__init__(robot, dt)
        if not isinstance(gains, DSMCGains):
            raise GainError("gains", gains, "a DSMCGains instance")
        if options is None:
            options = DSMCOptions(
                law,
                boundary_layer,
                layer_scale,
                clip_to_effort,
                dead_zone,
                adapt,
                leakage,
                K_max,
                xi_max,
            )
        elif not isinstance(options, DSMCOptions):
            raise GainError("options", options, "a DSMCOptions instance")
        if options.clip_to_effort and not np.all(np.isfinite(robot.effort_limit)):
            bad = [n for n, e in zip(robot.joint_names, robot.effort_limit) if not np.isfinite(e)]
            raise GainError(
                "clip_to_effort", True, f"a robot with effort limits; joints {bad} have none"
            )
        if options.switch == "auto":
            bound = layer_scale_bound(robot)
            if options.layer_scale <= bound:
                raise GainError(
                    "layer_scale",
                    options.layer_scale,
                    f"c > {bound:.3g} on {robot.name!r}: the 'auto' layer is contractive only "
                    "for c > lambda_max(D^-1/2 H^-1 D^-1/2) / 2 (docs/per_joint_law.md)",
                )
        if backend not in ("auto", "numba", "python"):
            raise GainError("backend", backend, "'auto', 'numba' or 'python'")
        if backend == "numba" and not _jit.HAVE_NUMBA:
            raise GainError("backend", backend, "numba installed (pip install 'ftc_pin[fast]')")
        self._gains = gains
        self._options = options
        self._backend: _jit.Backend = "python" if backend == "python" else _jit.BACKEND
        self._step = dsmc_step if self._backend == "numba" else _jit.python_function(dsmc_step)
        n = self._n
        self._l = gains.l_vector(n)
        self._p = pack_parameters(
            self._l,
            rho1=gains.rho1,
            rho2=gains.rho2,
            eps=gains.eps,
            mu=gains.mu,
            beta=gains.beta,
            lambda1=gains.lambda1,
            lambda2=gains.lambda2,
            dt=self.dt,
            phi=options.boundary_layer if isinstance(options.boundary_layer, float) else 0.0,
            layer_scale=options.layer_scale,
            per_joint=options.law == "per_joint",
            switch=options.switch,
            dead_zone=options.dead_zone,
            clip=options.clip_to_effort,
            adapt=options.adapt,
            effort_limit=robot.effort_limit,
            leakage=options.leakage,
            K_rest=gains.K0,
            xi_rest=gains.xi0,
            K_max=options.K_max,
            xi_max=options.xi_max,
        )
        self._p.setflags(write=False)
        self._zeros = np.zeros(n)
        self._eye = np.eye(n)
        self._auto_layer = options.switch == "auto"
        self._find_held_joints()
        self.needs_minv = self._auto_layer
        self._plain_q = robot.nq == robot.nv  # no continuous joint: q is Pinocchio's q
        self._est = n if options.law == "per_joint" else 1
        self.reset()

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        dt: float,
        *,
        law: Law = "per_joint",
        omega_scale: float = 1.0,
        rho_scale: float = 1.0,
        beta: float = 0.1,
        K0_fraction: float = 0.005,
        layer_scale: float = 2.0,
        **design_options: float,
    ) -> AdaptiveDSMC:
        """A configuration derived from the robot (:mod:`ftc_pin.control.workspace`).

        l_i = omega_i (the surface's bandwidth, as for the PD); rho1 = omega~/2 and
        rho2 = 0.6 omega~ with omega~ the median bandwidth (the 5 : 6 ratio of the
        Panda preset, rho1 != rho2 as Remark 6 needs); mu = 0.5, beta = 0.1 and
        lambda1 = lambda2 = 0.05 rad/s as printed; eps = 0.1 N m; K0 = 0.5 % of the
        median effort limit; the ``"auto"`` period-sized layer with c = 2, effort
        clipping and anti-windup where the URDF has effort limits. The tuner's
        scales: ``omega_scale`` (l), ``rho_scale`` (rho1, rho2), ``beta``,
        ``K0_fraction`` (K0 over the median effort) and ``layer_scale`` (c).
        """
        d = design_for(
            cls,
            robot,
            dt,
            design_options,
            omega_scale=omega_scale,
            rho_scale=rho_scale,
            beta=beta,
            K0_fraction=K0_fraction,
            layer_scale=layer_scale,
        )
        lw = d.omega * omega_scale
        w = float(np.median(lw))
        gains = DSMCGains(
            l=tuple(map(float, lw)),
            rho1=rho_scale * 0.5 * w,
            rho2=rho_scale * 0.6 * w,
            mu=0.5,
            beta=beta,
            eps=0.1,
            lambda1=0.05,
            lambda2=0.05,
            K0=K0_fraction * float(np.median(d.effort)),
            name="for_robot",
        )
        clip = bool(np.all(np.isfinite(robot.effort_limit)))
        opts = {"boundary_layer": "auto", "layer_scale": layer_scale, "clip_to_effort": clip}
        return cls(robot, gains, dt, law=law, **opts)  # type: ignore[arg-type]

    def __reduce__(self):
        """Pickle as its constructor's arguments (the Pinocchio data is rebuilt)."""
        return (_rebuild, (type(self), self.robot, self._gains, self.dt, self._options))

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(robot={self.robot.name!r}, gains={self._gains!r}, "
            f"dt={self.dt}, options={self._options!r})"
        )

    # ----------------------------------------------------------- configuration
    @property
    def gains(self) -> DSMCGains:
        """The gains (frozen)."""
        return self._gains

    @property
    def options(self) -> DSMCOptions:
        """The options (frozen)."""
        return self._options

    @property
    def law(self) -> Law:
        return self._options.law

    @property
    def boundary_layer(self) -> float | Literal["auto"] | None:
        return self._options.boundary_layer

    @property
    def layer_scale(self) -> float:
        return self._options.layer_scale

    @property
    def clip_to_effort(self) -> bool:
        return self._options.clip_to_effort

    @property
    def dead_zone(self) -> DeadZoneNorm:
        return self._options.dead_zone

    @property
    def adapt(self) -> bool:
        return self._options.adapt

    @property
    def backend(self) -> str:
        """``"numba"`` or ``"python"``: the path of :func:`~ftc_pin.control.law.dsmc_step` used."""
        return self._backend

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the initial state: chi = 0, K_hat = K0, xi_hat = xi0, time = 0."""
        super().reset()
        n, est = self._n, self._est
        self._st = np.zeros(n + 2 * est)
        self._st[n : n + est] = self._gains.K0
        self._st[n + est :] = self._gains.xi0

    @property
    def chi(self) -> np.ndarray:
        """The dynamic sliding variable chi [rad/s] (a copy)."""
        return self._st[: self._n].copy()

    @property
    def K_hat(self) -> float | np.ndarray:
        """Estimate of the disturbance bound [N m]: a float, or per joint (nv,) (a copy)."""
        n = self._n
        if self.law == "per_joint":
            return self._st[n : 2 * n].copy()
        return float(self._st[n])

    @property
    def xi_hat(self) -> float | np.ndarray:
        """Estimate of xi (1 = no fault): a float, or per joint (nv,) (a copy)."""
        n = self._n
        if self.law == "per_joint":
            return self._st[2 * n :].copy()
        return float(self._st[n + 1])

    def set_state(
        self,
        *,
        chi: np.ndarray | None = None,
        K_hat: float | np.ndarray | None = None,
        xi_hat: float | np.ndarray | None = None,
    ) -> None:
        """Set some of the controller's states (e.g. to start from a known point)."""
        n, est = self._n, self._est
        if chi is not None:
            self._st[:n] = self.robot.check_vector("chi", chi)
        for name, value, lo, minimum in (
            ("K_hat", K_hat, n, 0.0),
            ("xi_hat", xi_hat, n + est, 1.0),
        ):
            if value is None:
                continue
            arr = np.broadcast_to(np.asarray(value, dtype=float), (est,))
            if not (np.all(np.isfinite(arr)) and np.all(arr >= minimum)):
                raise GainError(name, value, f"finite values >= {minimum}")
            self._st[lo : lo + est] = arr

    def state_layout(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        """Names and shapes of the entries of :meth:`state_vector`, for recorders."""
        est = (self._n,) if self.law == "per_joint" else ()
        return (("chi", (self._n,)), ("K_hat", est), ("xi_hat", est))

    def state_vector(self, out: np.ndarray) -> None:
        """Write chi, K_hat, xi_hat into ``out`` (size nv + 2, or 3 nv per joint)."""
        out[:] = self._st

    # ----------------------------------------------------------------- update
    def update(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
    ) -> np.ndarray:
        """One control period: the torque to hold over [t, t + dt), then advance the states.

        Args:
            q, v: measured joint positions [rad or m] and velocities, size nv.
            q_ref, v_ref, a_ref: reference position, velocity, acceleration.

        Returns:
            The commanded torque tau [N m], size nv (a new array).

        Raises:
            DimensionError: a vector of the wrong size.
            NonFiniteError: NaN or infinity in an input (the states are unchanged).
        """
        shp = self._shape
        try:
            ok = (
                q.shape == shp
                and v.shape == shp
                and q_ref.shape == shp
                and v_ref.shape == shp
                and a_ref.shape == shp
                and q.dtype == v.dtype == q_ref.dtype == v_ref.dtype == a_ref.dtype == np.float64
            )
        except AttributeError:
            ok = False
        if not ok:
            q, v, q_ref, v_ref, a_ref = self._coerce(q, v, q_ref, v_ref, a_ref)
        return self.compute(q, v, q_ref, v_ref, a_ref)

    def compute(self, q, v, q_ref, v_ref, a_ref, terms=None) -> np.ndarray:
        """:meth:`update` without the input checks, with the period's shared terms."""
        if terms is None:
            # robot.terms.DynamicsTerms inline: the paper's hot loop, where a call costs 20 %
            model, data = self._model, self._data
            qp = q if self._plain_q else self.robot.configuration(q)
            H = pin.crba(model, data, qp)
            C = pin.computeCoriolisMatrix(model, data, qp, v)
            G = pin.computeGeneralizedGravity(model, data, qp)
            if self._friction:
                F = np.empty(self._n)
                joint_friction(v, self.robot.damping, self.robot.coulomb_friction, F)
            else:
                F = self._zeros
            minv = pin.computeMinverse(model, data, qp) if self._auto_layer else self._eye
        else:
            H, C, G = terms.H, terms.C, terms.G
            F = terms.F if self._friction else self._zeros
            minv = terms.Minv if self._auto_layer else self._eye
        if self._held.size:
            H = self._inertia(H, minv if self._auto_layer else None)
        tau = np.empty(self._n)
        if self._step(q, v, q_ref, v_ref, a_ref, H, C, G, F, minv, self._st, self._p, tau):
            self._raise_non_finite(q, v, q_ref, v_ref, a_ref)
        self._steps += 1
        return tau

    def _coerce(self, *vectors: object) -> tuple[np.ndarray, ...]:
        out = []
        for name, x in zip(_INPUTS, vectors):
            try:
                arr = np.ascontiguousarray(x, dtype=float)
            except (TypeError, ValueError):
                raise GainError(name, x, f"a vector of {self._n} numbers") from None
            if arr.shape != self._shape:
                raise DimensionError(name, arr.shape, self._shape)
            out.append(arr)
        return tuple(out)

    def _raise_non_finite(self, *vectors: np.ndarray) -> None:
        """Name the non-finite input; if all inputs are finite, say so. Always raises."""
        for name, x in zip(_INPUTS, vectors):
            bad = np.flatnonzero(~np.isfinite(x))
            if bad.size:
                i = int(bad[0])
                raise NonFiniteError(name, i, float(x[i]), self.robot.joint_names[i])
        raise FtcPinError(
            f"{type(self).__name__} produced a non-finite torque at t = {self.time:.6g} s from "
            f"finite inputs (K_hat = {self.K_hat!r}, xi_hat = {self.xi_hat!r})"
        )


class FixedDSMC(AdaptiveDSMC):
    """The paper's DSMC with the adaptation off: K_hat = K0 and xi_hat = xi0 for good.

    ``AdaptiveDSMC(..., adapt=False)`` under its own name; same arguments (an
    ``options=`` given is used with ``adapt`` set to False, whatever it says). The
    fixed values are the gains' ``K0`` [N m] and ``xi0``, e.g.
    ``DSMCGains.two_link_fixed()``.
    """

    def __init__(self, robot: Robot, gains: DSMCGains, dt: float, **kwargs: object) -> None:
        opts = kwargs.pop("options", None)
        if kwargs.pop("adapt", False):
            raise GainError("adapt", True, "False: a FixedDSMC does not adapt (use AdaptiveDSMC)")
        if isinstance(opts, DSMCOptions):
            kwargs["options"] = DSMCOptions(**{**opts.__dict__, "adapt": False})
        else:
            kwargs["adapt"] = False
        super().__init__(robot, gains, dt, **kwargs)  # type: ignore[arg-type]


def _rebuild(cls: type, robot: Robot, gains: DSMCGains, dt: float, options: DSMCOptions):
    return cls(robot, gains, dt, options=options)
