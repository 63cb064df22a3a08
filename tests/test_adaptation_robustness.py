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
