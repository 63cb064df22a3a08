"""The adaptive DSMC law, written once: one control period for n joints.

This is the only implementation of the law in ftc_pin.
:class:`~ftc_pin.control.dsmc.AdaptiveDSMC` computes H, C, G (and H^-1 for the
``"auto"`` layer) with Pinocchio, then calls :func:`dsmc_step`, which does
the rest: the surfaces, chi', f, w = g + H f + C J, the switching gain
(scalar or per joint), the switching function, the torque, effort clipping,
the finiteness check and the explicit-Euler step of chi, K_hat and xi_hat.
It is compiled by numba when numba is installed and runs as plain Python
otherwise (:mod:`ftc_pin._jit`); the two give identical results.

With z = q - q_d (equation numbers of the paper, typos fixed as in docs/paper_notes.md)::

    S      = z' + l z                                                  (5)
    J      = S + chi                                                   (7)
    chi'   = rho1 |S|^0.5 sgn(S) - rho2 |J|^0.5 sgn(J)    (element-wise)
    f      = -q_d'' + l (q' - q_d') + chi'
    w      = g + H f + C J,   g = -C q' - G - F                        (3)
    delta  = ||w||_inf + K_hat + eps            (per joint: |w_i| + K_hat_i + eps)
    gain   = (xi_hat - 1) delta + K_hat        (gamma + K_hat)
    tau    = -w - gain s(J),   s = sgn, or sat(J / phi) in a boundary layer (15)
    K_hat' = mu sum|J_i|            while ||J|| >= lambda1, else 0     (39)
    xi_hat'= beta delta sum|J_i|    while ||J|| >= lambda2, else 0     (40)

Optional robustness of the adaptation (off by default, which is the paper):
sigma-modification, K_hat' -= sigma (K_hat - K0) and xi_hat' -= sigma (xi_hat -
xi0) (Ioannou and Kokotovic 1983; Ioannou and Sun, Robust Adaptive Control,
1996, sec. 8.4), which keeps the estimates bounded when noise or an
unmodelled term keeps |J| above the dead zone; and projection onto
K_hat <= K_max, xi_hat <= xi_max (Pomet and Praly 1992), a known bound on
the fault (xi = 1 / e <= 1 / e_min).

Layout of ``p`` (float64), built by :func:`pack_parameters`: l[0:n], rho1,
rho2, eps, mu, beta, lambda1, lambda2, dt, phi, layer_scale, then the flags
per_joint, switch (0 sgn, 1 fixed layer, 2 auto layer), dead_zone (0 inf,
1 one-norm, 2 all), clip, adapt, then the leakage sigma [1/s], the rest
values K0 and xi0 it leaks towards, the projection bounds K_max and xi_max,
then the effort limits lim[0:n]. ``st``:
chi[0:n], then K_hat, xi_hat (1 value each, or n values per joint).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit

__all__ = ["DEAD_ZONES", "SWITCHES", "dsmc_step", "pack_parameters"]

#: codes of the dead-zone norms in ``p``
DEAD_ZONES = ("inf", "1", "all")
#: codes of the switching functions in ``p``
SWITCHES = ("sgn", "fixed", "auto")


def pack_parameters(
    l: np.ndarray,
    *,
    rho1: float,
    rho2: float,
    eps: float,
    mu: float,
    beta: float,
    lambda1: float,
    lambda2: float,
    dt: float,
    phi: float,
    layer_scale: float,
    per_joint: bool,
    switch: str,
    dead_zone: str,
    clip: bool,
    adapt: bool,
    effort_limit: np.ndarray,
    leakage: float = 0.0,
    K_rest: float = 0.0,
    xi_rest: float = 1.0,
    K_max: float = math.inf,
    xi_max: float = math.inf,
) -> np.ndarray:
    """The parameter vector ``p`` of :func:`dsmc_step` (few arguments: cheap numba dispatch)."""
    return np.concatenate(
        (
            np.asarray(l, dtype=float),
            [rho1, rho2, eps, mu, beta, lambda1, lambda2, dt, phi, layer_scale],
            [
                float(per_joint),
                float(SWITCHES.index(switch)),
                float(DEAD_ZONES.index(dead_zone)),
                float(clip),
                float(adapt),
            ],
            [leakage, K_rest, xi_rest, K_max, xi_max],
            np.asarray(effort_limit, dtype=float),
        )
    ).astype(float)


@jit
def dsmc_step(q, v, qr, vr, ar, H, C, G, F, minv, st, p, tau):
    """One control period of the law: write the torque into ``tau``, advance ``st`` in place.

    Args: measured q, v; reference qr, vr, ar; H, C, G, F of the controller's
    model at (q, v); ``minv`` = H^-1 (read only by the ``"auto"`` layer);
    ``st`` the states; ``p`` from :func:`pack_parameters`; ``tau`` the output.
    Returns 1 (states untouched) if the torque is not finite, else 0.
    """
    n = q.shape[0]
    per_joint = p[n + 10] == 1.0
    switch = int(p[n + 11])
    dz = int(p[n + 12])
    clip = p[n + 13] == 1.0
    adapt = p[n + 14] == 1.0
    sigma = p[n + 15]
    K_rest = p[n + 16]
    xi_rest = p[n + 17]
    K_max = p[n + 18]
    xi_max = p[n + 19]
    lim = p[n + 20 :]
    rho1 = p[n]
    rho2 = p[n + 1]
    eps = p[n + 2]
    mu = p[n + 3]
    beta = p[n + 4]
    lam1 = p[n + 5]
    lam2 = p[n + 6]
    dt = p[n + 7]
    phi_fixed = p[n + 8]
    scale = p[n + 9]
    J = np.empty(n)
    cd = np.empty(n)
    f = np.empty(n)
    d = np.empty(n)
    w = np.empty(n)
    delta = np.empty(n)
    free = np.ones(n, dtype=np.bool_)
    for i in range(n):
        ez = v[i] - vr[i]
        S = p[i] * (q[i] - qr[i]) + ez
        J[i] = S + st[i]
        cd[i] = math.copysign(math.sqrt(abs(S)), S) * rho1 - rho2 * math.copysign(
            math.sqrt(abs(J[i])), J[i]
        )
        f[i] = p[i] * ez + cd[i] - ar[i]
        d[i] = J[i] - v[i]
    # w = g + H f + C J = H f + C (J - q') - G - F
    wmax = 0.0
    for i in range(n):
        hf = 0.0
        cj = 0.0
        for k in range(n):
            hf += H[i, k] * f[k]
            cj += C[i, k] * d[k]
        w[i] = hf + cj - G[i] - F[i]
        wmax = max(wmax, abs(w[i]))
    sumJ = 0.0
    maxJ = 0.0
    minJ = math.inf
    for i in range(n):
        a = abs(J[i])
        sumJ += a
        maxJ = max(maxJ, a)
        minJ = min(minJ, a)
    total = 0.0
    for i in range(n):
        if per_joint:
            delta[i] = abs(w[i]) + st[n + i] + eps
            gain = (st[2 * n + i] - 1.0) * delta[i] + st[n + i]
        else:
            delta[i] = wmax + st[n] + eps
            gain = (st[n + 1] - 1.0) * delta[i] + st[n]
        if switch == 0:
            s = 0.0 if J[i] == 0.0 else math.copysign(1.0, J[i])
        else:
            if switch == 2:
                phi = max(scale * dt * minv[i, i] * gain, 1e-9)
            else:
                phi = phi_fixed
            s = min(max(J[i] / phi, -1.0), 1.0)
        t = -(s * gain + w[i])
        if clip:
            t2 = min(max(t, -lim[i]), lim[i])
            free[i] = t2 == t
            t = t2
        tau[i] = t
        total += t * t
    if not total < math.inf:
        return 1
    if adapt:
        if per_joint:
            for i in range(n):
                a = abs(J[i])
                if free[i] and a >= lam1:
                    st[n + i] = st[n + i] + (dt * mu) * a
                if free[i] and a >= lam2:
                    st[2 * n + i] = st[2 * n + i] + (dt * beta) * (delta[i] * a)
        else:
            size = maxJ if dz == 0 else (sumJ if dz == 1 else minJ)
            K0 = st[n]
            if size >= lam1:
                st[n] = K0 + dt * mu * sumJ
            if size >= lam2:
                st[n + 1] += dt * beta * delta[0] * sumJ
        m = n if per_joint else 1
        for e in range(m):
            if sigma > 0.0:  # sigma-modification: leak towards the rest values
                st[n + e] -= dt * sigma * (st[n + e] - K_rest)
                st[n + m + e] -= dt * sigma * (st[n + m + e] - xi_rest)
            if st[n + e] > K_max:  # projection onto the stated bounds
                st[n + e] = K_max
            if st[n + m + e] > xi_max:
                st[n + m + e] = xi_max
    for i in range(n):
        st[i] += dt * cd[i]
    return 0
