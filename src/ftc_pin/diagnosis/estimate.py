"""Estimation of the fault from the residual, and the fault's kind.

With the residual r~ and its torque regressor tau (both from
:class:`~ftc_pin.diagnosis.residual.ResidualGenerator`), a joint whose drive
applies

- a loss of effectiveness e (applied torque e tau_a): r~ = (e - 1) tau;
- a stuck output c (applied torque c, whatever is commanded): r~ = c - tau;
- a bias b (applied torque tau_a + b): r~ = b;

each after the filters' transient (for the constant c and b, r~ tends to the
constant; the sign convention is "unexplained torque = applied - modelled").
A locked joint does not move at all, whatever the command.

Estimation of e over a window of N samples (least squares through the origin):
e^ = 1 + sum r~ tau / sum tau^2, clipped to [E_MIN, 1]. Its standard error is
the residual spread s^2 = RSS / (N - 1) over the regressor's energy, inflated
for the residual's autocorrelation (the filtered noise is far from white):
with rho the lag-one autocorrelation of the fit's residuals, an AR(1) model
gives var(e^) = s^2 / sum tau^2 (1 + rho) / (1 - rho). This is an
approximation: it holds when the regressor varies slowly against the noise's
correlation time, and it understates the error if the noise is more
persistent than AR(1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "E_MIN",
    "KINDS",
    "FaultFit",
    "classify",
    "fit_fault",
    "loe_estimate",
    "sliding_loe_estimate",
]

#: the smallest effectiveness an estimate is clipped to (the bound of (0, 1])
E_MIN = 1e-3

#: the kinds a detection can have
KINDS = ("loss_of_effectiveness", "stuck", "locked", "bias", "unknown")

_RHO_MAX = 0.999


def _ar1_inflation(rho: np.ndarray) -> np.ndarray:
    rho = np.clip(rho, 0.0, _RHO_MAX)
    return (1.0 + rho) / (1.0 - rho)


def loe_estimate(residual: np.ndarray, torque: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares effectiveness e^ and its standard error over one window, per joint.

    Args:
        residual: r~, shape (N,) or (N, nv) [N m].
        torque: the regressor tau, same shape [N m].

    Returns:
        (e^ clipped to [E_MIN, 1], its standard error [-]); NaN where the
        window has fewer than 3 samples or no torque.
    """
    r = np.asarray(residual, dtype=float)
    x = np.asarray(torque, dtype=float)
    n = r.shape[0]
    sxx = np.sum(x * x, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.sum(r * x, axis=0) / sxx
        e = r - beta * x
        rss = np.sum(e * e, axis=0)
        rho = np.sum(e[1:] * e[:-1], axis=0) / rss
        var = rss / (n - 1) / sxx * _ar1_inflation(np.nan_to_num(rho))
    bad = (n < 3) | ~(sxx > 0)
    est = np.where(bad, np.nan, np.clip(1.0 + beta, E_MIN, 1.0))
    std = np.where(bad, np.nan, np.sqrt(np.maximum(var, 0.0)))
    return est, std


def _window_sum(x: np.ndarray, w: int) -> np.ndarray:
    """Sum of the last ``w`` rows at each row (fewer at the start)."""
    c = np.cumsum(x, axis=0)
    out = c.copy()
    out[w:] = c[w:] - c[:-w]
    return out


def sliding_loe_estimate(
    residual: np.ndarray, torque: np.ndarray, window: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`loe_estimate` over the last ``window`` samples at every sample, vectorised.

    Args:
        residual, torque: shape (N, nv) [N m].
        window: samples per window (>= 3).

    Returns:
        (e^, std), each (N, nv); the first ``window - 1`` rows use the samples so far.
    """
    r = np.asarray(residual, dtype=float)
    x = np.asarray(torque, dtype=float)
    w = int(window)
    n = np.minimum(np.arange(1, r.shape[0] + 1), w)[:, None].astype(float)
    srx, sxx, srr = (_window_sum(a, w) for a in (r * x, x * x, r * r))
    r1 = np.vstack([np.zeros_like(r[:1]), r[:-1]])
    x1 = np.vstack([np.zeros_like(x[:1]), x[:-1]])
    # lag products inside the window: the pair (k, k - 1) needs both in it (w - 1 pairs)
    lag = [_window_sum(a, w - 1) for a in (r * r1, r * x1 + x * r1, x * x1)]
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = srx / sxx
        rss = srr - beta * srx
        rho = (lag[0] - beta * lag[1] + beta * beta * lag[2]) / rss
        var = rss / (n - 1) / sxx * _ar1_inflation(np.nan_to_num(rho))
    bad = (n < 3) | ~(sxx > 0)
    est = np.where(bad, np.nan, np.clip(1.0 + beta, E_MIN, 1.0))
    std = np.where(bad, np.nan, np.sqrt(np.maximum(var, 0.0)))
    return est, std


@dataclass(frozen=True)
class FaultFit:
    """The fit of one joint's window to each fault model (:func:`fit_fault`).

    Attributes:
        kind: the chosen kind (one of :data:`KINDS`).
        estimate: the chosen model's parameter: e^ [-] for a loss of
            effectiveness, the stuck torque c [N m], the bias b [N m], the lock
            position [rad]; for "unknown", the least-squares e^ (unclipped).
        std: its standard error (AR(1)-corrected, see the module docstring).
        explained: fraction of the residual's energy sum r~^2 the chosen model explains [-].
        rss: the residual sum of squares of each model [N^2 m^2]:
            ``{"loss_of_effectiveness", "stuck", "bias", "general"}``.
        motion: range of the measured position over the window [rad].
    """

    kind: str
    estimate: float
    std: float
    explained: float
    rss: dict[str, float]
    motion: float


def _se(e: np.ndarray, sxx: float) -> float:
    n = e.size
    rss = float(e @ e)
    if n < 3 or not sxx > 0:
        return float("nan")
    rho = float(e[1:] @ e[:-1]) / rss if rss > 0 else 0.0
    return float(np.sqrt(rss / (n - 1) / sxx * _ar1_inflation(np.array(rho))))


def fit_fault(
    residual: np.ndarray,
    torque: np.ndarray,
    position: np.ndarray,
    *,
    step: np.ndarray | None = None,
    lock_tolerance: float = 2e-3,
    min_explained: float = 0.8,
    e_bounds: tuple[float, float] = (0.02, 1.05),
) -> FaultFit:
    """Tell a loss of effectiveness, a stuck or biased actuator and a locked joint apart.

    Rules, in order:

    1. **locked**: the measured position's range over the window is below
       ``lock_tolerance`` [rad] (the joint does not move although its residual fired);
    2. the three one-parameter models are fitted by least squares: LOE
       r~ = beta tau (e = 1 + beta), stuck r~ = c S - tau, bias r~ = b S (S the
       filters' response to a unit constant from the onset, ``step``; 1 after
       the transient); the one with the least residual sum of squares is chosen;
    3. **unknown** when the chosen model explains less than ``min_explained``
       of sum r~^2, or when it is the LOE with e^ outside ``e_bounds`` (a gain
       above 1 is not a loss; e^ ~ 0 is reported as stuck, at c ~ 0).

    Limits: the three models are told apart by how the residual co-varies
    with the torque; when the torque hardly varies over the window, LOE,
    bias and stuck all fit and the choice is decided by noise. The window
    must start after the onset transient of the filters for c and b.

    Args:
        residual: r~ of one joint over the window, shape (N,) [N m].
        torque: the regressor tau of that joint, shape (N,) [N m].
        position: measured position of that joint over the part of the window
            where a lock would show (e.g. from the detection on) [rad].
        step: the response S to a unit constant, shape (N,) [-]; ones when None.
        lock_tolerance: [rad]; keep it well above the encoder noise (about 6 sigma
            is the range of pure noise over a few hundred samples).
        min_explained: [-] in (0, 1).
        e_bounds: plausible effectiveness for the LOE model [-].
    """
    r = np.asarray(residual, dtype=float).ravel()
    x = np.asarray(torque, dtype=float).ravel()
    q = np.asarray(position, dtype=float).ravel()
    motion = float(np.ptp(q)) if q.size else 0.0
    n = r.size
    S = np.ones(n) if step is None else np.asarray(step, dtype=float).ravel()
    sxx = float(x @ x)
    sss = float(S @ S)
    energy = float(r @ r)
    beta = float(r @ x) / sxx if sxx > 0 else 0.0
    c = float((r + x) @ S) / sss if sss > 0 else 0.0
    b = float(r @ S) / sss if sss > 0 else 0.0
    e_loe = r - beta * x
    e_stuck = r + x - c * S
    e_bias = r - b * S
    A = np.column_stack([S, x])
    coef, *_ = np.linalg.lstsq(A, r, rcond=None) if n >= 2 else (np.zeros(2),)
    e_gen = r - A @ coef
    rss = {
        "loss_of_effectiveness": float(e_loe @ e_loe),
        "stuck": float(e_stuck @ e_stuck),
        "bias": float(e_bias @ e_bias),
        "general": float(e_gen @ e_gen),
    }
    ones = sss
    if motion < lock_tolerance:
        return FaultFit("locked", float(np.mean(q)), float(np.std(q)), 1.0, rss, motion)
    kind = min(("loss_of_effectiveness", "stuck", "bias"), key=rss.__getitem__)
    explained = 1.0 - rss[kind] / energy if energy > 0 else 0.0
    if kind == "loss_of_effectiveness":
        est, std = 1.0 + beta, _se(e_loe, sxx)
        if est < e_bounds[0]:
            kind, est, std = "stuck", c, _se(e_stuck, ones)
    elif kind == "stuck":
        est, std = c, _se(e_stuck, ones)
    else:
        est, std = b, _se(e_bias, ones)
    if explained < min_explained or (
        kind == "loss_of_effectiveness" and not e_bounds[0] <= est <= e_bounds[1]
    ):
        kind, est, std = "unknown", 1.0 + beta, _se(e_loe, sxx)
    if kind == "loss_of_effectiveness":
        est = float(np.clip(est, E_MIN, 1.0))
    return FaultFit(kind, float(est), float(std), float(explained), rss, motion)


def classify(
    residual: np.ndarray, torque: np.ndarray, position: np.ndarray, **options: float
) -> str:
    """The kind alone (:func:`fit_fault`)."""
    return fit_fault(residual, torque, position, **options).kind  # type: ignore[arg-type]
