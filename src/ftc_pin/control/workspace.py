"""What ``for_robot`` derives gains from: the arm's inertia over its workspace, its limits, dt.

Every controller of ftc_pin has a ``for_robot(robot, dt)`` constructor built
on :func:`design`. The derivation, per joint i:

1. **Inertia over the workspace.** Sample configurations uniformly inside the
   joint limits (continuous joints over one turn), seeded; take
   h_i = max (H)_ii and m_i = max (H^-1)_ii over the samples.
2. **Bandwidth.** The computed-torque error dynamics are z'' + kd z' + kp z = 0
   with poles at -omega_i. Two limits bound omega_i:

   - the period: omega_i dt <= ``omega_dt`` (default 0.1). A PD loop closed
     through a zero-order hold and one period of delay is stable for
     omega dt up to about 0.3 (the discrete characteristic polynomial of the
     double integrator with ZOH and a one-step delay); 0.1 keeps a margin of 3;
   - the loop's latency (``latency`` [s]: transport delay, actuator lag,
     velocity filter and half a period of hold, e.g.
     :attr:`ftc_pin.plant.PlantPreset.latency`): a latency tau costs a phase
     of omega tau at the crossover, so omega_i <= ``latency_phase`` / tau
     (default 0.2 rad, about 11 degrees of the PD's phase margin);
   - the effort: an error of ``saturation_error`` [rad] must not by itself ask
     for more than the joint's effort limit, kp_i h_i e_sat <= tau_max,i, so
     omega_i <= sqrt(tau_max,i / (h_i e_sat)).

   omega_i is the smallest of these (and at most ``omega_max``).

   With ``bandwidth="uniform"`` every joint gets the smallest omega_i. That is
   the design to use when actuators may lose effectiveness. Under a loss E =
   diag(e_1, ..., e_n), with H held at one pose and no delay, the computed-torque
   error dynamics become z'' + M (Kd z' + Kp z) = forcing, with M = H^-1 E H and
   the forcing (I - M) q_d'' + H^-1 (I - E)(C q' + G + F). M is similar to E. With
   gains that are the same on every joint (Kp = omega^2 I, Kd = 2 zeta omega I),
   the modes decouple into s^2 + 2 zeta omega e_i s + omega^2 e_i, which is stable
   for every e_i > 0. With per-joint gains, the state matrix
   [[0, I], [-M Kp, -M Kd]] can have eigenvalues in the right half-plane when
   strongly coupled joints have different bandwidths. On the Panda at its home
   pose, where joints 1 and 3 are almost coaxial, this happens for a loss on
   joint 3 with e <= 0.78 and on joint 4 with e <= 0.32, for the faithful
   benchmark plant's latency (``tests/test_uniform_bandwidth.py``).
3. **Robust gains** of the sliding-mode laws are a fraction ``robust_fraction``
   (default 0.1) of the effort limit, k_i = 0.1 tau_max,i, and their boundary
   layer is sized to the period, phi_i = 2 dt m_i k_i: one period of switching
   moves S_i by at most dt m_i k_i, half the layer.

Robots without effort limits use ``default_effort`` [N m].
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..exceptions import ArgumentError, GainError
from ..robot.model import Robot

__all__ = [
    "BANDWIDTHS",
    "Design",
    "WorkspaceStats",
    "design",
    "design_for",
    "layer_scale_bound",
    "workspace_stats",
]


#: the bandwidth designs of :func:`design`
BANDWIDTHS = ("per_joint", "uniform")


@dataclass(frozen=True)
class WorkspaceStats:
    """Inertia of an arm over its workspace.

    Attributes:
        h_max: largest diagonal entry of H per joint [kg m^2].
        minv_max: largest diagonal entry of H^-1 per joint [1 / (kg m^2)].
        samples: number of configurations sampled.
    """

    h_max: tuple[float, ...]
    minv_max: tuple[float, ...]
    samples: int


def _sample(robot: Robot, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower_position_limit), robot.lower_position_limit, -np.pi)
    hi = np.where(np.isfinite(robot.upper_position_limit), robot.upper_position_limit, np.pi)
    return rng.uniform(lo, hi, size=(count, robot.nv))


@lru_cache(maxsize=32)
def _stats(robot: Robot, samples: int, seed: int) -> WorkspaceStats:
    h = np.zeros(robot.nv)
    m = np.zeros(robot.nv)
    for q in _sample(robot, samples, seed):
        H = robot.mass_matrix(q)
        h = np.maximum(h, np.diag(H))
        m = np.maximum(m, np.diag(np.linalg.inv(H)))
    return WorkspaceStats(tuple(map(float, h)), tuple(map(float, m)), samples)


def workspace_stats(robot: Robot, *, samples: int = 64, seed: int = 0) -> WorkspaceStats:
    """:class:`WorkspaceStats` of ``robot`` from ``samples`` seeded configurations (cached)."""
    if not isinstance(robot, Robot):
        raise GainError("robot", robot, "a Robot from ftc_pin.load_robot")
    return _stats(robot, int(samples), int(seed))


@dataclass(frozen=True)
class Design:
    """Per-joint design quantities (module docstring).

    Attributes:
        omega: closed-loop bandwidth per joint [rad/s].
        effort: effort limit used per joint [N m].
        robust: robust (switching) gain per joint [N m].
        layer: period-sized boundary layer of S per joint [rad/s].
        stats: the workspace statistics behind them.
    """

    omega: np.ndarray
    effort: np.ndarray
    robust: np.ndarray
    layer: np.ndarray
    stats: WorkspaceStats


def design(
    robot: Robot,
    dt: float,
    *,
    omega_dt: float = 0.1,
    omega_max: float = 100.0,
    saturation_error: float = 0.05,
    robust_fraction: float = 0.1,
    default_effort: float = 100.0,
    latency: float = 0.0,
    latency_phase: float = 0.2,
    bandwidth: str = "per_joint",
) -> Design:
    """The per-joint bandwidth, robust gain and boundary layer of ``robot`` at period ``dt``.

    ``bandwidth``: ``"per_joint"`` (each joint its own limit) or ``"uniform"``
    (every joint the smallest; robust to a loss of effectiveness on coupled
    joints, module docstring).
    """
    dt = _real("dt", dt, "a control period > 0 s")
    if not isinstance(bandwidth, str) or bandwidth not in BANDWIDTHS:
        raise GainError("bandwidth", bandwidth, " or ".join(map(repr, BANDWIDTHS)))
    omega_dt, omega_max, saturation_error, robust_fraction, default_effort, latency_phase = (
        _real(name, value, "a number > 0")
        for name, value in (
            ("omega_dt", omega_dt),
            ("omega_max", omega_max),
            ("saturation_error", saturation_error),
            ("robust_fraction", robust_fraction),
            ("default_effort", default_effort),
            ("latency_phase", latency_phase),
        )
    )
    latency = _real("latency", latency, "a latency >= 0 s", zero=True)
    st = workspace_stats(robot)
    h = np.asarray(st.h_max)
    effort = np.where(np.isfinite(robot.effort_limit), robot.effort_limit, default_effort)
    omega = np.minimum(omega_dt / dt, np.sqrt(effort / (h * saturation_error)))
    omega = np.minimum(omega, omega_max)
    if latency > 0:
        omega = np.minimum(omega, latency_phase / latency)
    if bandwidth == "uniform":
        omega = np.full_like(omega, omega.min())
    robust = robust_fraction * effort
    layer = 2.0 * dt * np.asarray(st.minv_max) * robust
    return Design(omega, effort, robust, layer, st)


@lru_cache(maxsize=32)
def _layer_bound(robot: Robot, samples: int, seed: int) -> float:
    worst = 0.0
    for q in _sample(robot, samples, seed):
        M = np.linalg.inv(robot.mass_matrix(q))
        d = 1.0 / np.sqrt(np.diag(M))
        worst = max(worst, float(np.linalg.eigvalsh(d[:, None] * M * d[None, :]).max()))
    return 0.5 * worst


def layer_scale_bound(robot: Robot, *, samples: int = 64, seed: int = 0) -> float:
    """The smallest ``"auto"`` layer scale c for which the layer is contractive.

    Inside the layer phi_i = c dt (H^-1)_ii Gamma_i the switching acts on J as
    J(k+1) = (I - (1/c) M D^-1) J(k), with M = H^-1 and D = diag(M). That map is
    similar to I - (1/c) D^-1/2 M D^-1/2, whose eigenvalues 1 - mu_j / c lie in
    (-1, 1) if and only if c > mu_max / 2, with mu_max the largest eigenvalue of
    D^-1/2 M D^-1/2 (>= 1; 1 for a diagonal H). Returns max over the workspace
    samples of mu_max / 2 (about 0.9 on the two-link arm, 1.47 on the Panda).
    """
    if not isinstance(robot, Robot):
        raise GainError("robot", robot, "a Robot from ftc_pin.load_robot")
    return _layer_bound(robot, int(samples), int(seed))


def _real(
    name: str, value: object, expected: str, *, zero: bool = False, most: float = math.inf
) -> float:
    """``value`` as a finite real number > 0 (>= 0 with ``zero``) and <= ``most``, or a
    GainError naming it."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )
    x = float(value) if ok else math.nan  # type: ignore[arg-type]
    if not (math.isfinite(x) and (x >= 0 if zero else x > 0) and x <= most):
        raise GainError(name, value, expected)
    return x


#: ``for_robot`` scales that may be 0 (no integral action, no initial gain)
_MAY_BE_ZERO = frozenset({"ki_scale", "K0_fraction"})
#: the largest ``for_robot`` scale (beyond it the gains overflow; no tuner box comes near)
MAX_SCALE = 1e6


def _keywords(function: object) -> tuple[str, ...]:
    return tuple(
        name
        for name, p in inspect.signature(function).parameters.items()  # type: ignore[arg-type]
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    )


def design_for(
    cls: type, robot: Robot, dt: float, options: Mapping[str, object], **scales: object
) -> Design:
    """:func:`design` for ``cls.for_robot``: its ``scales`` checked (finite numbers > 0, or
    >= 0 for ``ki_scale`` and ``K0_fraction``), a keyword that neither takes refused.

    Raises:
        ArgumentError: naming the first unknown keyword, its value and every accepted one.
        GainError: a scale that is not a finite number in its range.
    """
    accepted = _keywords(cls.for_robot) + _keywords(design)  # type: ignore[attr-defined]
    unknown = [k for k in options if k not in accepted]
    if unknown:
        raise ArgumentError(
            unknown[0],
            options[unknown[0]],
            f"a keyword argument of {cls.__name__}.for_robot: one of {', '.join(accepted)}",
        )
    for name, value in scales.items():
        zero = name in _MAY_BE_ZERO
        expected = f"a number in {'[' if zero else '('}0, {MAX_SCALE:g}]"
        _real(name, value, expected, zero=zero, most=MAX_SCALE)
    return design(robot, dt, **options)  # type: ignore[arg-type]
