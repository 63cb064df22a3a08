"""The paper's two-link case written by hand: what a user would write instead of ftc_pin.

Plain Python floats, the closed-form 2x2 dynamics of the paper, the same law, RK4 and
zero-order hold as ftc_pin; :mod:`run` times it against ``simulate`` and compares the
trajectories.
"""

from __future__ import annotations

import math

import numpy as np

from ftc_pin import DSMCGains

P = (2.9, 0.76, 0.87, 3.04, 0.87)


def analytic_paper_case(
    gains: DSMCGains, dt: float, duration: float, e2: float = 0.2, t_fault: float = 10.0
):
    """What a user would write instead: the paper's two-link law, closed-form dynamics,
    plain Python floats, the same RK4 and zero-order hold as ftc_pin."""
    p1, p2, p3, p4, p5 = P
    g0 = 9.8
    l1 = l2 = float(gains.l)
    rho1, rho2, mu, beta, eps = gains.rho1, gains.rho2, gains.mu, gains.beta, gains.eps
    lam1, lam2 = gains.lambda1, gains.lambda2
    q1 = q2 = v1 = v2 = 0.0
    chi1 = chi2 = 0.0
    K = gains.K0
    xi = gains.xi0
    sin, cos, sqrt, copysign = math.sin, math.cos, math.sqrt, math.copysign
    w_ref = math.pi
    steps = int(round(duration / dt))
    out = np.empty((steps + 1, 2))
    h = dt

    def acc(q1, q2, v1, v2, u1, u2):
        c2, s2 = cos(q2), sin(q2)
        h11 = p1 + p2 + 2 * p3 * c2
        h12 = p2 + p3 * c2
        h22 = p2
        n1 = (
            -p3 * v2 * s2 * v1
            - p3 * (v1 + v2) * s2 * v2
            + p4 * g0 * cos(q1)
            + p5 * g0 * cos(q1 + q2)
        )
        n2 = p3 * v1 * s2 * v1 + p5 * g0 * cos(q1 + q2)
        b1 = u1 + 0.2 * sin(v1) - n1
        b2 = u2 + 0.2 * sin(v2) - n2
        det = h11 * h22 - h12 * h12
        return (h22 * b1 - h12 * b2) / det, (h11 * b2 - h12 * b1) / det

    for k in range(steps + 1):
        t = k * dt
        out[k, 0] = q1
        out[k, 1] = q2
        s = sin(w_ref * t)
        c = cos(w_ref * t)
        qd1, qd2 = 0.7 * s, s
        vd1, vd2 = 0.7 * w_ref * c, w_ref * c
        ad1, ad2 = -0.7 * w_ref * w_ref * s, -w_ref * w_ref * s
        ez1, ez2 = v1 - vd1, v2 - vd2
        S1 = l1 * (q1 - qd1) + ez1
        S2 = l2 * (q2 - qd2) + ez2
        J1, J2 = S1 + chi1, S2 + chi2
        cd1 = copysign(sqrt(abs(S1)), S1) * rho1 - rho2 * copysign(sqrt(abs(J1)), J1)
        cd2 = copysign(sqrt(abs(S2)), S2) * rho1 - rho2 * copysign(sqrt(abs(J2)), J2)
        f1 = l1 * ez1 + cd1 - ad1
        f2 = l2 * ez2 + cd2 - ad2
        c2, s2 = cos(q2), sin(q2)
        h11 = p1 + p2 + 2 * p3 * c2
        h12 = p2 + p3 * c2
        h22 = p2
        C11, C12 = -p3 * v2 * s2, -p3 * (v1 + v2) * s2
        C21, C22 = p3 * v1 * s2, 0.0
        G1 = p4 * g0 * cos(q1) + p5 * g0 * cos(q1 + q2)
        G2 = p5 * g0 * cos(q1 + q2)
        d1, d2 = J1 - v1, J2 - v2
        w1 = h11 * f1 + h12 * f2 + C11 * d1 + C12 * d2 - G1
        w2 = h12 * f1 + h22 * f2 + C21 * d1 + C22 * d2 - G2
        delta = max(abs(w1), abs(w2)) + K + eps
        gain = (xi - 1.0) * delta + K
        sg1 = 0.0 if J1 == 0 else copysign(1.0, J1)
        sg2 = 0.0 if J2 == 0 else copysign(1.0, J2)
        u1 = -(sg1 * gain + w1)
        u2 = -(sg2 * gain + w2)
        aJ1, aJ2 = abs(J1), abs(J2)
        sumJ = aJ1 + aJ2
        size = max(aJ1, aJ2)
        if size >= lam1:
            K = K + dt * mu * sumJ
        if size >= lam2:
            xi += dt * beta * delta * sumJ
        chi1 += dt * cd1
        chi2 += dt * cd2
        if k == steps:
            break
        if t >= t_fault:
            u2 *= e2
        a1 = acc(q1, q2, v1, v2, u1, u2)
        a2 = acc(
            q1 + 0.5 * h * v1, q2 + 0.5 * h * v2, v1 + 0.5 * h * a1[0], v2 + 0.5 * h * a1[1], u1, u2
        )
        k2v = (v1 + 0.5 * h * a1[0], v2 + 0.5 * h * a1[1])
        a3 = acc(
            q1 + 0.5 * h * k2v[0],
            q2 + 0.5 * h * k2v[1],
            v1 + 0.5 * h * a2[0],
            v2 + 0.5 * h * a2[1],
            u1,
            u2,
        )
        k3v = (v1 + 0.5 * h * a2[0], v2 + 0.5 * h * a2[1])
        a4 = acc(q1 + h * k3v[0], q2 + h * k3v[1], v1 + h * a3[0], v2 + h * a3[1], u1, u2)
        k4v = (v1 + h * a3[0], v2 + h * a3[1])
        q1 += h / 6.0 * (v1 + 2.0 * k2v[0] + 2.0 * k3v[0] + k4v[0])
        q2 += h / 6.0 * (v2 + 2.0 * k2v[1] + 2.0 * k3v[1] + k4v[1])
        v1 += h / 6.0 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
        v2 += h / 6.0 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
    return out
