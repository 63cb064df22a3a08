"""Bad URDF input raises our own errors, naming the file, the element and what was expected."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

from ftc_pin import (
    FtcPinError,
    JointNotFoundError,
    UnsupportedJointError,
    UrdfError,
    load_robot,
)

LINK = """<link name="{name}"><inertial><origin xyz="0.5 0 0"/><mass value="{mass}"/>
<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>{visual}</link>"""


def urdf(
    joint_type="revolute",
    limit='<limit lower="-1" upper="1" effort="10" velocity="2"/>',
    mass="1.0",
    ixx="0.1",
    iyy="0.1",
    izz="0.1",
    extra="",
    visual="",
):
    return f"""<?xml version="1.0"?>
<robot name="bad">
  <link name="base"/>
  <joint name="j1" type="{joint_type}">
    <parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    {limit}{extra}
  </joint>
  {LINK.format(name="l1", mass=mass, ixx=ixx, iyy=iyy, izz=izz, visual=visual)}
</robot>
"""


def write(tmp_path, text, name="robot.urdf"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_valid_minimal_urdf_loads(tmp_path):
    r = load_robot(write(tmp_path, urdf()))
    assert r.nv == 1 and r.joint_names == ("j1",)


def test_missing_file(tmp_path):
    p = tmp_path / "nope.urdf"
    with pytest.raises(UrdfError, match="does not exist") as exc:
        load_robot(p)
    assert str(p) in str(exc.value)
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, FtcPinError)


def test_unknown_robot_name_lists_known_names():
    with pytest.raises(UrdfError, match="known robot name.*panda.*two_link|two_link.*panda"):
        load_robot("pandaa")


def test_truncated_xml(tmp_path):
    text = urdf()
    p = write(tmp_path, text[: len(text) // 2])
    with pytest.raises(UrdfError, match="not well-formed XML") as exc:
        load_robot(p)
    assert str(p) in str(exc.value)
    assert exc.value.line is not None


def test_malformed_xml_names_line(tmp_path):
    p = write(tmp_path, '<robot name="x">\n<link name="a">\n</robot>\n')
    with pytest.raises(UrdfError, match=r"robot\.urdf:\d+: not well-formed XML"):
        load_robot(p)


def test_not_a_robot_root(tmp_path):
    with pytest.raises(UrdfError, match=r"root element is <sdf>; expected <robot>"):
        load_robot(write(tmp_path, "<sdf/>"))


def test_empty_file(tmp_path):
    with pytest.raises(UrdfError, match="empty"):
        load_robot(write(tmp_path, ""))


def test_revolute_without_limits(tmp_path):
    p = write(tmp_path, urdf(limit=""))
    with pytest.raises(UrdfError, match=r"joint 'j1': a revolute joint needs <limit") as exc:
        load_robot(p)
    assert exc.value.line == 4 and str(p) in str(exc.value)


def test_limit_lower_above_upper(tmp_path):
    lim = '<limit lower="1" upper="-1" effort="10" velocity="2"/>'
    with pytest.raises(UrdfError, match=r"joint 'j1'.*expected lower < upper"):
        load_robot(write(tmp_path, urdf(limit=lim)))


def test_non_numeric_attribute(tmp_path):
    lim = '<limit lower="-1" upper="1" effort="ten" velocity="2"/>'
    with pytest.raises(UrdfError, match=r"joint 'j1' <limit>: attribute effort='ten'"):
        load_robot(write(tmp_path, urdf(limit=lim)))


def test_locked_joint_that_does_not_exist(tmp_path):
    with pytest.raises(JointNotFoundError, match=r"no joint 'elbow'.*valid joints are: j1"):
        load_robot(write(tmp_path, urdf()), locked_joints=["elbow"])
    with pytest.raises(JointNotFoundError, match="panda_joint1"):
        load_robot("panda", locked_joints=["panda_joint99"])


def test_locking_every_joint_is_refused(tmp_path):
    with pytest.raises(UrdfError, match="locks every movable joint"):
        load_robot(write(tmp_path, urdf()), locked_joints=["j1"])


def test_no_movable_joint(tmp_path):
    p = write(tmp_path, urdf(joint_type="fixed", limit=""))
    with pytest.raises(UrdfError, match="has no movable joint"):
        load_robot(p)


@pytest.mark.parametrize("jtype", ["floating", "planar", "spherical", "ball"])
def test_unsupported_joint_type_names_the_joint(tmp_path, jtype):
    with pytest.raises(
        UnsupportedJointError, match=rf"joint 'j1': type '{jtype}' is not supported"
    ):
        load_robot(write(tmp_path, urdf(joint_type=jtype, limit="")))


def test_mimic_joint_refused_unless_locked(tmp_path):
    mimic = '<mimic joint="j0" multiplier="1"/>'
    with pytest.raises(
        UnsupportedJointError, match=r"joint 'j1': <mimic> joints are not supported"
    ):
        load_robot(write(tmp_path, urdf(extra=mimic)))


def test_negative_mass(tmp_path):
    with pytest.raises(UrdfError, match=r"link 'l1' <inertial> <mass>: mass is -1 kg; expected"):
        load_robot(write(tmp_path, urdf(mass="-1")))


def test_inertia_not_positive_definite(tmp_path):
    with pytest.raises(UrdfError, match=r"link 'l1' <inertial> <inertia>: inertia is not positive"):
        load_robot(write(tmp_path, urdf(ixx="-0.1")))


def test_inertia_violating_triangle_inequality(tmp_path):
    with pytest.raises(UrdfError, match="triangle inequality"):
        load_robot(write(tmp_path, urdf(ixx="0.01", iyy="0.01", izz="1.0")))


def test_entity_expansion_is_refused_quickly(tmp_path):
    lol = '<?xml version="1.0"?>\n<!DOCTYPE robot [\n<!ENTITY a "aaaaaaaaaa">\n'
    for i in range(1, 10):
        lol += f'<!ENTITY {chr(97 + i)} "{("&" + chr(96 + i) + ";") * 10}">\n'
    lol += ']>\n<robot name="&j;"><link name="base"/></robot>\n'
    t0 = time.perf_counter()
    with pytest.raises(UrdfError, match="DOCTYPE|entit"):
        load_robot(write(tmp_path, lol))
    assert time.perf_counter() - t0 < 5.0  # a guard against a hang, not a benchmark


def test_huge_file_is_refused_without_parsing(tmp_path):
    p = tmp_path / "huge.urdf"
    with p.open("w") as f:
        f.write('<robot name="x">')
        f.write("<!--" + "x" * (21 * 1024 * 1024) + "-->")
        f.write("</robot>")
    with pytest.raises(UrdfError, match="larger than"):
        load_robot(p)


def test_missing_meshes_warn_but_dynamics_load(tmp_path):
    vis = '<visual><geometry><mesh filename="package://nowhere/meshes/l1.stl"/></geometry></visual>'
    p = write(tmp_path, urdf(visual=vis))
    with pytest.warns(UserWarning, match=r"1 mesh file\(s\) not found .*l1\.stl"):
        r = load_robot(p)
    assert r.nv == 1
    assert np.all(np.isfinite(r.gravity_torque(np.zeros(1))))


def test_bundled_robots_load_without_mesh_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_robot("two_link")
        load_robot("panda")


def test_joint_index_errors(two_link):
    assert two_link.joint_index("joint2") == 1
    assert two_link.joint_index(0) == 0
    with pytest.raises(JointNotFoundError, match="no joint 'joint3'.*joint1, joint2"):
        two_link.joint_index("joint3")
    with pytest.raises(JointNotFoundError, match=r"index must be in \[0, 2\)"):
        two_link.joint_index(2)
