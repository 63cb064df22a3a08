"""The law's two execution paths, and the law with its adaptation off (FixedDSMC).

``ftc_pin.control.law.dsmc_step`` is the only implementation of the law. With numba it is
compiled; ``python_function(dsmc_step)`` is the same source as plain Python. For every
option combination the two must give the same torques and states bit for bit (no
tolerance): both execute the same IEEE operations in the same order. The Python path also
runs alone for every combination (whether or not numba is installed), and is checked
against the closed-form references of test_controller.py / test_per_joint_law.py there.
"""

from __future__ import annotations

import itertools
import math
import pickle

import numpy as np
import pytest

from ftc_pin import (
    AdaptiveDSMC,
    DSMCGains,
    DSMCOptions,
    FixedDSMC,
    FtcPinError,
    GainError,
    LossOfEffectiveness,
    Sinusoid,
    SinusoidalVelocityDisturbance,
    Step,
    load_robot,
    simulate,
)
from ftc_pin._jit import python_function
from ftc_pin.control.law import dsmc_step, pack_parameters

GAINS = DSMCGains(
    l=2.0, rho1=2.0, rho2=5.0, mu=0.5, beta=0.1, eps=1.0, lambda1=0.05, lambda2=0.08, K0=0.3
)
STEPS = 50

OPTIONS = [
    dict(law=law, boundary_layer=layer, dead_zone=dz, clip_to_effort=clip, adapt=adapt)
    for law, layer, dz, clip, adapt in itertools.product(
        ("paper", "per_joint"),
        (None, 0.05, "auto"),
        ("inf", "1", "all"),
        (False, True),
        (True, False),
    )
]
assert len(OPTIONS) == 72


def option_id(o):
    return "-".join(
        (
            o["law"],
            f"layer={o['boundary_layer']}",
            f"dz={o['dead_zone']}",
            "clip" if o["clip_to_effort"] else "noclip",
            "adapt" if o["adapt"] else "fixed",
        )
    )


@pytest.fixture(scope="module")
def one_link():
    """The bundled arm with joint 2 locked: one joint (n = 1, the smallest case)."""
    return load_robot("two_link", gravity=9.8, locked_joints=["joint2"])


@pytest.fixture(params=["one_link", "two_link", "panda"])
def robot(request, one_link, two_link, panda):
    return {"one_link": one_link, "two_link": two_link, "panda": panda}[request.param]


def random_inputs(robot, seed):
    """STEPS tuples (q, v, q_ref, v_ref, a_ref): mostly large errors (the switching and the
    adaptation act, the torque hits the effort limits), one step in four a tiny one (inside
    the dead zones)."""
    rng = np.random.default_rng(seed)
    n = robot.nv
    out = []
    for k in range(STEPS):
        small = k % 4 == 3
        q = rng.uniform(-1.5, 1.5, n)
        v = rng.uniform(-1.5, 1.5, n)
        e = 1e-3 if small else 1.0
        qr = q + e * rng.uniform(-1.0, 1.0, n)
        vr = v + e * rng.uniform(-1.0, 1.0, n)
        ar = rng.uniform(-1.0, 1.0, n) * (600.0 if k % 2 else 30.0)
        out.append((q, v, qr, vr, ar))
    return out


def drive(ctrl, inputs):
    """Torques and state vectors after each update, as arrays (STEPS, ...)."""
    width = sum(int(np.prod(shape)) for _, shape in ctrl.state_layout())
    taus, states = [], []
    for x in inputs:
        taus.append(ctrl.update(*x))
        st = np.empty(width)
        ctrl.state_vector(st)
        states.append(st)
    return np.array(taus), np.array(states)


def initial_state(ctrl):
    st = np.empty(sum(int(np.prod(shape)) for _, shape in ctrl.state_layout()))
    ctrl.state_vector(st)
    return st


# --------------------------------------------------------------------------- both paths


@pytest.mark.parametrize("opts", OPTIONS, ids=option_id)
def test_compiled_and_python_paths_agree_bit_for_bit(compiled, robot, opts):
    a = AdaptiveDSMC(robot, GAINS, 1e-3, backend="numba", **opts)
    b = AdaptiveDSMC(robot, GAINS, 1e-3, backend="python", **opts)
    assert (a.backend, b.backend) == ("numba", "python")
    inputs = random_inputs(robot, seed=OPTIONS.index(opts))
    tau_a, st_a = drive(a, inputs)
    tau_b, st_b = drive(b, inputs)
    assert np.array_equal(tau_a, tau_b)
    assert np.array_equal(st_a, st_b)


def test_the_python_path_is_the_kernels_source(compiled):
    """``python_function`` unwraps the compiled kernel to its Python function."""
    py = python_function(dsmc_step)
    assert py is not dsmc_step and py is dsmc_step.py_func
    assert python_function(py) is py


@pytest.mark.parametrize("opts", OPTIONS, ids=option_id)
def test_python_path_for_every_option(robot, opts):
    """Runs whether or not numba is installed: finite torques; the states move exactly when
    they should: chi always, K_hat and xi_hat only with adapt (and the dead zones and the
    effort clip where they apply)."""
    ctrl = AdaptiveDSMC(robot, GAINS, 1e-3, backend="python", **opts)
    assert ctrl.backend == "python"
    n = robot.nv
    st0 = initial_state(ctrl)
    tau, st = drive(ctrl, random_inputs(robot, seed=7))
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(st))
    assert not np.array_equal(st[-1, :n], st0[:n])  # chi integrates
    est = st[:, n:]
    if opts["adapt"]:
        assert np.all(np.diff(est, axis=0) >= 0.0)  # the estimates only grow
        assert np.any(est[-1] > st0[n:])
    else:
        assert np.all(est == st0[n:])
    if opts["clip_to_effort"]:
        lim = robot.effort_limit
        assert np.all(np.abs(tau) <= lim) and np.any(np.abs(tau) == lim)


@pytest.mark.parametrize("backend", ["python", "numba"])
@pytest.mark.parametrize("law", ["paper", "per_joint"])
def test_non_finite_torque_from_finite_inputs_keeps_the_states(request, two_link, backend, law):
    """The kernel returns 1 when the torque overflows; the controller raises and the states
    (chi, K_hat, xi_hat) and time are those before the call."""
    if backend == "numba":
        request.getfixturevalue("compiled")
    ctrl = AdaptiveDSMC(two_link, GAINS, 1e-3, law=law, backend=backend)
    for x in random_inputs(two_link, seed=3)[:5]:
        ctrl.update(*x)
    before, time = initial_state(ctrl), ctrl.time
    z = np.zeros(2)
    # the Python path does this arithmetic on numpy scalars, which warn on overflow
    with np.errstate(over="ignore", invalid="ignore"):
        with pytest.raises(FtcPinError, match="non-finite torque .* from finite inputs"):
            ctrl.update(z, z, z + 0.1, z, np.array([1e308, -1e308]))
    np.testing.assert_array_equal(initial_state(ctrl), before)
    assert ctrl.time == time


# --------------------------------------------------------------------------- FixedDSMC

FIXED = DSMCGains.two_link_fixed()


def fixed_run(robot, ctrl, duration=1.0, dt=1e-3):
    return simulate(
        robot,
        ctrl,
        Sinusoid.paper(),
        duration=duration,
        dt=dt,
        faults=[LossOfEffectiveness("joint2", schedule=Step(0.4), factor=0.3)],
        disturbance=SinusoidalVelocityDisturbance(),
        progress=False,
    )


@pytest.mark.parametrize("law", ["paper", "per_joint"])
def test_fixed_dsmc_holds_k0_and_xi0_over_a_faulted_run(two_link, law):
    dt = 1e-3
    res = fixed_run(two_link, FixedDSMC(two_link, FIXED, dt, law=law))
    K, xi = res.controller_states["K_hat"], res.controller_states["xi_hat"]
    assert np.all(K == FIXED.K0) and np.all(xi == FIXED.xi0)
    # the same run adapts: the check above is not vacuous
    adaptive = fixed_run(two_link, AdaptiveDSMC(two_link, FIXED, dt, law=law))
    assert np.max(adaptive.controller_states["xi_hat"][-1]) > FIXED.xi0
    assert np.max(adaptive.controller_states["K_hat"][-1]) > FIXED.K0


@pytest.mark.parametrize("law, layer", [("paper", None), ("paper", 0.05), ("per_joint", "auto")])
def test_fixed_dsmc_is_adaptive_dsmc_without_adaptation_bit_for_bit(two_link, law, layer):
    dt = 1e-3
    kw = dict(law=law, boundary_layer=layer)
    a = fixed_run(two_link, FixedDSMC(two_link, FIXED, dt, **kw))
    b = fixed_run(two_link, AdaptiveDSMC(two_link, FIXED, dt, adapt=False, **kw))
    for name in ("tau_cmd", "tau_applied", "q", "v"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in ("chi", "K_hat", "xi_hat"):
        assert np.array_equal(a.controller_states[name], b.controller_states[name]), name
    c = fixed_run(two_link, AdaptiveDSMC(two_link, FIXED, dt, adapt=True, **kw))
    assert not np.array_equal(a.tau_cmd, c.tau_cmd)


def test_fixed_dsmc_refuses_adaptation(two_link):
    with pytest.raises(GainError, match=r"adapt = True is invalid: expected False"):
        FixedDSMC(two_link, FIXED, 1e-3, adapt=True)
    # options are taken over with the adaptation switched off, the rest kept
    opts = DSMCOptions(law="per_joint", boundary_layer="auto", clip_to_effort=True, adapt=True)
    ctrl = FixedDSMC(two_link, FIXED, 1e-3, options=opts)
    assert ctrl.options == DSMCOptions(
        law="per_joint", boundary_layer="auto", clip_to_effort=True, adapt=False
    )
    assert not ctrl.adapt and FixedDSMC(two_link, FIXED, 1e-3, adapt=False).adapt is False


def test_fixed_dsmc_reset_and_pickle(two_link, rng):
    ctrl = FixedDSMC(two_link, FIXED, 1e-3, boundary_layer=0.05)
    assert (ctrl.K_hat, ctrl.xi_hat) == (FIXED.K0, FIXED.xi0)
    for x in random_inputs(two_link, seed=11)[:10]:
        ctrl.update(*x)
    assert (ctrl.K_hat, ctrl.xi_hat) == (FIXED.K0, FIXED.xi0)
    back = pickle.loads(pickle.dumps(ctrl))
    assert type(back) is FixedDSMC and back.options == ctrl.options and not back.adapt
    ctrl.reset()
    x = random_inputs(two_link, seed=12)[0]
    assert np.array_equal(ctrl.update(*x), back.update(*x))
    assert math.isfinite(ctrl.time)


# --------------------------------------------------------------------------- law details
# Cases on the edges of the law that random inputs never hit, on both paths.

BACKENDS = ["python", "numba"]


def _backend(request, backend):
    if backend == "numba":
        request.getfixturevalue("compiled")
    return backend


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("law", ["paper", "per_joint"])
@pytest.mark.parametrize("layer", [None, 0.05, "auto"])
def test_on_the_surface_the_switching_term_vanishes(request, two_link, backend, law, layer):
    """On the reference with chi = 0, J = 0 exactly: sgn(0) = sat(0) = 0, so the torque is the
    model torque H q_d'' + C q' + G even with a switching gain K0 + (xi0 - 1) delta > 0, and
    nothing adapts (|J| = 0 is inside the dead zones)."""
    gains = GAINS.replace(K0=0.7, xi0=1.5)
    ctrl = AdaptiveDSMC(
        two_link, gains, 1e-3, law=law, boundary_layer=layer, backend=_backend(request, backend)
    )
    q, v, a = np.array([0.3, -0.4]), np.array([0.5, 1.0]), np.array([-1.0, 2.0])
    np.testing.assert_allclose(ctrl.update(q, v, q, v, a), two_link.rnea(q, v, a), atol=1e-12)
    assert np.all(ctrl.K_hat == gains.K0) and np.all(ctrl.xi_hat == gains.xi0)
    np.testing.assert_array_equal(ctrl.chi, 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "law, dead_zone, first_adapts",
    [
        ("paper", "inf", True),  # max |J_i| = lambda
        ("paper", "1", True),  # sum |J_i| = lambda
        ("paper", "all", None),  # min |J_i| = 0, or lambda with one joint
        ("per_joint", "inf", True),  # joint 1 on the edge, the others at 0
    ],
)
def test_dead_zone_edge_belongs_to_the_adaptation(
    request, robot, backend, law, dead_zone, first_adapts
):
    """(39)-(40) adapt while ||J|| >= lambda: J = (lambda, 0, ...) exactly (z = 0, z' on
    joint 1 only, chi = 0) adapts; the next float below lambda does not."""
    lam, dt, n = 0.05, 1e-3, robot.nv
    if first_adapts is None:
        first_adapts = n == 1
    gains = GAINS.replace(lambda1=lam, lambda2=lam)
    z = np.zeros(n)
    est = n if law == "per_joint" else 1
    for edge, first in ((lam, first_adapts), (np.nextafter(lam, 0.0), False)):
        ctrl = AdaptiveDSMC(
            robot, gains, dt, law=law, dead_zone=dead_zone, backend=_backend(request, backend)
        )
        v = np.zeros(n)
        v[0] = edge
        ctrl.update(z, v, z, z, z)
        K = np.atleast_1d(ctrl.K_hat)
        xi = np.atleast_1d(ctrl.xi_hat)
        expect = [first] + [False] * (est - 1)
        for i, on in enumerate(expect):
            if on:
                assert K[i] == pytest.approx(gains.K0 + dt * gains.mu * edge, rel=1e-12)
                assert xi[i] > gains.xi0
            else:
                assert K[i] == gains.K0 and xi[i] == gains.xi0


def _pack(law="paper", **robustness):
    n = 2
    return pack_parameters(
        np.full(n, 2.0),
        rho1=2.0,
        rho2=5.0,
        eps=1.0,
        mu=0.5,
        beta=0.1,
        lambda1=0.05,
        lambda2=0.05,
        dt=1e-3,
        phi=0.0,
        layer_scale=2.0,
        per_joint=law == "per_joint",
        switch="sgn",
        dead_zone="inf",
        clip=False,
        adapt=True,
        effort_limit=np.full(n, np.inf),
        **robustness,
    )


def _kernel_inputs(law="paper", K0=0.0, **robustness):
    """dsmc_step's arguments for a 2-joint model H = diag(10, 1), C = G = F = 0."""
    n = 2
    p = _pack(law, **robustness)
    est = n if law == "per_joint" else 1
    st = np.concatenate((np.zeros(n), np.full(est, K0), np.ones(est)))
    H = np.diag([10.0, 1.0])
    zero = np.zeros((n, n))
    return H, zero, np.zeros(n), np.zeros(n), np.linalg.inv(H), st, p


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("law", ["paper", "per_joint"])
def test_kernel_reports_a_non_finite_torque_on_any_joint(request, backend, law):
    """Returns 1 and leaves the states alone when a torque overflows (w_1 = 10 x 1e308; with
    the per-joint law only joint 1's torque), 0 otherwise; a zero torque is a valid torque."""
    kernel = dsmc_step if _backend(request, backend) == "numba" else python_function(dsmc_step)
    H, C, G, F, minv, st, p = _kernel_inputs(law)
    z = np.zeros(2)
    tau = np.empty(2)
    before = st.copy()
    with np.errstate(over="ignore", invalid="ignore"):
        code = kernel(z, z, z, z, np.array([-1e308, 0.0]), H, C, G, F, minv, st, p, tau)
    assert code == 1
    assert not np.isfinite(tau[0])
    # per joint, joint 2's torque stays finite; the paper's shared delta = ||w||_inf spreads it
    assert np.isfinite(tau[1]) == (law == "per_joint")
    np.testing.assert_array_equal(st, before)
    # at rest on a still reference with no gravity: tau = 0, accepted, nothing moves
    code = kernel(z, z, z, z, z, H, C, G, F, minv, st, p, tau)
    assert code == 0
    np.testing.assert_array_equal(tau, 0.0)
    np.testing.assert_array_equal(st, before)


def _kernel(request, backend):
    return dsmc_step if _backend(request, backend) == "numba" else python_function(dsmc_step)


def test_pack_parameters_robustness_is_off_by_default():
    """Without the robustness arguments the law is the paper's: no leakage, no bounds."""
    for law in ("paper", "per_joint"):
        explicit = _pack(law, leakage=0.0, K_rest=0.0, xi_rest=1.0, K_max=np.inf, xi_max=np.inf)
        assert np.array_equal(_pack(law), explicit)
        assert _pack(law).dtype == np.float64


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("law", ["paper", "per_joint"])
def test_leakage_pulls_the_estimates_towards_their_rest_values(request, backend, law):
    """Inside the dead zone (J = 0) only the leakage acts, one explicit Euler step:
    K <- K - dt sigma (K - K_rest), xi <- xi - dt sigma (xi - xi_rest); sigma < 1 1/s too."""
    kernel = _kernel(request, backend)
    dt, sigma, K_rest, xi_rest = 1e-3, 0.5, 0.4, 1.2
    H, C, G, F, minv, st, p = _kernel_inputs(law, leakage=sigma, K_rest=K_rest, xi_rest=xi_rest)
    est = (st.size - 2) // 2
    K = np.array([1.0, 2.0])[:est]
    xi = np.array([2.0, 3.0])[:est]
    st[2 : 2 + est] = K
    st[2 + est :] = xi
    z, tau = np.zeros(2), np.empty(2)
    assert kernel(z, z, z, z, z, H, C, G, F, minv, st, p, tau) == 0
    np.testing.assert_array_equal(st[2 : 2 + est], K - dt * sigma * (K - K_rest))
    np.testing.assert_array_equal(st[2 + est :], xi - dt * sigma * (xi - xi_rest))
    assert np.all(st[2 : 2 + est] < K) and np.all(st[2 : 2 + est] > K_rest)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("law", ["paper", "per_joint"])
def test_projection_caps_each_estimate_at_its_bound(request, backend, law):
    """Estimates above K_max / xi_max are set to the bound, each joint on its own (here only
    the last joint's are above); the others are left alone."""
    kernel = _kernel(request, backend)
    H, C, G, F, minv, st, p = _kernel_inputs(law, K_max=1.0, xi_max=2.0)
    est = (st.size - 2) // 2
    K = np.array([0.1, 5.0])[-est:]
    xi = np.array([1.0, 3.0])[-est:]
    st[2 : 2 + est] = K
    st[2 + est :] = xi
    z, tau = np.zeros(2), np.empty(2)
    assert kernel(z, z, z, z, z, H, C, G, F, minv, st, p, tau) == 0
    np.testing.assert_array_equal(st[2 : 2 + est], np.minimum(K, 1.0))
    np.testing.assert_array_equal(st[2 + est :], np.minimum(xi, 2.0))
    np.testing.assert_array_equal(st[:2], 0.0)  # chi untouched (J = 0)
