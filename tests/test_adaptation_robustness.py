"""Leakage (sigma-modification) and projection of the adaptive estimates, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_pin import AdaptiveDSMC, DSMCGains, GainError

DT = 1e-3


@pytest.mark.parametrize("law", ["paper", "per_joint"])
@pytest.mark.parametrize("backend", ["python", "auto"])
def test_leakage_decays_the_estimates_geometrically_inside_the_dead_zone(two_link, law, backend):
    sigma = 5.0
    ctrl = AdaptiveDSMC(
        two_link, DSMCGains.two_link_tuned(), DT, law=law, leakage=sigma, backend=backend
    )
    ctrl.set_state(K_hat=2.0, xi_hat=3.0)
    z = np.zeros(2)
    k = 200
    for _ in range(k):
        ctrl.update(z, z, z, z, z)  # J = 0: inside the dead zone, no adaptation
    g = ctrl.gains
    factor = (1.0 - DT * sigma) ** k
    np.testing.assert_allclose(ctrl.xi_hat, g.xi0 + (3.0 - g.xi0) * factor, rtol=1e-12)
    np.testing.assert_allclose(ctrl.K_hat, g.K0 + (2.0 - g.K0) * factor, rtol=1e-12)


def test_without_leakage_the_estimates_stay_put_inside_the_dead_zone(two_link):
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), DT)
    ctrl.set_state(K_hat=2.0, xi_hat=3.0)
    z = np.zeros(2)
    for _ in range(50):
        ctrl.update(z, z, z, z, z)
    assert ctrl.xi_hat == 3.0 and ctrl.K_hat == 2.0


@pytest.mark.parametrize("law", ["paper", "per_joint"])
def test_projection_bounds_the_estimates(two_link, law):
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), DT, law=law, xi_max=2.5, K_max=0.3)
    far = np.array([1.0, -1.0])  # a large error: both laws adapt every step
    z = np.zeros(2)
    seen = []
    for _ in range(500):
        ctrl.update(far, z, z, z, z)
        seen.append((np.max(ctrl.xi_hat), np.max(ctrl.K_hat)))
    xi, K = np.array(seen).T
    assert xi.max() == 2.5 and K.max() == 0.3  # reached, never passed
    free = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), DT, law=law)
    for _ in range(500):
        free.update(far, z, z, z, z)
    assert np.max(free.xi_hat) > 2.5  # the bound is what stopped it


@pytest.mark.parametrize(
    "kw", [{"leakage": -1.0}, {"leakage": float("nan")}, {"xi_max": 0.5}, {"K_max": -1.0}]
)
def test_bad_robustness_options_are_refused_by_name(two_link, kw):
    with pytest.raises(GainError, match=next(iter(kw))):
        AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), DT, **kw)


def test_the_auto_layer_refuses_a_scale_below_its_contraction_bound(panda):
    from ftc_pin.control.workspace import layer_scale_bound

    bound = layer_scale_bound(panda)
    assert 1.0 < bound < 2.0  # a coupled H: above the diagonal case's 0.5 x 2 = 1
    with pytest.raises(GainError, match=r"layer_scale.*c > 1\.\d+"):
        AdaptiveDSMC(
            panda,
            DSMCGains.panda_1khz(),
            DT,
            law="per_joint",
            boundary_layer="auto",
            layer_scale=0.99 * bound,
        )
    AdaptiveDSMC(
        panda,
        DSMCGains.panda_1khz(),
        DT,
        law="per_joint",
        boundary_layer="auto",
        layer_scale=1.01 * bound,
    )


def test_the_contraction_bound_is_exact_for_the_inner_map(two_link):
    """At c just above mu_max / 2 the map I - M D^-1 / c has spectral radius < 1; below, > 1."""
    from ftc_pin.control.workspace import layer_scale_bound

    q = np.array([0.3, 0.2])
    M = np.linalg.inv(two_link.mass_matrix(q))
    D = np.diag(np.diag(M))
    mu = np.linalg.eigvals(np.linalg.inv(np.sqrt(D)) @ M @ np.linalg.inv(np.sqrt(D))).real.max()
    for c, inside in ((0.51 * mu, True), (0.49 * mu, False)):
        rho = np.abs(np.linalg.eigvals(np.eye(2) - M @ np.linalg.inv(D) / c)).max()
        assert (rho < 1.0) == inside
    assert layer_scale_bound(two_link) >= mu / 2 - 1e-12
