"""Bad URDF input raises our own errors, naming the file, the element and what was expected."""

from __future__ import annotations

import re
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


# --------------------------------------------------------------------------- numbers
TWO = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <origin xyz="{jxyz}" rpy="{jrpy}"/>
    <parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
    <limit lower="{lower}" upper="{upper}" effort="10" velocity="2"/>
    <dynamics damping="{damping}" friction="{friction}"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="{ixyz}" rpy="{irpy}"/><mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <joint name="j2" type="revolute">
    <origin xyz="1 0 0"/><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/>
  </joint>
  <link name="l2">{l2}</link>
</robot>
"""
L2 = (
    '<inertial><origin xyz="0.5 0 0"/><mass value="1"/>'
    '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
)
TWO_DEFAULTS = dict(
    jxyz="0 0 0",
    jrpy="0 0 0",
    lower="-1",
    upper="1",
    damping="0",
    friction="0",
    ixyz="0.5 0 0",
    irpy="0 0 0",
    mass="1",
    ixx="0.1",
    l2=L2,
)


def two(tmp_path, **kw):
    return write(tmp_path, TWO.format(**{**TWO_DEFAULTS, **kw}), "two.urdf")


def test_two_link_template_is_valid(tmp_path):
    r = load_robot(two(tmp_path))
    assert r.nv == 2
    assert sum(i.mass for i in r.model.inertias) == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("field", "value", "line", "element"),
    [
        ("ixyz", "nan 0 0", 11, "link 'l1' <inertial> <origin>: attribute xyz"),
        ("ixyz", "0.5 inf 0", 11, "link 'l1' <inertial> <origin>: attribute xyz"),
        ("ixyz", "a b c", 11, "link 'l1' <inertial> <origin>: attribute xyz"),
        ("ixyz", "0 0", 11, "link 'l1' <inertial> <origin>: attribute xyz"),
        ("irpy", "0 nan 0", 11, "link 'l1' <inertial> <origin>: attribute rpy"),
        ("jxyz", "nan 0 0", 5, "joint 'j1' <origin>: attribute xyz"),
        ("jxyz", "garbage", 5, "joint 'j1' <origin>: attribute xyz"),
        ("jrpy", "0 -inf 0", 5, "joint 'j1' <origin>: attribute rpy"),
        ("lower", "abc", 7, "joint 'j1' <limit>: attribute lower"),
        ("lower", "nan", 7, "joint 'j1' <limit>: attribute lower"),
        ("upper", "inf", 7, "joint 'j1' <limit>: attribute upper"),
        ("damping", "abc", 8, "joint 'j1' <dynamics>: attribute damping"),
        ("friction", "nan", 8, "joint 'j1' <dynamics>: attribute friction"),
        ("mass", "nan", 11, "link 'l1' <inertial> <mass>: attribute value"),
        ("mass", "heavy", 11, "link 'l1' <inertial> <mass>: attribute value"),
        ("ixx", "nan", 12, "link 'l1' <inertial> <inertia>: attribute ixx"),
        ("ixx", "1e400", 12, "link 'l1' <inertial> <inertia>: attribute ixx"),
    ],
)
def test_non_finite_or_non_numeric_values_name_file_line_element(
    tmp_path, field, value, line, element
):
    p = two(tmp_path, **{field: value})
    with pytest.raises(UrdfError, match="expected .*finite number") as exc:
        load_robot(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}:{line}: {element}"), msg
    assert exc.value.line == line


def test_nan_in_inertial_origin_no_longer_deletes_the_mass(tmp_path):
    # Pinocchio drops a link's mass when its <inertial><origin> holds NaN; refused instead
    with pytest.raises(UrdfError, match=r"two\.urdf:11: link 'l1' <inertial> <origin>"):
        load_robot(two(tmp_path, ixyz="0.5 nan 0"))


def test_visual_origin_and_mesh_scale_are_checked(tmp_path):
    vis = '<visual><origin xyz="nan 0 0"/><geometry><box size="1 1 1"/></geometry></visual>'
    with pytest.raises(UrdfError, match=r"link 'l2' <visual> <origin>: attribute xyz='nan"):
        load_robot(two(tmp_path, l2=L2 + vis))
    vis = '<visual><geometry><mesh filename="a.stl" scale="big"/></geometry></visual>'
    with pytest.raises(UrdfError, match=r"link 'l2' <visual> <mesh>: attribute scale='big'"):
        load_robot(two(tmp_path, l2=L2 + vis))


def test_absent_lower_upper_are_explained(tmp_path):
    p = two(tmp_path).read_text().replace('lower="-1" upper="1" effort="10"', 'effort="10"', 1)
    with pytest.raises(UrdfError, match=r"lower and upper absent, which URDF reads as 0"):
        load_robot(write(tmp_path, p))


# ------------------------------------------------------------------ mass matrix
ZERO_INERTIA = '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'


@pytest.mark.parametrize(
    ("l2", "why"),
    [
        ("", r"the links it moves \('l2'\) carry no mass"),
        (f'<inertial><mass value="0"/>{ZERO_INERTIA}</inertial>', "carry no mass"),
        (
            f'<inertial><mass value="1e-9"/>{ZERO_INERTIA}</inertial>',
            r"carry no inertia about its axis",
        ),
        (
            '<inertial><mass value="1"/>'
            '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.1"/></inertial>',
            r"carry no inertia about its axis",
        ),
    ],
    ids=["no-inertial", "mass-0", "dummy-1e-9", "rod-on-axis"],
)
def test_singular_mass_matrix_names_the_joint(tmp_path, l2, why):
    p = two(tmp_path, l2=l2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the point-mass/rod warnings come first
        with pytest.raises(UrdfError, match=why) as exc:
            load_robot(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}:14: joint 'j2': the mass matrix H(q) is singular"), msg
    assert "locked_joints=" in msg and exc.value.element == "joint 'j2'"


def test_massless_leaf_welded_to_a_massive_link_is_fine(tmp_path):
    tip = (
        '<joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/></joint>'
        f'<link name="tip"><inertial><mass value="1e-9"/>{ZERO_INERTIA}</inertial></link>'
    )
    text = two(tmp_path).read_text().replace("</robot>", tip + "</robot>")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = load_robot(write(tmp_path, text))
    assert r.nv == 2


def test_locking_the_only_massive_joint_can_leave_h_singular(tmp_path):
    # j2 carries l2 (1 kg); locking j1 keeps j2, fine. A massless l2 is refused either way.
    p = two(tmp_path, l2="")
    with pytest.raises(UrdfError, match="joint 'j2'.*singular"):
        load_robot(p, locked_joints=["j1"])


# --------------------------------------------------------------------- inertias
def test_point_mass_on_a_moving_link_warns_with_file_and_line(tmp_path):
    l2 = f'<inertial><origin xyz="0.5 0 0"/><mass value="1"/>{ZERO_INERTIA}</inertial>'
    p = two(tmp_path, l2=l2)
    where = re.escape(f"{p}:18: link 'l2' <inertial> <inertia>: a point mass")
    with pytest.warns(UserWarning, match=where):
        r = load_robot(p)
    assert np.linalg.eigvalsh(r.mass_matrix(np.zeros(2))).min() > 0


def test_zero_mass_with_inertia_warns(tmp_path):
    l2 = (
        '<inertial><mass value="0"/>'
        '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>'
    )
    with pytest.warns(UserWarning, match=r"two\.urdf:18: link 'l2'.*but zero mass"):
        load_robot(two(tmp_path, l2=l2))


def test_impossible_inertia_on_a_welded_link_is_still_refused(tmp_path):
    tip = (
        '<joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/></joint>'
        '<link name="tip"><inertial><mass value="0.1"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="1"/></inertial></link>'
    )
    text = two(tmp_path).read_text().replace("</robot>", tip + "</robot>")
    with pytest.raises(UrdfError, match=r"link 'tip' <inertial> <inertia>.*triangle inequality"):
        load_robot(write(tmp_path, text))


def test_impossible_inertia_on_the_fixed_base_only_warns(tmp_path):
    # the root link never moves in a fixed-base model (b1, go1 ship a 1e-6 kg dummy base)
    base = (
        '<link name="base"><inertial><mass value="1e-6"/>'
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="3e-6"/></inertial></link>'
    )
    text = two(tmp_path).read_text().replace('<link name="base"/>', base)
    with pytest.warns(UserWarning, match=r"link 'base'.*triangle inequality.*fixed base"):
        assert load_robot(write(tmp_path, text)).nv == 2


def test_negative_mass_still_refused_on_a_moving_link(tmp_path):
    with pytest.raises(UrdfError, match=r"two\.urdf:11: link 'l1' <inertial> <mass>: mass is -2"):
        load_robot(two(tmp_path, mass="-2"))


def test_joint_loop_is_refused(tmp_path):
    loop = (
        '<link name="a"/><link name="b"/>'
        '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
        '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>'
    )
    text = two(tmp_path).read_text().replace("</robot>", loop + "</robot>")
    with pytest.raises(UrdfError, match="form a loop"):
        load_robot(write(tmp_path, text))


def _erd(rel):
    from ftc_pin.robot.loading import example_robot_data_dir

    return example_robot_data_dir() / "example-robot-data" / "robots" / rel


def test_so101_with_a_dummy_gripper_frame_loads():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = load_robot(_erd("so_arm_description/urdf/so101.urdf"))
    assert r.nv == 6
    assert np.linalg.eigvalsh(r.mass_matrix(np.zeros(6))).min() > 0


def test_baxter_loads_with_its_mimic_fingers_locked():
    p = _erd("baxter_description/urdf/baxter.urdf")
    with pytest.raises(UnsupportedJointError, match=r"l_gripper_r_finger_joint.*r_gripper_r"):
        load_robot(p)  # the message lists every mimic joint to lock
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = load_robot(p, locked_joints=["l_gripper_r_finger_joint", "r_gripper_r_finger_joint"])
    assert r.nv == 17
    q = np.zeros(r.nv)
    np.testing.assert_allclose(r.forward_dynamics(q, q, r.rnea(q, q, np.ones(r.nv))), 1.0)


def test_real_triangle_violation_in_example_robot_data_is_refused():
    with pytest.raises(UrdfError, match=r"allegro_left_hand\.urdf:\d+: link .*triangle"):
        load_robot(_erd("allegro_hand_description/urdf/allegro_left_hand.urdf"))


@pytest.mark.parametrize(
    ("geometry", "match"),
    [
        ('<box size="a b c"/>', r"<box>: attribute size='a b c' is not 3 number"),
        ('<box size="1 1"/>', r"<box>: attribute size='1 1': expected 3 finite"),
        ("<box/>", r"<box>: missing attribute 'size'"),
        ('<cylinder radius="abc" length="1"/>', r"<cylinder>: attribute radius='abc'"),
        ('<cylinder radius="1"/>', r"<cylinder>: missing attribute 'length'"),
        ('<sphere radius="nan"/>', r"<sphere>: attribute radius='nan'"),
        ('<sphere radius="-1"/>', r"<sphere>: attribute radius='-1': expected sizes >= 0"),
        ("<mesh/>", r"<mesh>: has no filename attribute"),
        ("", r": <geometry> holds nothing; expected exactly one of <box>"),
        ("<cone/>", r": <geometry> holds <cone>; expected exactly one of"),
    ],
)
def test_visual_geometry_urdfdom_would_drop_is_refused(tmp_path, geometry, match):
    # urdfdom drops such a visual with a C++ message on stderr and no line number
    vis = f"<visual><geometry>{geometry}</geometry></visual>"
    with pytest.raises(UrdfError, match=r"two\.urdf:18: link 'l2' <visual> ?" + match):
        load_robot(two(tmp_path, l2=L2 + vis))


def test_material_color_and_collision_geometry_are_checked(tmp_path):
    vis = (
        '<visual><geometry><box size="1 1 1"/></geometry>'
        '<material name="m"><color rgba="red"/></material></visual>'
    )
    with pytest.raises(UrdfError, match=r"<visual> <material> <color>: attribute rgba='red'"):
        load_robot(two(tmp_path, l2=L2 + vis))
    col = '<collision><geometry><box size="x"/></geometry></collision>'
    with pytest.raises(UrdfError, match=r"link 'l2' <collision> <box>: attribute size='x'"):
        load_robot(two(tmp_path, l2=L2 + col))


def test_capsule_warns_that_it_is_not_shown(tmp_path):
    vis = '<visual><geometry><capsule radius="0.1" length="1"/></geometry></visual>'
    with pytest.warns(UserWarning, match=r"two\.urdf:18: link 'l2' <visual>: <capsule> is not"):
        r = load_robot(two(tmp_path, l2=L2 + vis))
    assert r.visual_model().ngeoms == 0


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ('<safety_controller soft_lower_limit="abc" k_velocity="1"/>', "soft_lower_limit='abc'"),
        ('<safety_controller soft_lower_limit="-1"/>', "missing attribute 'k_velocity'"),
        ('<calibration rising="abc"/>', "rising='abc'"),
    ],
)
def test_joint_safety_and_calibration_numbers(tmp_path, extra, match):
    # urdfdom rejects these; Pinocchio's message had neither line nor element
    text = two(tmp_path).read_text().replace("</joint>", extra + "</joint>", 1)
    with pytest.raises(UrdfError, match=r"robot\.urdf:9: joint 'j1' <\w+>: .*" + match):
        load_robot(write(tmp_path, text))


def test_mimic_numbers_on_a_locked_joint(tmp_path):
    text = two(tmp_path).read_text()
    text = text.replace("</joint>", '<mimic joint="j2" multiplier="abc"/></joint>', 1)
    with pytest.raises(UrdfError, match=r"joint 'j1' <mimic>: attribute multiplier='abc'"):
        load_robot(write(tmp_path, text), locked_joints=["j1"])


def test_absurd_masses_give_a_non_finite_mass_matrix_error(tmp_path):
    text = two(tmp_path).read_text().replace('<mass value="1"/>', '<mass value="1e300"/>')
    with pytest.raises(UrdfError, match=r"the mass matrix H\(q\) is not finite.*too large"):
        load_robot(write(tmp_path, text))


@pytest.mark.parametrize(
    ("where", "tag", "text"),
    [
        # issue 19's reproducers: each second copy was dropped without a word (5 kg for 2.6)
        (
            "link",
            "inertial",
            '<inertial><mass value="5"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" '
            'iyz="0"/></inertial>',
        ),
        ("inertial", "mass", '<mass value="9"/>'),
        ("joint", "limit", '<limit lower="-2" upper="2" effort="20" velocity="3"/>'),
        ("joint", "dynamics", '<dynamics damping="0.5"/>'),
    ],
)
def test_an_element_the_urdf_allows_once_is_refused_twice(tmp_path, where, tag, text):
    """urdfdom keeps the first copy of a repeated <mass>, <limit>, ... and drops the others."""
    base = urdf(extra='<dynamics damping="0.1"/>' if tag == "dynamics" else "")
    marker = {
        "link": '<link name="l1">',
        "inertial": '<inertial><origin xyz="0.5 0 0"/>',
        "joint": '<axis xyz="0 0 1"/>',
    }[where]
    assert marker in base
    p = write(tmp_path, base.replace(marker, marker + text, 1))
    with pytest.raises(UrdfError, match=rf"has 2 <{tag}> elements in one <{where}>") as info:
        load_robot(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}:") and re.search(r"\.urdf:\d+: (link 'l1'|joint 'j1'): ", msg)
    load_robot(write(tmp_path, base, "one.urdf"))  # one copy of each loads
