"""AdaptiveDSMC computes the paper's law (against a plain closed-form version), validates its
input and gains, and keeps its states intact on bad input."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_pin import AdaptiveDSMC, DimensionError, DSMCGains, GainError, NonFiniteError

from .test_robot_dynamics import paper_terms


class ReferenceDSMC:
    """The law of Theorem 4 + dead zones, written line by line with the paper's closed-form
    two-link H, C, G (no Pinocchio): the readable reference the optimised code must match."""

    def __init__(self, gains, dt, dead_zone="inf", boundary_layer=None):
        self.g, self.dt, self.dz, self.phi = gains, dt, dead_zone, boundary_layer
        self.l = gains.l_vector(2)
        self.chi = np.zeros(2)
        self.K_hat = gains.K0
        self.xi_hat = gains.xi0

    def update(self, q, v, qd, vd, ad):
        g, l = self.g, self.l
        z = q - qd
        zd = v - vd
        S = zd + l * z
        J = S + self.chi
        chi_dot = np.array(
            [
                g.rho1 * abs(S[i]) ** 0.5 * np.sign(S[i])
                - g.rho2 * abs(J[i]) ** 0.5 * np.sign(J[i])
                for i in range(2)
            ]
        )
        f = -ad + l * (v - vd) + chi_dot
        H, C, G = paper_terms(q, v)
        gq = -C @ v - G  # F = 0 on the bundled arm
        w = gq + H @ f + C @ J
        delta = np.max(np.abs(w)) + self.K_hat + g.eps
        gamma = (self.xi_hat - 1.0) * delta
        sw = np.sign(J) if self.phi is None else np.clip(J / self.phi, -1, 1)
        tau = -gq - H @ f - C @ J - gamma * sw - self.K_hat * sw
        size = {"inf": np.max(np.abs(J)), "1": np.sum(np.abs(J)), "all": np.min(np.abs(J))}[self.dz]
        if size >= g.lambda1:
            self.K_hat += self.dt * g.mu * np.sum(np.abs(J))
        if size >= g.lambda2:
            self.xi_hat += self.dt * g.beta * delta * np.sum(np.abs(J))
        self.chi = self.chi + self.dt * chi_dot
        return tau


GAINS = DSMCGains(
    l=(2.0, 3.0), rho1=2.0, rho2=5.0, mu=0.5, beta=0.1, eps=1.0, lambda1=0.05, lambda2=0.08
)


@pytest.mark.parametrize("backend", ["python", "numba"])
@pytest.mark.parametrize("dead_zone", ["inf", "1", "all"])
@pytest.mark.parametrize("phi", [None, 0.05])
def test_matches_plain_closed_form_law(request, two_link, rng, dead_zone, phi, backend):
    """Both execution paths of the law kernel (tests/test_law_backends.py) against the
    reference; the Python one always runs."""
    if backend == "numba":
        request.getfixturevalue("compiled")
    dt = 1e-3
    ctrl = AdaptiveDSMC(
        two_link, GAINS, dt, dead_zone=dead_zone, boundary_layer=phi, backend=backend
    )
    assert ctrl.backend == backend
    ref = ReferenceDSMC(GAINS, dt, dead_zone, phi)
    for _ in range(300):
        q, v, qd, vd, ad = (rng.uniform(-2, 2, 2) for _ in range(5))
        np.testing.assert_allclose(
            ctrl.update(q, v, qd, vd, ad), ref.update(q, v, qd, vd, ad), rtol=1e-12, atol=1e-10
        )
        np.testing.assert_allclose(ctrl.chi, ref.chi, rtol=1e-12, atol=1e-14)
        assert ctrl.K_hat == pytest.approx(ref.K_hat, rel=1e-12)
        assert ctrl.xi_hat == pytest.approx(ref.xi_hat, rel=1e-12)
    assert ctrl.xi_hat > GAINS.xi0 and ctrl.K_hat > GAINS.K0  # the adaptation did run


def test_zero_error_gives_model_torque_and_no_adaptation(two_link):
    """On the reference with chi = 0: J = 0, so tau = H q_d'' + C q' + G and nothing adapts."""
    ctrl = AdaptiveDSMC(two_link, GAINS, 1e-3)
    q = np.array([0.3, -0.4])
    v = np.array([0.5, 1.0])
    a = np.array([-1.0, 2.0])
    tau = ctrl.update(q, v, q, v, a)
    np.testing.assert_allclose(tau, two_link.rnea(q, v, a), atol=1e-12)
    assert ctrl.K_hat == 0.0 and ctrl.xi_hat == 1.0
    np.testing.assert_array_equal(ctrl.chi, 0.0)


def test_reset_restores_initial_states(two_link, rng):
    ctrl = AdaptiveDSMC(two_link, GAINS.replace(K0=0.3, xi0=1.5), 1e-3)
    for _ in range(10):
        ctrl.update(*(rng.normal(size=2) for _ in range(5)))
    ctrl.reset()
    assert ctrl.K_hat == 0.3 and ctrl.xi_hat == 1.5 and ctrl.time == 0.0
    np.testing.assert_array_equal(ctrl.chi, 0.0)


def test_clip_to_effort(two_link):
    ctrl = AdaptiveDSMC(two_link, GAINS, 1e-3, clip_to_effort=True)
    tau = ctrl.update(np.zeros(2), np.zeros(2), np.ones(2) * 3, np.zeros(2), np.ones(2) * 1e4)
    np.testing.assert_array_equal(np.abs(tau), two_link.effort_limit)


def test_wrong_size_raises(two_link):
    ctrl = AdaptiveDSMC(two_link, GAINS, 1e-3)
    z = np.zeros(2)
    with pytest.raises(DimensionError, match=r"v_ref has shape \(3,\), expected \(2,\)"):
        ctrl.update(z, z, z, np.zeros(3), z)


def test_nan_input_raises_and_keeps_state(two_link, rng):
    ctrl = AdaptiveDSMC(two_link, GAINS, 1e-3)
    for _ in range(5):
        ctrl.update(*(rng.normal(size=2) for _ in range(5)))
    before = (ctrl.chi.copy(), ctrl.K_hat, ctrl.xi_hat, ctrl.time)
    with pytest.raises(NonFiniteError, match=r"q is not finite at joint 'joint2' \(index 1\): nan"):
        ctrl.update(np.array([0.0, np.nan]), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(ctrl.chi, before[0])
    assert (ctrl.K_hat, ctrl.xi_hat, ctrl.time) == before[1:]


@pytest.mark.parametrize(
    "change, match",
    [
        ({"rho2": 2.0}, r"rho2 = 2.0 is invalid: expected a value different from rho1"),
        ({"mu": 0.0}, r"mu = 0.0 is invalid: expected a finite number > 0"),
        ({"eps": -1.0}, r"eps = -1.0 is invalid"),
        ({"l": (1.0, -2.0)}, r"l\[1\] = -2.0 is invalid"),
        ({"lambda1": float("nan")}, r"lambda1 = nan is invalid"),
        ({"xi0": 0.5}, r"xi0 = 0.5 is invalid: expected a finite number >= 1"),
        ({"K0": -1}, r"K0 = -1 is invalid"),
    ],
)
def test_bad_gains_raise(change, match):
    with pytest.raises(GainError, match=match):
        GAINS.replace(**change)


def test_l_length_must_match_joints(panda):
    with pytest.raises(GainError, match=r"l = \(2.0, 3.0\) is invalid: expected one value or 7"):
        AdaptiveDSMC(panda, GAINS, 1e-3)


def test_bad_controller_options(two_link):
    with pytest.raises(GainError, match="dt"):
        AdaptiveDSMC(two_link, GAINS, 0.0)
    with pytest.raises(GainError, match="boundary_layer"):
        AdaptiveDSMC(two_link, GAINS, 1e-3, boundary_layer=-1.0)
    with pytest.raises(GainError, match="dead_zone"):
        AdaptiveDSMC(two_link, GAINS, 1e-3, dead_zone="2")


def test_paper_preset_is_exactly_as_printed():
    g = DSMCGains.paper()
    assert (g.l, g.rho1, g.rho2, g.mu, g.beta, g.eps, g.lambda1, g.lambda2) == (
        0.001,
        0.3,
        5.0,
        0.5,
        0.1,
        1.0,
        0.05,
        0.05,
    )
    assert (g.K0, g.xi0) == (0.0, 1.0)


def test_gains_are_frozen():
    with pytest.raises(AttributeError):
        GAINS.rho1 = 3.0  # type: ignore[misc]


def test_panda_update_uses_friction(panda):
    """With q = q_d etc., tau = RNEA + F(v): the URDF damping enters the law."""
    ctrl = AdaptiveDSMC(panda, DSMCGains.paper(), 1e-3)
    q = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.5])
    v = np.full(7, 0.7)
    a = np.zeros(7)
    tau = ctrl.update(q, v, q, v, a)
    np.testing.assert_allclose(tau, panda.rnea(q, v, a) + panda.friction(v), atol=1e-10)
