"""MuJoCo as an independent plant: cross-checked against the Pinocchio engine.

The real independence check is the dynamics: MuJoCo compiles its own model from
the URDF and computes its own mass matrix (``mj_fullM``) and bias forces
(``qfrc_bias`` = C v + G); they must equal Pinocchio's H and nonLinearEffects to
round-off (measured with MuJoCo 3.17: 2e-15 relative to the largest entry;
asserted: 1e-12).

Tolerance of the trajectories. Both engines integrate the same ODE
H(q) q'' = tau + tau_d - F(v) - C v - G with the same classic RK4 tableau at the
same step (MuJoCo evaluates tau_d and F at every stage, as Pinocchio does), so
the only differences are round-off: the dynamics differ by ~1e-15 relative per
evaluation, and 500 steps, amplified by the sensitivity of the free motion of a
swinging arm over 0.5 s (chaotic for the Panda), give measured differences of
at most 3e-13 rad in q and 1e-11 rad/s in v. We assert |dq| <= 1e-10 rad and
|dv| <= 1e-9 rad/s: 100x above the largest measurement, and still 6 orders of
magnitude below any modelling difference (holding the friction constant over a
step instead of per stage alone gives 5e-4 rad on the damped arm).

MuJoCo before 3.14 diagonalises body inertias less precisely when it compiles
(~1e-7 relative), so with those versions the bounds are looser (below).
"""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from ftc_pin import (  # noqa: E402
    AdaptiveDSMC,
    DSMCGains,
    FtcPinError,
    FunctionDisturbance,
    LockedJoint,
    Sinusoid,
    SinusoidalVelocityDisturbance,
    Step,
    load_robot,
    simulate,
)
from ftc_pin.plant.engine import PinocchioEngine  # noqa: E402
from ftc_pin.plant.mujoco import (  # noqa: E402
    MujocoEngine,
    MujocoError,
    _joint_indices,
    mujoco_model,
)

DT = 1e-3  # s
STEPS = 500  # 0.5 s
# MuJoCo before 3.14 diagonalises body inertias to only ~1e-7 relative when it compiles
# (measured with 3.2.0: H differs from Pinocchio's by 3e-8; the Panda's free motion, which
# is chaotic, grows that to 4e-6 rad and 2e-4 rad/s in 0.5 s)
EXACT = tuple(int(x) for x in mujoco.__version__.split(".")[:2]) >= (3, 14)
TOL_Q = 1e-10 if EXACT else 1e-4  # rad
TOL_V = 1e-9 if EXACT else 2e-3  # rad/s
TOL_DYN = 1e-12 if EXACT else 1e-6  # relative to the largest entry

TWO_LINK_URDF = Path(str(resources.files("ftc_pin") / "urdf" / "two_link.urdf"))


@pytest.fixture(scope="module")
def damped_urdf(tmp_path_factory) -> Path:
    """The bundled two-link arm with damping 0.5 N m s/rad and Coulomb friction 0.2 N m."""
    text = TWO_LINK_URDF.read_text()
    text = text.replace(
        'velocity="20"/>', 'velocity="20"/>\n    <dynamics damping="0.5" friction="0.2"/>'
    )
    assert text.count("<dynamics") == 2
    path = tmp_path_factory.mktemp("mujoco") / "two_link_damped.urdf"
    path.write_text(text)
    return path


def rollout(engine, q0, v0, taus, lock=None):
    """(Q, V) of shape (len(taus) + 1, nv) under the torques ``taus`` held per period DT."""
    q, v = q0.copy(), v0.copy()
    Q, V = [q], [v]
    for k, tau in enumerate(taus):
        q, v = engine.advance(k * DT, q, v, tau, DT, lock)
        Q.append(q)
        V.append(v)
    engine.close()
    return np.array(Q), np.array(V)


def compare(robot, q0, v0, taus, *, lock=None, disturbance=None, integrators=("rk4", "RK4")):
    """max |dq| [rad], max |dv| [rad/s] between the two engines, and Pinocchio's (Q, V)."""
    Qp, Vp = rollout(PinocchioEngine(robot, disturbance, 1, integrators[0]), q0, v0, taus, lock)
    Qm, Vm = rollout(MujocoEngine(robot, disturbance, 1, integrators[1]), q0, v0, taus, lock)
    return np.abs(Qp - Qm).max(), np.abs(Vp - Vm).max(), Qp, Vp


def dynamics_error(robot, states):
    """Largest relative differences of H and C v + G between MuJoCo and Pinocchio."""
    model = mujoco_model(robot)
    data = mujoco.MjData(model)
    iq, iv = _joint_indices(model, robot)
    M = np.zeros((model.nv, model.nv))
    eh = eb = 0.0
    for q, v in states:
        data.qpos[iq] = q
        data.qvel[iv] = v
        mujoco.mj_forward(model, data)
        try:
            mujoco.mj_fullM(model, data, M)
        except TypeError:  # mujoco < 3.3: mj_fullM(m, dst, M)
            mujoco.mj_fullM(model, M, data.qM)
        H = robot.mass_matrix(q)
        b = robot.nonlinear_effects(q, v)
        eh = max(eh, np.abs(M[np.ix_(iv, iv)] - H).max() / np.abs(H).max())
        eb = max(eb, np.abs(data.qfrc_bias[iv] - b).max() / np.abs(b).max())
    return eh, eb


def seeded_states(robot, seed, n):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-2, 2, robot.nv), rng.uniform(-2, 2, robot.nv)) for _ in range(n)]


@pytest.fixture(scope="module")
def arms():
    return {"two_link": load_robot("two_link", gravity=9.8), "panda": load_robot("panda")}


# ------------------------------------------------------------------ dynamics
@pytest.mark.parametrize("name", ["two_link", "panda"])
def test_mass_matrix_and_bias_equal_pinocchio(arms, name):
    eh, eb = dynamics_error(arms[name], seeded_states(arms[name], 0, 8))
    assert eh < TOL_DYN and eb < TOL_DYN, (eh, eb)


def test_locked_joints_are_fixed_at_their_lock_positions():
    # a revolute lock rotates the fixed joint's origin, a prismatic one translates it
    robot = load_robot(
        "panda",
        locked_joints={
            "panda_joint4": -1.5,
            "panda_finger_joint1": 0.02,
            "panda_finger_joint2": 0.035,
        },
    )
    assert robot.nv == 6
    eh, eb = dynamics_error(robot, seeded_states(robot, 1, 6))
    assert eh < TOL_DYN and eb < TOL_DYN, (eh, eb)


def test_inertial_rpy_is_honoured(tmp_path):
    # a rotated <inertial> (MuJoCo < 3.14 ignores its rpy; the engine folds it into the tensor)
    text = TWO_LINK_URDF.read_text().replace(
        '<origin xyz="0.5 0 0" rpy="0 0 0"/>\n      <mass value="1.74"/>',
        '<origin xyz="0.5 0.1 -0.05" rpy="0.3 0.2 0.1"/>\n      <mass value="1.74"/>',
    )
    assert 'rpy="0.3 0.2 0.1"' in text
    path = tmp_path / "rotated_inertia.urdf"
    path.write_text(text)
    robot = load_robot(path, gravity=9.8)
    eh, eb = dynamics_error(robot, seeded_states(robot, 2, 6))
    assert eh < TOL_DYN and eb < TOL_DYN, (eh, eb)


def test_model_is_mesh_free_contact_free_and_limit_free(arms):
    model = mujoco_model(arms["panda"])
    assert model.ngeom == 0  # no mesh loaded
    assert model.nv == 7 and model.nbody == 14  # every URDF link kept (fusestatic off)
    np.testing.assert_array_equal(model.opt.gravity, [0.0, 0.0, -9.81])
    assert not model.jnt_limited.any()
    for arr in (model.dof_armature, model.dof_damping, model.dof_frictionloss):
        assert not arr.any()
    bits = mujoco.mjtDisableBit
    for flag in (bits.mjDSBL_CONTACT, bits.mjDSBL_LIMIT, bits.mjDSBL_CONSTRAINT):
        assert model.opt.disableflags & int(flag)
    total = sum(i.mass for i in arms["panda"].model.inertias)
    assert model.body_mass.sum() == pytest.approx(total, rel=1e-14)


# -------------------------------------------------------------- trajectories
@pytest.mark.parametrize("name", ["two_link", "panda"])
@pytest.mark.parametrize("torque", ["zero", "random"])
def test_trajectories_equal_pinocchio(arms, name, torque):
    robot = arms[name]
    rng = np.random.default_rng(7)
    for _ in range(3):
        q0 = rng.uniform(-1, 1, robot.nv)
        v0 = rng.uniform(-1, 1, robot.nv)
        taus = np.zeros((STEPS, robot.nv))
        if torque == "random":
            taus = rng.uniform(-5.0, 5.0, (STEPS, robot.nv))  # N m, held per 1 ms period
        dq, dv, Qp, _ = compare(robot, q0, v0, taus)
        assert np.abs(Qp - q0).max() > 0.5  # the arm really moved
        assert dq < TOL_Q and dv < TOL_V, (dq, dv)


def test_damped_urdf_agrees(damped_urdf):
    robot = load_robot(damped_urdf, gravity=9.8)
    assert robot.has_friction
    # MuJoCo's importer read <dynamics> too; the engine zeroes it (F(v) is applied once)
    model = mujoco_model(robot)
    assert not model.dof_damping.any() and not model.dof_frictionloss.any()
    undamped = load_robot("two_link", gravity=9.8)
    rng = np.random.default_rng(11)
    q0 = rng.uniform(-1, 1, 2)
    v0 = rng.uniform(-1, 1, 2)
    taus = [np.zeros((STEPS, 2)), rng.uniform(-5.0, 5.0, (STEPS, 2))]
    for tau in taus:
        dq, dv, Qp, _ = compare(robot, q0, v0, tau)
        assert dq < TOL_Q and dv < TOL_V, (dq, dv)
        Qu, _ = rollout(PinocchioEngine(undamped), q0, v0, tau)
        assert np.abs(Qp - Qu).max() > 1e-2  # the friction matters here
    # a time- and state-dependent disturbance, evaluated at every stage by both
    dist = FunctionDisturbance(lambda t, q, v: np.array([3.0 * np.sin(20 * t), q[0] * v[1]]))
    dq, dv, _, _ = compare(robot, q0, v0, taus[0], disturbance=dist)
    assert dq < TOL_Q and dv < TOL_V, (dq, dv)
    # MuJoCo's semi-implicit Euler is Pinocchio's, to round-off
    dq, dv, _, _ = compare(robot, q0, v0, taus[1], integrators=("semi_implicit_euler", "Euler"))
    assert dq < TOL_Q and dv < TOL_V, (dq, dv)


def test_locked_joints_are_held_as_pinocchio_holds_them(arms):
    robot = arms["panda"]
    rng = np.random.default_rng(5)
    lock = np.zeros(7, dtype=bool)
    lock[[1, 3]] = True
    q0 = rng.uniform(-1, 1, 7)
    v0 = rng.uniform(-1, 1, 7)
    v0[lock] = 0.0
    taus = rng.uniform(-5.0, 5.0, (STEPS, 7))
    dq, dv, Qp, _ = compare(robot, q0, v0, taus, lock=lock)
    assert dq < TOL_Q and dv < TOL_V, (dq, dv)
    Qm, Vm = rollout(MujocoEngine(robot), q0, v0, taus, lock)
    assert np.all(Qm[:, lock] == q0[lock]) and np.all(Vm[:, lock] == 0.0)
    assert np.abs(Qm[:, ~lock] - q0[~lock]).max() > 0.5


def test_simulate_selects_mujoco_with_one_argument(arms):
    robot = arms["two_link"]
    kw = dict(
        duration=1.0,
        dt=DT,
        faults=[LockedJoint(1, Step(0.5))],
        disturbance=SinusoidalVelocityDisturbance(),
        progress=False,
    )
    runs = {
        eng: simulate(
            robot, AdaptiveDSMC(robot, DSMCGains.paper(), DT), Sinusoid.paper(), engine=eng, **kw
        )
        for eng in ("pinocchio", "mujoco")
    }
    a, b = runs["pinocchio"], runs["mujoco"]
    # a closed loop with a switching law amplifies round-off more (measured: 2e-11 rad)
    assert np.abs(a.q - b.q).max() < 1e-7
    assert np.all(b.v[600:, 1] == 0.0)


# ------------------------------------------------------------ MuJoCo's hook
def test_passive_callback_is_restored_and_errors_propagate(damped_urdf):
    robot = load_robot(damped_urdf, gravity=9.8)
    engine = MujocoEngine(robot)
    seen = []
    mine = lambda m, d: seen.append(1)  # noqa: E731
    mujoco.set_mjcb_passive(mine)
    try:
        engine.advance(0.0, np.zeros(2), np.ones(2), np.zeros(2), DT, None)
        assert mujoco.get_mjcb_passive() is mine
        assert not seen  # our MjData went to the engine, not to the other callback
    finally:
        mujoco.set_mjcb_passive(None)

    def boom(t, q, v):
        raise RuntimeError("disturbance failed")

    failing = MujocoEngine(robot, FunctionDisturbance(boom))
    with pytest.raises(RuntimeError, match="disturbance failed"):
        failing.advance(0.0, np.zeros(2), np.zeros(2), np.zeros(2), DT, None)
    assert mujoco.get_mjcb_passive() is None
    mujoco_model(robot)  # a Python mjcb_passive left installed would break compiling


def test_a_diverging_step_returns_nan(arms, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to ./MUJOCO_LOG.TXT
    engine = MujocoEngine(arms["two_link"])
    q, v = engine.advance(0.0, np.zeros(2), np.zeros(2), np.full(2, 1e300), DT, None)
    assert np.isnan(q).all() and np.isnan(v).all()


# -------------------------------------------------------------------- errors
def test_joint_mismatch_names_the_differences(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(TWO_LINK_URDF.read_text())
    robot = load_robot(path, gravity=9.8)
    # the file changes under the robot: MuJoCo now sees "elbow" where the plant has joint2
    path.write_text(TWO_LINK_URDF.read_text().replace('name="joint2"', 'name="elbow"'))
    with pytest.raises(MujocoError) as info:
        MujocoEngine(robot)
    msg = str(info.value)
    assert "missing in MuJoCo: joint2" in msg
    assert "in MuJoCo but not in the plant: elbow" in msg
    assert isinstance(info.value, FtcPinError)


def test_bad_integrator_and_substeps_are_refused(arms):
    with pytest.raises(FtcPinError, match="integrator"):
        MujocoEngine(arms["two_link"], integrator="leapfrog")
    with pytest.raises(FtcPinError, match="substeps"):
        MujocoEngine(arms["two_link"], substeps=0)


def test_missing_mujoco_says_which_extra_to_install(arms, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ImportError
    with pytest.raises(MujocoError) as info:
        MujocoEngine(arms["two_link"])
    assert "pip install 'ftc_pin[mujoco]'" in str(info.value)
    assert isinstance(info.value, FtcPinError)
    with pytest.raises(FtcPinError, match=r"ftc_pin\[mujoco\]"):
        simulate(
            arms["two_link"],
            AdaptiveDSMC(arms["two_link"], DSMCGains.paper(), DT),
            Sinusoid.paper(),
            duration=0.01,
            dt=DT,
            engine="mujoco",
            progress=False,
        )
