"""Mismatched plants (ftc_pin.plant.model): every check is a closed form or an identity.

The two-link arm (src/ftc_pin/urdf/two_link.urdf, docs/two_link_arm.md) moves
in the vertical x-z plane; both joints turn about -y and q = 0 is the arm
stretched along +x, a positive angle lifting it. A point of link i at (px, 0, pz)
in the link's frame sits at distance rho = hypot(px, pz) from the joint, at the
angle beta = atan2(pz, px) from the link's x axis. With e(t) = (cos t, sin t)
in the (x, z) plane, a point mass m on

- link 2 is at  r = l1 e(q1) + rho e(q1 + q2 + beta), so
  dH = m J^T J = m [[l1^2 + rho^2 + 2 l1 rho c, rho^2 + l1 rho c],
                    [rho^2 + l1 rho c,          rho^2           ]],  c = cos(q2 + beta),
  dG = d(m g z)/dq = m g [l1 cos q1 + rho cos(q1 + q2 + beta), rho cos(q1 + q2 + beta)]
  (m g times the horizontal lever arm of the mass about each joint);
- link 1 is at  r = rho e(q1 + beta):  dH = m rho^2 [[1, 0], [0, 0]],
  dG = m g [rho cos(q1 + beta), 0].

A body's rotational inertia enters through its angular velocity, -(q1' + q2') y
for link 2 and -q1' y for link 1: it adds Iyy [[1, 1], [1, 1]] or Iyy [[1, 0], [0, 0]].
"""

from __future__ import annotations

import hashlib
import math
import pickle
import subprocess
import sys
import tempfile
import warnings
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from ftc_pin import FtcPinError, JointNotFoundError, load_robot
from ftc_pin.exceptions import ArgumentError
from ftc_pin.plant.model import (
    POINT_MASS_INERTIA,
    LinkNotFoundError,
    Payload,
    PlantChange,
    export_urdf,
    make_plant,
    payload_at,
    perturbed,
)
from ftc_pin.robot.loading import BUNDLED_ROBOTS

L1 = 1.0  # [m], joint 1 to joint 2 of the two-link arm
G0 = 9.8  # [m/s^2]


@pytest.fixture(scope="module")
def arm():
    return load_robot("two_link", gravity=G0)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _configs(n: int, nv: int, seed: int = 7) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-math.pi, math.pi, (n, nv))


def _total_mass(robot) -> float:
    return sum(inertia.mass for inertia in robot.model.inertias)


def _point_mass_terms(q, m, link, com, iyy):
    """dH, dG of a body of mass m, centre of mass ``com`` (link frame), inertia Iyy."""
    px, _, pz = com
    rho, beta = math.hypot(px, pz), math.atan2(pz, px)
    q1, q2 = q
    if link == "link2":
        c = math.cos(q2 + beta)
        dH = m * np.array(
            [
                [L1**2 + rho**2 + 2 * L1 * rho * c, rho**2 + L1 * rho * c],
                [rho**2 + L1 * rho * c, rho**2],
            ]
        ) + iyy * np.ones((2, 2))
        a = math.cos(q1 + q2 + beta)
        dG = m * G0 * np.array([L1 * math.cos(q1) + rho * a, rho * a])
    else:
        dH = (m * rho**2 + iyy) * np.array([[1.0, 0.0], [0.0, 0.0]])
        dG = m * G0 * np.array([rho * math.cos(q1 + beta), 0.0])
    return dH, dG


# ------------------------------------------------------------- round trip
@pytest.mark.parametrize("name", sorted(BUNDLED_ROBOTS))
def test_no_change_and_export_keep_every_robot_as_it_is(name, tmp_path):
    """yourdfpy's round trip keeps the dynamics, limits and friction of every known arm."""
    robot = load_robot(name)
    same = make_plant(robot, PlantChange())
    exported = load_robot(export_urdf(robot, tmp_path / "x.urdf"), gravity=robot.gravity)
    q = _configs(1, robot.nv)[0]
    v = np.cos(q)
    for other in (same, exported):
        assert other.joint_names == robot.joint_names
        np.testing.assert_allclose(other.rnea(q, v, q), robot.rnea(q, v, q), atol=1e-12)
        np.testing.assert_allclose(other.mass_matrix(q), robot.mass_matrix(q), atol=1e-13)
        for attr in (
            "effort_limit",
            "velocity_limit",
            "lower_position_limit",
            "upper_position_limit",
            "damping",
            "coulomb_friction",
        ):
            np.testing.assert_array_equal(getattr(other, attr), getattr(robot, attr))


# ------------------------------------------------------------------ payloads
@pytest.mark.parametrize(
    ("link", "com", "inertia"),
    [
        ("link2", (0.35, 0.05, -0.12), (0.0,) * 6),  # a point mass
        ("link2", (0.8, -0.02, 0.07), (0.02, 0.03, 0.04, 0.001, -0.002, 0.0015)),
        ("link1", (0.6, 0.0, 0.1), (0.0,) * 6),
    ],
)
def test_payload_on_planar_arm_is_the_closed_form(arm, link, com, inertia):
    m = 0.7
    plant = make_plant(arm, PlantChange(payloads=(Payload(link, m, com, inertia),)))
    iyy = inertia[1] if any(inertia) else POINT_MASS_INERTIA
    assert plant.joint_names == arm.joint_names
    assert plant.gravity == arm.gravity
    assert _total_mass(plant) == pytest.approx(_total_mass(arm) + m, abs=1e-12)
    for q in _configs(30, 2):
        dH, dG = _point_mass_terms(q, m, link, com, iyy)
        np.testing.assert_allclose(plant.mass_matrix(q) - arm.mass_matrix(q), dH, atol=1e-12)
        np.testing.assert_allclose(plant.gravity_torque(q) - arm.gravity_torque(q), dG, atol=1e-12)


def test_payload_at_a_massless_frame_is_a_payload_at_its_parent(arm):
    # "tip" is welded to link2 at x = 1 m
    at_tip = payload_at(arm, "tip", 0.4)
    on_link2 = payload_at(arm, "link2", 0.4, com=(1.0, 0.0, 0.0))
    for q in _configs(10, 2):
        np.testing.assert_allclose(at_tip.mass_matrix(q), on_link2.mass_matrix(q), atol=1e-13)
        np.testing.assert_allclose(at_tip.gravity_torque(q), on_link2.gravity_torque(q), atol=1e-13)


def test_panda_point_payload_is_m_jacobian_terms(panda):
    """dH = m Jv^T Jv + eps Jw^T Jw and dG = m g Jv_z at the frame the mass sits on."""
    m = 1.5
    plant = payload_at(panda, "panda_hand_tcp", m)
    assert plant.joint_names == panda.joint_names and plant.nv == 7
    assert _total_mass(plant) == pytest.approx(_total_mass(panda) + m, abs=1e-12)
    fid = panda.model.getFrameId("panda_hand_tcp")
    for q in _configs(10, 7):
        pin.computeJointJacobians(panda.model, panda.data, q)
        pin.updateFramePlacements(panda.model, panda.data)
        J = pin.getFrameJacobian(panda.model, panda.data, fid, pin.LOCAL_WORLD_ALIGNED)
        Jv, Jw = J[:3], J[3:]
        dH = m * Jv.T @ Jv + POINT_MASS_INERTIA * Jw.T @ Jw
        dG = m * panda.gravity * Jv[2]
        np.testing.assert_allclose(plant.mass_matrix(q) - panda.mass_matrix(q), dH, atol=1e-11)
        np.testing.assert_allclose(
            plant.gravity_torque(q) - panda.gravity_torque(q), dG, atol=1e-11
        )


# -------------------------------------------------------------------- scales
@pytest.mark.parametrize("name", ["arm", "panda"])
def test_scaling_mass_and_inertia_by_two_doubles_h_and_g(name, request):
    robot = request.getfixturevalue(name)
    plant = make_plant(robot, PlantChange(mass_scale=2.0, inertia_scale=2.0))
    for nominal, scaled in zip(robot.model.inertias, plant.model.inertias, strict=True):
        assert scaled.mass == pytest.approx(2 * nominal.mass, rel=1e-14, abs=1e-14)
    arm_nom, arm_plant = np.diag(robot.model.armature), np.diag(plant.model.armature)
    np.testing.assert_array_equal(arm_nom, arm_plant)  # the URDF gives none; kept either way
    for q in _configs(10, robot.nv):
        np.testing.assert_allclose(
            plant.mass_matrix(q) - arm_plant, 2 * (robot.mass_matrix(q) - arm_nom), atol=1e-12
        )
        np.testing.assert_allclose(plant.gravity_torque(q), 2 * robot.gravity_torque(q), atol=1e-11)


def test_mass_scale_alone_doubles_gravity_but_keeps_rotational_inertia(arm):
    plant = make_plant(arm, PlantChange(mass_scale=2.0))
    for nominal, scaled in zip(arm.model.inertias[1:], plant.model.inertias[1:], strict=True):
        assert scaled.mass == pytest.approx(2 * nominal.mass)
        np.testing.assert_allclose(scaled.lever, nominal.lever)  # same centre of mass
        # pin.Inertia.inertia is the rotational inertia about the centre of mass
        np.testing.assert_array_equal(scaled.inertia, nominal.inertia)
    for q in _configs(5, 2):
        np.testing.assert_allclose(plant.gravity_torque(q), 2 * arm.gravity_torque(q), atol=1e-12)


def test_per_link_scale_and_com_offset(arm):
    d = 0.1
    plant = make_plant(arm, PlantChange(mass_scale={"link1": 3.0}, com_offset={"link2": (d, 0, 0)}))
    assert plant.model.inertias[1].mass == pytest.approx(3 * arm.model.inertias[1].mass)
    assert plant.model.inertias[2].mass == pytest.approx(arm.model.inertias[2].mass)
    m1, lc1, m2 = 2.6, 0.5, 1.74
    for q in _configs(10, 2):
        c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
        # link 1's first moment triples; link 2's centre of mass moves d further out
        dG = G0 * np.array([2 * m1 * lc1 * c1 + m2 * d * c12, m2 * d * c12])
        np.testing.assert_allclose(plant.gravity_torque(q) - arm.gravity_torque(q), dG, atol=1e-12)


# ----------------------------------------------------------------- friction
def test_damping_and_coulomb_set_the_plant_friction(arm, panda):
    plant = make_plant(arm, PlantChange(damping=0.5, coulomb={"joint2": 1.2}))
    np.testing.assert_array_equal(plant.damping, [0.5, 0.5])
    np.testing.assert_array_equal(plant.coulomb_friction, [0.0, 1.2])
    v = np.array([0.3, -2.0])
    np.testing.assert_allclose(plant.friction(v), 0.5 * v + [0.0, -1.2])
    p = make_plant(panda, PlantChange(damping={"panda_joint4": 2.0}, coulomb=0.8))
    expected = panda.damping.copy()
    expected[3] = 2.0
    np.testing.assert_array_equal(p.damping, expected)
    np.testing.assert_array_equal(p.coulomb_friction, np.full(7, 0.8))
    # the inertial parameters are untouched
    q = _configs(1, 7)[0]
    np.testing.assert_allclose(p.mass_matrix(q), panda.mass_matrix(q), atol=1e-14)


# ---------------------------------------------------------------- randomness
def _inertials(path):
    urdf = yourdfpy.URDF.load(
        str(path), build_scene_graph=False, load_meshes=False, build_collision_scene_graph=False
    )
    return {
        link.name: link.inertial
        for link in urdf.robot.links
        if link.inertial is not None and (link.inertial.mass or 0) > 0
    }


@pytest.mark.parametrize("name", ["arm", "panda"])
def test_perturbations_are_seeded_and_bounded(name, request):
    robot = request.getfixturevalue(name)
    s_m, s_c, s_i = 0.3, 0.02, 0.2
    nominal = _inertials(robot.urdf_path)
    factors = []
    for seed in range(4):
        plant = perturbed(robot, seed, mass=s_m, com=s_c, inertia=s_i)
        again = perturbed(robot, seed, mass=s_m, com=s_c, inertia=s_i)
        assert Path(plant.urdf_path).read_bytes() == Path(again.urdf_path).read_bytes()
        q = _configs(1, robot.nv, seed)[0]
        np.testing.assert_array_equal(plant.mass_matrix(q), again.mass_matrix(q))
        changed = _inertials(plant.urdf_path)
        assert changed.keys() == nominal.keys()
        for link, base in nominal.items():
            new = changed[link]
            k_m = new.mass / base.mass
            assert 1 - s_m <= k_m <= 1 + s_m
            mask = np.abs(base.inertia) > 0
            k_i = new.inertia[mask] / base.inertia[mask]
            np.testing.assert_allclose(k_i, k_i[0], rtol=1e-12)  # one factor per tensor
            assert 1 - s_i <= k_i[0] <= 1 + s_i
            shift = new.origin[:3, 3] - base.origin[:3, 3]
            assert np.all(np.abs(shift) <= s_c + 1e-15)
            factors.append(k_m)
        for nom, per in zip(robot.model.inertias[1:], plant.model.inertias[1:], strict=True):
            if name == "arm":  # one URDF link per body
                assert 1 - s_m <= per.mass / nom.mass <= 1 + s_m
    assert len(set(np.round(factors, 12))) == len(factors)  # independent draws
    a, b = perturbed(robot, 1), perturbed(robot, 2)
    q = _configs(1, robot.nv)[0]
    assert not np.allclose(a.mass_matrix(q), b.mass_matrix(q))


# ------------------------------------------------------- the Panda, exported
def test_panda_payload_loads_and_exports(panda, tmp_path):
    plant = payload_at(panda, "panda_link7", 1.5, com=(0.0, 0.0, 0.15))
    assert plant.nv == 7 and plant.joint_names == panda.joint_names
    assert plant.name == panda.name
    assert plant._lock_positions == panda._lock_positions
    path = export_urdf(plant, tmp_path / "panda_payload.urdf")
    text = path.read_text()
    assert "package://" not in text
    for mesh in yourdfpy.URDF.load(
        str(path), build_scene_graph=False, load_meshes=False
    ).robot.links:
        for vis in (*mesh.visuals, *mesh.collisions):
            if vis.geometry.mesh is not None:
                assert Path(vis.geometry.mesh.filename).is_absolute()
                assert Path(vis.geometry.mesh.filename).is_file()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no missing mesh
        again = load_robot(path, gravity=plant.gravity)  # fingers are fixed joints now
    assert again.joint_names == plant.joint_names
    kept = load_robot(
        export_urdf(plant, tmp_path / "movable.urdf", freeze_locked=False),
        locked_joints=plant._lock_positions,
    )
    for q in _configs(10, 7):
        v = np.sin(q)
        for other in (again, kept):
            np.testing.assert_allclose(other.mass_matrix(q), plant.mass_matrix(q), atol=1e-12)
            np.testing.assert_allclose(other.rnea(q, v, q), plant.rnea(q, v, q), atol=1e-11)
    np.testing.assert_array_equal(again.damping, plant.damping)


def test_frozen_lock_at_a_nonzero_position(arm, tmp_path):
    locked = load_robot("two_link", gravity=G0, locked_joints={"joint2": 0.4})
    exported = load_robot(export_urdf(locked, tmp_path / "arm.urdf"), gravity=G0)
    assert exported.joint_names == ("joint1",)
    for q in _configs(5, 1):
        np.testing.assert_allclose(exported.mass_matrix(q), locked.mass_matrix(q), atol=1e-13)
        np.testing.assert_allclose(exported.gravity_torque(q), locked.gravity_torque(q), atol=1e-12)


def test_relative_and_package_meshes_stay_found(tmp_path):
    src = Path(load_robot("two_link").urdf_path).read_text()
    pkg = tmp_path / "pkgs" / "mypkg" / "meshes"
    pkg.mkdir(parents=True)
    (pkg / "a.stl").write_bytes(b"solid a\nendsolid a\n")
    (tmp_path / "robot" / "meshes").mkdir(parents=True)
    (tmp_path / "robot" / "meshes" / "b.stl").write_bytes(b"solid b\nendsolid b\n")
    src = src.replace(
        '<geometry><cylinder radius="0.04" length="1.0"/></geometry>',
        '<geometry><mesh filename="package://mypkg/meshes/a.stl"/></geometry>',
    ).replace(
        '<geometry><cylinder radius="0.035" length="1.0"/></geometry>',
        '<geometry><mesh filename="meshes/b.stl"/></geometry>',
    )
    urdf = tmp_path / "robot" / "arm.urdf"
    urdf.write_text(src)
    robot = load_robot(urdf, package_dirs=[tmp_path / "pkgs"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plant = make_plant(robot, PlantChange(mass_scale=1.1))
    assert Path(plant.urdf_path).parent != urdf.parent  # written elsewhere
    meshes = [
        vis.geometry.mesh.filename
        for link in yourdfpy.URDF.load(str(plant.urdf_path), build_scene_graph=False).robot.links
        for vis in link.visuals
        if vis.geometry.mesh is not None
    ]
    assert sorted(meshes) == sorted([str(pkg / "a.stl"), str(tmp_path / "robot/meshes/b.stl")])


def test_path_argument_and_content_addressed_cache(arm, tmp_path):
    change = PlantChange(mass_scale=1.2)
    a, b = make_plant(arm, change), make_plant(arm, change)
    assert a.urdf_path == b.urdf_path
    data = Path(a.urdf_path).read_bytes()
    assert Path(a.urdf_path).name == hashlib.sha1(data).hexdigest() + ".urdf"
    assert Path(a.urdf_path).parent == Path(tempfile.gettempdir()) / "ftc_pin_plants"
    c = make_plant(arm, change, path=tmp_path / "sub" / "plant.urdf")
    assert Path(c.urdf_path) == (tmp_path / "sub" / "plant.urdf").resolve()
    assert Path(c.urdf_path).read_bytes() == Path(a.urdf_path).read_bytes()
    assert make_plant(arm, PlantChange()).urdf_path != a.urdf_path


# ---------------------------------------------------------------- bad input
def test_bad_input_is_refused_with_the_value_named(arm):
    with pytest.raises(ArgumentError, match=r"Payload\.mass = -1\.0"):
        Payload("link2", -1.0)
    with pytest.raises(ArgumentError, match=r"Payload\.com\[1\] = nan"):
        Payload("link2", 1.0, com=(0.0, float("nan"), 0.0))
    with pytest.raises(ArgumentError, match="triangle inequality"):
        Payload("link2", 1.0, inertia=(1.0, 1.0, 3.0, 0.0, 0.0, 0.0))
    with pytest.raises(ArgumentError, match="mass_spread = 1.0"):
        PlantChange(seed=1, mass_spread=1.0)
    with pytest.raises(ArgumentError, match="inertia_spread = -0.1"):
        PlantChange(seed=1, inertia_spread=-0.1)
    with pytest.raises(ArgumentError, match="seed = None"):
        PlantChange(com_spread=0.01)
    with pytest.raises(ArgumentError, match=r"mass_scale\['link1'\] = 0"):
        PlantChange(mass_scale={"link1": 0})
    with pytest.raises(ArgumentError, match="damping = -0.1"):
        PlantChange(damping=-0.1)
    with pytest.raises(ArgumentError, match=r"com_offset\['link2'\]\[0\] = nan"):
        PlantChange(com_offset={"link2": (float("nan"), 0, 0)})
    with pytest.raises(LinkNotFoundError) as err:
        payload_at(arm, "link3", 1.0)
    msg = str(err.value)
    assert "'link3'" in msg and "base, link1, link2, tip" in msg
    assert isinstance(err.value, (FtcPinError, KeyError))
    with pytest.raises(LinkNotFoundError, match="valid links are"):
        make_plant(arm, PlantChange(inertia_scale={"linkX": 2.0}))
    with pytest.raises(ArgumentError, match="links with mass: link1, link2"):
        make_plant(arm, PlantChange(com_offset={"tip": (0.1, 0, 0)}))
    with pytest.raises(JointNotFoundError, match="valid joints are: joint1, joint2"):
        make_plant(arm, PlantChange(coulomb={"joint3": 1.0}))
    with pytest.raises(ArgumentError, match="change"):
        make_plant(arm, {"mass_scale": 2.0})


def test_changes_are_frozen_and_hashable():
    change = PlantChange(mass_scale={"link1": 2.0}, payloads=[Payload("link2", 1.0)])
    assert isinstance(change.payloads, tuple)
    assert change == PlantChange(mass_scale={"link1": 2.0}, payloads=(Payload("link2", 1.0),))
    assert hash(change) == hash(pickle.loads(pickle.dumps(change)))
    with pytest.raises(AttributeError):
        change.seed = 3  # type: ignore[misc]
    with pytest.raises(TypeError):
        change.mass_scale["link1"] = 3.0  # type: ignore[index]


# ------------------------------------------------------------------- pickle
def _terms(robot, q):
    return robot.name, robot.joint_names, robot.mass_matrix(q), robot.gravity_torque(q)


def test_plant_pickles_into_a_fresh_process(panda, tmp_path):
    change = PlantChange(
        payloads=(Payload("panda_hand", 1.5, (0.0, 0.0, 0.1)),),
        seed=5,
        mass_spread=0.1,
        damping=0.2,
    )
    plant = make_plant(panda, change, path=tmp_path / "p.urdf")
    q = _configs(1, 7)[0]
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        name, joints, H, G = pool.submit(_terms, plant, q).result(timeout=120)
    assert (name, joints) == (plant.name, plant.joint_names)
    np.testing.assert_array_equal(H, plant.mass_matrix(q))
    np.testing.assert_array_equal(G, plant.gravity_torque(q))
    # the recipe rebuilds the file when it is gone
    blob = pickle.dumps(plant)
    Path(plant.urdf_path).unlink()
    back = pickle.loads(blob)
    np.testing.assert_array_equal(back.mass_matrix(q), plant.mass_matrix(q))
    np.testing.assert_array_equal(back.damping, plant.damping)


def test_plant_of_a_plant_pickles_in_a_subprocess(arm):
    plant = make_plant(payload_at(arm, "link2", 0.3), PlantChange(mass_scale=1.5))
    q = np.array([0.2, -0.4])
    code = (
        "import pickle, sys, numpy as np; r = pickle.loads(sys.stdin.buffer.read()); "
        "sys.stdout.buffer.write(pickle.dumps(r.mass_matrix(np.array([0.2, -0.4]))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], input=pickle.dumps(plant), capture_output=True, check=True
    )
    np.testing.assert_array_equal(pickle.loads(out.stdout), plant.mass_matrix(q))
