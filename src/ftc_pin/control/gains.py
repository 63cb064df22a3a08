"""Gains of the adaptive dynamic sliding mode controller, as a frozen, validated dataclass."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import numpy as np

from ..exceptions import GainError

__all__ = ["DSMCGains"]


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GainError(name, value, "a real number > 0") from None
    if not math.isfinite(v) or v <= 0.0:
        raise GainError(name, value, "a finite number > 0")
    return v


@dataclass(frozen=True)
class DSMCGains:
    """Gains of the adaptive DSMC (Theorem 4 with the dead zones of Remark 5).

    Notation of the paper, with z = q - q_d [rad], S = z' + l z [rad/s],
    J = S + chi [rad/s]:

    Attributes:
        l: slope of the sliding surface S = z' + l z, one value per joint or a
            single value for all [1/s]. The paper's matrix l = diag(l_i).
        rho1: gain of the S term in chi' = rho1 |S|^0.5 sgn S - rho2 |J|^0.5 sgn J
            [(rad/s)^0.5 / s]. Sets the finite-time convergence of S once J = 0.
        rho2: gain of the J term in chi' [(rad/s)^0.5 / s]; rho1 != rho2.
        mu: learning gain of the disturbance-bound estimate,
            K_hat' = mu sum_i |J_i| [N m / rad].
        beta: learning gain of the fault estimate,
            xi_hat' = beta delta sum_i |J_i| [1 / (N m rad)].
        eps: the constant epsilon in delta = ||g + H f + C J|| + K_hat + eps [N m].
        lambda1: dead zone of the K_hat law: adapt while the dead-zone norm of
            J is >= lambda1 [rad/s].
        lambda2: dead zone of the xi_hat law [rad/s].
        K0: initial K_hat [N m] (the paper does not print it; 0).
        xi0: initial xi_hat, 1 meaning "no fault" (the paper does not print it; >= 1).
    """

    l: float | tuple[float, ...]
    rho1: float
    rho2: float
    mu: float
    beta: float
    eps: float
    lambda1: float
    lambda2: float
    K0: float = 0.0
    xi0: float = 1.0
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        l_val = self.l
        if isinstance(l_val, (Sequence, np.ndarray)) and not isinstance(l_val, str):
            if len(l_val) == 0:
                raise GainError("l", l_val, "a positive number or a non-empty sequence of them")
            l_t = tuple(_positive(f"l[{i}]", x) for i, x in enumerate(l_val))
        else:
            l_t = _positive("l", l_val)
        object.__setattr__(self, "l", l_t)
        for n in ("rho1", "rho2", "mu", "beta", "eps", "lambda1", "lambda2"):
            object.__setattr__(self, n, _positive(n, getattr(self, n)))
        if self.rho1 == self.rho2:
            raise GainError(
                "rho2", self.rho2, f"a value different from rho1 = {self.rho1} (Remark 6)"
            )
        k0 = float(self.K0)
        if not math.isfinite(k0) or k0 < 0.0:
            raise GainError("K0", self.K0, "a finite number >= 0")
        xi0 = float(self.xi0)
        if not math.isfinite(xi0) or xi0 < 1.0:
            raise GainError("xi0", self.xi0, "a finite number >= 1 (xi = 1/(1 - b) >= 1)")
        object.__setattr__(self, "K0", k0)
        object.__setattr__(self, "xi0", xi0)

    def l_vector(self, n: int) -> np.ndarray:
        """The slope l as a vector of ``n`` entries.

        Raises:
            GainError: ``l`` has a length other than 1 or ``n``.
        """
        if isinstance(self.l, tuple):
            if len(self.l) != n:
                raise GainError("l", self.l, f"one value or {n} values (one per joint)")
            return np.array(self.l, dtype=float)
        return np.full(n, float(self.l))

    def replace(self, **changes: object) -> DSMCGains:
        """A copy with some gains changed (validated again)."""
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        kw.update(changes)
        if "name" not in changes:
            kw["name"] = "custom"
        return DSMCGains(**kw)  # type: ignore[arg-type]

    # ----------------------------------------------------------------- presets
    @classmethod
    def paper(cls) -> DSMCGains:
        """The gains printed in the paper's Section 4, exactly.

        l = 0.001 I (the printed diag(0.001, 0.001)), rho1 = 0.3, rho2 = 5, mu = 0.5, beta = 0.1,
        eps = 1, lambda1 = lambda2 = 0.05. They do not deliver the paper's
        Table 1 (see ``docs/reproduction.md``).
        """
        return cls(
            l=0.001,
            rho1=0.3,
            rho2=5.0,
            mu=0.5,
            beta=0.1,
            eps=1.0,
            lambda1=0.05,
            lambda2=0.05,
            name="paper",
        )

    @classmethod
    def two_link_tuned(cls) -> DSMCGains:
        """A gain set with which the paper's law meets every Table 1 claim on the bundled arm.

        Only three gains differ from the printed ones: l = 3 (was 0.001),
        rho1 = 3 (was 0.3), rho2 = 6 (was 5); mu, beta, eps and the dead
        zones are as printed. Found by reasoning on the two time scales the
        printed gains get wrong (1/l is the position error's time constant;
        2 sqrt|S(0)| / rho1 the finite reaching time of S), then checked at
        dt = 1e-4 s and 5e-5 s. How robust it is to each gain and to the time
        step: ``docs/gains.md``.
        """
        return cls(
            l=3.0,
            rho1=3.0,
            rho2=6.0,
            mu=0.5,
            beta=0.1,
            eps=1.0,
            lambda1=0.05,
            lambda2=0.05,
            name="two_link_tuned",
        )

    @classmethod
    def panda_1khz(cls) -> DSMCGains:
        """Gains for the 7-DOF Panda at a 1 kHz control rate, with the per-joint law.

        Use with ``AdaptiveDSMC(robot, DSMCGains.panda_1khz(), dt=1e-3,
        law="per_joint", boundary_layer="auto", clip_to_effort=True)``.
        l = 10, rho1 = 5, rho2 = 6, mu = 0.5, beta = 0.1, eps = 1,
        lambda1 = lambda2 = 0.05, K0 = 0.5 N m (an initial disturbance bound,
        above the 0.2 N m of the paper's disturbance, so that J is held from the
        first period). How they were chosen and what they give: ``docs/panda.md``.
        """
        return cls(
            l=10.0,
            rho1=5.0,
            rho2=6.0,
            mu=0.5,
            beta=0.1,
            eps=1.0,
            lambda1=0.05,
            lambda2=0.05,
            K0=0.5,
            name="panda_1khz",
        )

    @classmethod
    def two_link_fixed(cls) -> DSMCGains:
        """``two_link_tuned()`` with K0 = 0.5 N m and xi0 = 4, for a ``FixedDSMC``.

        About the values the adaptive law reaches on the paper's cases
        (K_hat ~ 0.5, xi_hat ~ 3.8-4.2 at 20 s; ``docs/reproduction.md``).
        """
        return cls.two_link_tuned().replace(K0=0.5, xi0=4.0, name="two_link_fixed")

    @classmethod
    def panda_fixed(cls) -> DSMCGains:
        """``panda_1khz()`` with xi0 = 2.5 (covers e >= 0.4), for a per-joint FixedDSMC."""
        return cls.panda_1khz().replace(xi0=2.5, name="panda_fixed")
