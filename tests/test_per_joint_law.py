"""The per-joint generalisation: against a plain closed-form version, and on the Panda at 1 kHz."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_pin import AdaptiveDSMC, DSMCGains, GainError
from ftc_pin.studies.panda import panda_fault_scenario

from .test_robot_dynamics import paper_terms

GAINS = DSMCGains(
    l=(2.0, 3.0), rho1=2.0, rho2=5.0, mu=0.5, beta=0.1, eps=1.0, lambda1=0.05, lambda2=0.08, K0=0.3
)


class ReferencePerJoint:
    """docs/per_joint_law.md line by line, with the paper's closed-form H, C, G."""

    def __init__(self, g, dt, layer=None, c=2.0, effort=None):
        self.g, self.dt, self.layer, self.c, self.effort = g, dt, layer, c, effort
        self.l = g.l_vector(2)
        self.chi = np.zeros(2)
        self.K = np.full(2, g.K0)
        self.xi = np.full(2, g.xi0)

    def update(self, q, v, qd, vd, ad):
        g, l = self.g, self.l
        S = (v - vd) + l * (q - qd)
        J = S + self.chi
        chi_dot = g.rho1 * np.sqrt(np.abs(S)) * np.sign(S) - g.rho2 * np.sqrt(np.abs(J)) * np.sign(
            J
        )
        f = -ad + l * (v - vd) + chi_dot
        H, C, G = paper_terms(q, v)
        w = (-C @ v - G) + H @ f + C @ J
        tau = np.empty(2)
        free = np.ones(2, dtype=bool)
        for i in range(2):
            delta = abs(w[i]) + self.K[i] + g.eps
            gain = (self.xi[i] - 1.0) * delta + self.K[i]
            if self.layer is None:
                s = np.sign(J[i])
            else:
                phi = self.c * self.dt * np.linalg.inv(H)[i, i] * gain
                s = np.clip(J[i] / max(phi, 1e-9), -1, 1)
            tau[i] = -w[i] - gain * s
            if self.effort is not None and abs(tau[i]) > self.effort[i]:
                tau[i] = np.sign(tau[i]) * self.effort[i]
                free[i] = False
            if abs(J[i]) >= g.lambda1 and free[i]:
                self.K[i] += self.dt * g.mu * abs(J[i])
            if abs(J[i]) >= g.lambda2 and free[i]:
                self.xi[i] += self.dt * g.beta * delta * abs(J[i])
        self.chi = self.chi + self.dt * chi_dot
        return tau


@pytest.mark.parametrize("backend", ["python", "numba"])
@pytest.mark.parametrize("layer, clip", [(None, False), ("auto", False), ("auto", True)])
def test_per_joint_matches_plain_closed_form(request, two_link, rng, layer, clip, backend):
    """Both execution paths of the law kernel against the reference; Python always runs."""
    if backend == "numba":
        request.getfixturevalue("compiled")
    dt = 1e-3
    ctrl = AdaptiveDSMC(
        two_link,
        GAINS,
        dt,
        law="per_joint",
        boundary_layer=layer,
        clip_to_effort=clip,
        backend=backend,
    )
    assert ctrl.backend == backend
    ref = ReferencePerJoint(GAINS, dt, layer, effort=two_link.effort_limit if clip else None)
    scale = 40.0 if clip else 2.0  # large errors make the torque hit the 500 N m limit
    for _ in range(300):
        q, v, qd, vd = (rng.uniform(-2, 2, 2) for _ in range(4))
        ad = rng.uniform(-scale, scale, 2) * 10
        np.testing.assert_allclose(
            ctrl.update(q, v, qd, vd, ad), ref.update(q, v, qd, vd, ad), rtol=1e-11, atol=1e-9
        )
        np.testing.assert_allclose(ctrl.K_hat, ref.K, rtol=1e-12)
        np.testing.assert_allclose(ctrl.xi_hat, ref.xi, rtol=1e-12)
    assert ctrl.xi_hat.shape == (2,) and np.all(ctrl.xi_hat > GAINS.xi0)  # it adapted


def test_auto_layer_on_paper_law_and_bad_options(two_link):
    ctrl = AdaptiveDSMC(two_link, GAINS, 1e-3, boundary_layer="auto")
    tau = ctrl.update(np.zeros(2), np.zeros(2), np.ones(2) * 0.1, np.zeros(2), np.zeros(2))
    assert np.all(np.isfinite(tau))
    with pytest.raises(GainError, match="law"):
        AdaptiveDSMC(two_link, GAINS, 1e-3, law="scalar")
    with pytest.raises(GainError, match="layer_scale"):
        AdaptiveDSMC(two_link, GAINS, 1e-3, boundary_layer="auto", layer_scale=0.3)
    with pytest.raises(GainError, match="boundary_layer"):
        AdaptiveDSMC(two_link, GAINS, 1e-3, boundary_layer="wide")


def test_per_joint_law_tracks_panda_at_1khz_through_half_effectiveness(panda):
    """The Panda issue's target: 1 kHz, e = 0.5 on joint 2 from 3 s, disturbance 0.2 sin(q'),
    within the effort limits. Band (the issue's): |z_i| <= 0.01 rad on every joint over the
    last 2 s and before the fault."""
    band = 0.01
    sc = panda_fault_scenario(robot=panda, dt=1e-3)
    (fault,) = sc.faults
    onset, faulted = fault.onset, panda.joint_index(fault.joint)
    res = sc.run()
    end = res.t[-1]
    assert res.max_error(0.0, onset).max() <= band
    # the fault does knock joint 2 out of the band: the recovery below is not vacuous
    assert res.max_error(onset, onset + 1.0)[faulted] > band
    assert res.max_error(end - 2.0, end).max() <= band
    assert np.all(np.abs(res.tau_cmd) <= panda.effort_limit + 1e-9)
    xi = res.controller_states["xi_hat"]
    k = np.searchsorted(res.t, onset)
    # K0 holds J inside the dead zones before the fault (DSMCGains.panda_1khz): no estimate moves
    np.testing.assert_array_equal(xi[: k + 1], sc.controller.gains.xi0)
    # after it, the faulted joint's own estimate is the one that grows most
    growth = xi[-1] - xi[k]
    assert growth[faulted] > 0.0
    assert growth[faulted] > np.delete(growth, faulted).max()


def test_paper_law_on_panda_at_1khz_diverges_and_says_when(panda):
    """The paper's scalar law does not survive this fault at 1 kHz (docs/panda.md): the run
    stops with a DivergenceError, after the onset, that names the time and the joint."""
    from ftc_pin import DivergenceError

    sc = panda_fault_scenario(robot=panda, dt=1e-3, law="paper", gains=DSMCGains.two_link_tuned())
    (fault,) = sc.faults
    with pytest.raises(DivergenceError, match=r"diverged at t = [\d.]+ s \(step \d+\)") as exc:
        sc.run()
    assert fault.onset < exc.value.time < sc.duration
    assert exc.value.step == round(exc.value.time / sc.dt)
    assert exc.value.joint in panda.joint_names
