"""Compiled kernel of the DSMC vector algebra (numba), used when numba is installed.

One call does, for n joints, everything of :meth:`AdaptiveDSMC.update` after
Pinocchio has computed H, C and G: the surfaces, chi', f, w, the switching
gain (scalar or per joint), the switching function, the torque, the finiteness
check and the Euler step of chi, K_hat and xi_hat. It follows the numpy form in
``controller.py`` operation by operation, and the tests compare the two to 1e-12.

Layout of ``p`` (float64): l[0:n], rho1, rho2, eps, mu, beta, lambda1, lambda2,
dt, phi, layer_scale, then the flags per_joint, switch (0 sgn, 1 fixed layer,
2 auto layer), dead_zone (0 inf, 1 one-norm, 2 all), clip, adapt, then the
effort limits lim[0:n]. (Few arguments: numba's dispatch cost grows with each.)
``st``: chi[0:n], then K_hat, xi_hat (1 value each, or n values per joint).
"""

from __future__ import annotations

import math

import numpy as np

try:  # pragma: no cover - exercised when numba is installed
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        def wrap(f):
            return f

        return wrap


@njit(cache=True)
def dsmc_step(q, v, qr, vr, ar, H, C, G, F, minv, st, p, tau):  # pragma: no cover
    n = q.shape[0]
    per_joint = p[n + 10] == 1.0
    switch = int(p[n + 11])
    dz = int(p[n + 12])
    clip = p[n + 13] == 1.0
    adapt = p[n + 14] == 1.0
    lim = p[n + 15 :]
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
    for i in range(n):
        st[i] += dt * cd[i]
    return 0


@njit(cache=True)
def rk4_stage(q, v, vk, ak, c, q_out, v_out):  # pragma: no cover
    """q_out = q + c vk, v_out = v + c ak (one RK4 stage from the step's start q, v)."""
    for i in range(q.shape[0]):
        q_out[i] = q[i] + c * vk[i]
        v_out[i] = v[i] + c * ak[i]


@njit(cache=True)
def rk4_combine(q, v, v2, v3, v4, a1, a2, a3, a4, h6):  # pragma: no cover
    """In place: q += h/6 (v + 2 v2 + 2 v3 + v4), v += h/6 (a1 + 2 a2 + 2 a3 + a4)."""
    for i in range(q.shape[0]):
        q[i] = q[i] + h6 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        v[i] = v[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
