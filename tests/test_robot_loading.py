"""load_robot and Robot at their edges: argument types, lock positions, joint limits,
package:// mesh resolution, and pickling across working directories."""

from __future__ import annotations

import contextlib
import os
import pickle
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from ftc_pin import DimensionError, FtcPinError, JointNotFoundError, NonFiniteError, load_robot
from ftc_pin.exceptions import ArgumentError
from ftc_pin.robot import UrdfWarning
from ftc_pin.robot.loading import example_robot_data_dir

ROBOTS = example_robot_data_dir() / "example-robot-data" / "robots"
PANDA_URDF = ROBOTS / "panda_description" / "urdf" / "panda.urdf"
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
FINGER_STL = ROBOTS / "panda_description" / "meshes" / "collision" / "finger.stl"

ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    {visual}
  </link>
</robot>
"""


def mesh(uri: str) -> str:
    return f'<visual><geometry><mesh filename="{uri}"/></geometry></visual>'


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@contextlib.contextmanager
def no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# ------------------------------------------------------------------ arguments
@pytest.mark.parametrize("source", [123, None, 1.5, b"two_link", ["two_link"]])
def test_source_of_the_wrong_type(source):
    with pytest.raises(ArgumentError, match=r"source = .* is invalid: expected a path") as exc:
        load_robot(source)
    assert "two_link" in str(exc.value) and isinstance(exc.value, FtcPinError)


@pytest.mark.parametrize("gravity", ["abc", "9.8", float("nan"), float("inf"), -1.0, True, [9.8]])
def test_bad_gravity(gravity):
    with pytest.raises(
        ArgumentError, match=r"gravity = .* is invalid: expected a finite magnitude"
    ):
        load_robot("two_link", gravity=gravity)


def test_gravity_accepts_any_real_number():
    assert load_robot("two_link", gravity=np.float32(9.5)).gravity == pytest.approx(9.5)
    assert load_robot("two_link", gravity=0).gravity == 0.0


def test_bad_package_dirs_and_locked_joints_types():
    with pytest.raises(ArgumentError, match="package_dirs = 5 is invalid"):
        load_robot("two_link", package_dirs=5)
    with pytest.raises(ArgumentError, match=r"locked_joints = 5 is invalid: expected a joint name"):
        load_robot("two_link", locked_joints=5)
    with pytest.raises(ArgumentError, match=r"names are str"):
        load_robot("two_link", locked_joints=[2])
    with pytest.raises(ArgumentError, match="allow_outside_limits"):
        load_robot("two_link", allow_outside_limits="yes")
    # a lone folder is one folder, not a sequence of letters
    assert load_robot("two_link", package_dirs="somewhere").nv == 2


@pytest.mark.parametrize("value", [float("nan"), float("inf"), "abc", "0.5", None, True])
def test_bad_lock_position_names_the_joint(value):
    with pytest.raises(
        ArgumentError, match=r"locked_joints\['joint2'\] = .* is invalid: expected a finite"
    ):
        load_robot("two_link", locked_joints={"joint2": value})


def test_joint_index_of_the_wrong_type(two_link):
    for bad, tname in [(True, "bool"), (np.True_, "bool"), (1.0, "float"), (None, "NoneType")]:
        with pytest.raises(
            JointNotFoundError, match=rf"got a {tname}; expected a joint name \(str\) or an index"
        ):
            two_link.joint_index(bad)
    assert two_link.joint_index(np.int64(1)) == 1


@pytest.mark.parametrize(
    "x", [["a", "b"], ["1", "2"], "ab", [1, None], [[1], [2, 3]], {"a": 1}, [1j, 0], [True, False]]
)
def test_check_vector_refuses_what_is_not_real_numbers(two_link, x):
    with pytest.raises(
        ArgumentError, match=r"q0 = .* is invalid: expected a vector of 2 real numbers.*joint1"
    ):
        two_link.check_vector("q0", x)


def test_check_vector_still_gives_shape_and_nan_errors(two_link):
    np.testing.assert_array_equal(two_link.check_vector("q0", [1, 2]), [1.0, 2.0])
    with pytest.raises(DimensionError, match=r"q0 has shape \(3,\), expected \(2,\)"):
        two_link.check_vector("q0", [1, 2, 3])
    with pytest.raises(NonFiniteError, match="joint 'joint2'"):
        two_link.check_vector("q0", [0.0, np.nan])


# ---------------------------------------------------------------- joint limits
def test_lock_outside_the_limits_is_refused_with_the_option_named():
    with pytest.raises(
        ArgumentError,
        match=r"locked_joints\['panda_joint4'\] = 0\.0 is invalid: expected a position inside "
        r"the range \[-3\.0718, -0\.0698\] of joint 'panda_joint4' .*panda\.urdf:\d+\); "
        r"pass allow_outside_limits=True",
    ):
        load_robot("panda", locked_joints={"panda_joint4": 0.0})


def test_lock_outside_the_limits_with_the_option_warns():
    with pytest.warns(
        UserWarning,
        match=r"panda\.urdf:\d+: joint 'panda_joint4': lock position 0 is outside the joint's "
        r"range \[-3\.0718, -0\.0698\]",
    ):
        r = load_robot("panda", locked_joints={"panda_joint4": 0.0}, allow_outside_limits=True)
    assert r.nv == 6 and "panda_joint4" not in r.joint_names
    # the option survives pickling (the reload warns again)
    with pytest.warns(UserWarning, match="allow_outside_limits=True"):
        assert pickle.loads(pickle.dumps(r)).nv == 6


def test_check_within_limits_lists_the_violations(panda, two_link):
    msgs = panda.check_within_limits("q0", np.zeros(7))
    assert msgs == [
        "q0[3] = 0 is outside the range [-3.0718, -0.0698] of joint 'panda_joint4' (by 0.0698)"
    ]
    q = (panda.lower_position_limit + panda.upper_position_limit) / 2
    assert panda.check_within_limits("q0", q) == []
    q[0], q[6] = 3.0, -3.0
    msgs = panda.check_within_limits("q0", q)
    assert [m.split(" ")[0] for m in msgs] == ["q0[0]", "q0[6]"]
    assert "'panda_joint1'" in msgs[0] and "'panda_joint7'" in msgs[1]
    with pytest.raises(DimensionError):
        panda.check_within_limits("q0", np.zeros(3))


def test_continuous_joints_have_no_limits():
    r = load_robot("double_pendulum")
    assert r.check_within_limits("q0", [100.0, -100.0]) == []
    np.testing.assert_array_equal(r.limit_violation([[100.0, -100.0]]), 0.0)


def test_limit_violation_is_the_largest_excursion(panda):
    lo, hi = panda.lower_position_limit, panda.upper_position_limit
    mid = (lo + hi) / 2
    traj = np.tile(mid, (5, 1))
    np.testing.assert_array_equal(panda.limit_violation(traj), 0.0)
    traj[1, 0] = hi[0] + 0.2
    traj[3, 0] = lo[0] - 0.5
    traj[2, 3] = hi[3] + 0.1
    out = panda.limit_violation(traj)
    expected = np.zeros(7)
    expected[0], expected[3] = 0.5, 0.1
    np.testing.assert_allclose(out, expected, atol=1e-12)
    # one configuration, and the Panda's q = 0 start
    np.testing.assert_allclose(panda.limit_violation(np.zeros(7))[3], 0.0698, atol=1e-12)
    assert panda.limit_violation(np.empty((0, 7))).shape == (7,)
    with pytest.raises(DimensionError):
        panda.limit_violation(np.zeros((4, 3)))


# ---------------------------------------------------------------------- meshes
def test_example_robot_data_panda_by_path_finds_its_meshes():
    with no_warnings():
        r = load_robot(PANDA_URDF, locked_joints=PANDA_FINGERS)
    assert r.nv == 7
    geom = r.visual_model()
    assert geom.ngeoms > 0
    assert all(Path(g.meshPath).is_file() for g in geom.geometryObjects)


def test_package_uri_resolves_to_an_ancestor_named_like_the_package(tmp_path):
    shutil.copy(FINGER_STL, write(tmp_path / "my_arm_pkg" / "meshes" / "f.stl", ""))
    p = write(
        tmp_path / "my_arm_pkg" / "urdf" / "arm.urdf",
        ARM.format(visual=mesh("package://my_arm_pkg/meshes/f.stl")),
    )
    with no_warnings():
        r = load_robot(p)
    assert str(tmp_path) in r.package_dirs
    assert r.visual_model().ngeoms == 1


def test_package_uri_resolves_to_a_sibling_folder_of_an_ancestor(tmp_path):
    shutil.copy(FINGER_STL, write(tmp_path / "ws" / "meshes_pkg" / "f.stl", ""))
    p = write(
        tmp_path / "ws" / "robots" / "deep" / "arm.urdf",
        ARM.format(visual=mesh("package://meshes_pkg/f.stl")),
    )
    with no_warnings():
        load_robot(p)


def test_package_uri_resolves_through_ros_package_path(tmp_path, monkeypatch):
    pkg = tmp_path / "ros" / "src" / "grp" / "far_pkg"
    write(pkg / "package.xml", "<package/>")
    shutil.copy(FINGER_STL, write(pkg / "meshes" / "f.stl", ""))
    p = write(
        tmp_path / "elsewhere" / "arm.urdf",
        ARM.format(visual=mesh("package://far_pkg/meshes/f.stl")),
    )
    with pytest.warns(UserWarning, match="1 mesh file"):
        load_robot(p)
    monkeypatch.setenv(
        "ROS_PACKAGE_PATH", os.pathsep.join([str(tmp_path / "none"), str(tmp_path / "ros")])
    )
    with no_warnings():
        r = load_robot(p)
    assert r.visual_model().ngeoms == 1
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(pkg))  # the entry is the package itself
    with no_warnings():
        load_robot(p)


def test_explicit_package_dirs_come_first(tmp_path):
    shutil.copy(FINGER_STL, write(tmp_path / "mine" / "pkgx" / "f.stl", ""))
    p = write(tmp_path / "a" / "arm.urdf", ARM.format(visual=mesh("package://pkgx/f.stl")))
    with no_warnings():
        r = load_robot(p, package_dirs=[tmp_path / "mine"])
    assert r.package_dirs[0] == str(tmp_path / "mine")


def test_relative_and_file_uris(tmp_path):
    shutil.copy(FINGER_STL, write(tmp_path / "m" / "f.stl", ""))
    vis = mesh("m/f.stl") + mesh(f"file://{tmp_path}/m/f.stl")
    p = write(tmp_path / "arm.urdf", ARM.format(visual=vis))
    with no_warnings():
        r = load_robot(p)
    assert r.visual_model().ngeoms == 2


def test_missing_meshes_warn_once_with_count_and_first_files_and_the_viewer_skips_them(tmp_path):
    shutil.copy(FINGER_STL, write(tmp_path / "m" / "f.stl", ""))
    vis = "".join(mesh(f"package://nowhere_pkg/m{i}.stl") for i in range(4)) + mesh("m/f.stl")
    p = write(tmp_path / "arm.urdf", ARM.format(visual=vis))
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        r = load_robot(p)
    msgs = [str(w.message) for w in rec]
    assert len(msgs) == 1, msgs
    assert msgs[0].startswith(f"{p}: 4 mesh file(s) not found (package://nowhere_pkg/m0.stl, ")
    assert msgs[0].count("package://") == 3 and "..." in msgs[0]
    geom = r.visual_model()  # no raw Pinocchio ValueError: the missing meshes are left out
    assert geom.ngeoms == 1


# ------------------------------------------------------------------- pickling
def test_robot_loaded_from_a_relative_path_unpickles_elsewhere(tmp_path, monkeypatch):
    shutil.copy(FINGER_STL, write(tmp_path / "here" / "meshes" / "f.stl", ""))
    write(tmp_path / "here" / "robots" / "arm.urdf", ARM.format(visual=mesh("../meshes/f.stl")))
    monkeypatch.chdir(tmp_path / "here")
    with no_warnings():
        r = load_robot("robots/arm.urdf", locked_joints=(), gravity=3.0)
    blob = pickle.dumps(r)
    other = tmp_path / "elsewhere"
    other.mkdir()
    monkeypatch.chdir(other)
    r2 = pickle.loads(blob)
    assert r2.urdf_path == (tmp_path / "here" / "robots" / "arm.urdf").resolve()
    assert r2.gravity == 3.0 and r2.nv == 1
    assert r.visual_model().ngeoms == 1 and r2.visual_model().ngeoms == 1
    np.testing.assert_allclose(r2.gravity_torque(np.zeros(1)), r.gravity_torque(np.zeros(1)))


def test_preset_with_locks_round_trips_through_pickle():
    r = load_robot("two_link", locked_joints={"joint2": 0.5}, gravity=9.8)
    r2 = pickle.loads(pickle.dumps(r))
    assert r2.joint_names == ("joint1",)
    np.testing.assert_allclose(
        r2.gravity_torque(np.array([0.1])), r.gravity_torque(np.array([0.1]))
    )


def test_warnings_point_at_the_callers_line():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        load_robot("panda", locked_joints={"panda_joint4": -4.0}, allow_outside_limits=True)
    assert len(rec) == 1 and rec[0].filename == __file__
    assert issubclass(rec[0].category, UrdfWarning)
