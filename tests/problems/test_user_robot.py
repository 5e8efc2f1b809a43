"""A user's own MuJoCo robot: loading (includes, meshes, URDF), planned joints and keyframes, what
counts as a collision, attached bodies, the documented errors, and the picture of a path.

The scene: a 4-joint arm (yaw, shoulder, elbow, wrist roll) with a palm and two fingers on unplanned
slide joints, on a table; a shelf (from an included file) with a free-joint box resting on it, 0.5 mm
into the board; a cabinet (a mesh) overhead on the other side; a knob on an unlimited hinge.
"""

import math

import matplotlib.image
import mujoco
import numpy as np
import pytest

from learned_constraints.exceptions import InvalidData, InvalidOption, UnknownName
from problems.user_robot import SUPPORT_TOLERANCE, Attachment, UserRobot

ARM = ["yaw", "shoulder", "elbow", "wrist"]
BOX_AT_HAND = Attachment("box", "hand")
GRASP = np.array([math.pi / 2, 0.0, 0.0, 0.0])  # arm over the shelf, palm 2 mm into the box
LIFTED = np.array([math.pi / 2, -0.2, 0.0, 0.0])  # GRASP with the arm raised
PUSHED = np.array([math.pi / 2, 0.005, 0.0, 0.0])  # GRASP lowered: a carried box 4.3 mm into the board
NUDGED = np.array([math.pi / 2, 0.0007, 0.0, 0.0])  # lowered less: a carried box 1.0 mm into the board
UNDER_CABINET = np.array([-math.pi / 2, 0.0, -math.pi / 2, 0.0])  # forearm up, 2 cm under the cabinet
INTO_CABINET = np.array([-math.pi / 2, -0.9, 0.0, 0.0])  # the forearm through the cabinet
INTO_SHELF = np.array([math.pi / 2, 0.1, 0.0, 0.0])  # arm lowered into the shelf board
FOLDED = np.array([0.0, 0.0, -3.0, 0.0])  # hand folded back onto link1 and link2

SCENE = """
<mujoco model="user_arm">
  <compiler angle="radian"/>
  <asset>
    <mesh name="plate" file="plate.obj"/>
  </asset>
  <!--DEFAULTS-->
  <worldbody>
    <geom name="table" type="box" pos="0 0 0.2" size="0.9 0.9 0.2" rgba="0.8 0.8 0.8 1"/>
    <geom name="cabinet" type="mesh" mesh="plate" pos="0 -0.35 1.0" rgba="0.3 0.3 0.8 1"/>
    <body name="base" pos="0 0 0.45"><!--ARMCLASS-->
      <geom name="base_geom" type="cylinder" size="0.06 0.05"/>
      <body name="link1" pos="0 0 0.05">
        <joint name="yaw" axis="0 0 1" range="-3.14 3.14"/>
        <geom name="link1_geom" type="capsule" fromto="0 0 0 0 0 0.1" size="0.04"/>
        <body name="link2" pos="0 0 0.1">
          <joint name="shoulder" axis="0 1 0" range="-2 2"/>
          <geom name="link2_geom" type="capsule" fromto="0 0 0 0.35 0 0" size="0.035"/>
          <body name="link3" pos="0.35 0 0">
            <joint name="elbow" axis="0 1 0" range="-3.1 3.1"/>
            <geom name="link3_geom" type="capsule" fromto="0 0 0 0.3 0 0" size="0.025"/>
            <body name="hand" pos="0.3 0 0">
              <joint name="wrist" axis="1 0 0" range="-1.5 1.5"/>
              <geom name="palm" type="box" pos="0.02 0 0" size="0.02 0.055 0.02"/>
              <site name="ee" pos="0.05 0 0"/>
              <body name="finger_l" pos="0.05 0.05 0">
                <joint name="finger_l" type="slide" axis="0 -1 0" range="0 0.012"/>
                <geom name="finger_l_geom" type="box" size="0.01 0.005 0.015"/>
              </body>
              <body name="finger_r" pos="0.05 -0.05 0">
                <joint name="finger_r" type="slide" axis="0 1 0" range="0 0.012"/>
                <geom name="finger_r_geom" type="box" size="0.01 0.005 0.015"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="knob" pos="-0.3 -0.3 0.4195">
      <joint name="knob" axis="0 0 1" limited="false"/>
      <geom name="knob_geom" type="cylinder" size="0.02 0.02"/>
    </body>
  </worldbody>
  <include file="shelf.xml"/>
  <contact>
    <exclude body1="base" body2="link1"/>
    <!--EXCLUDES-->
  </contact>
  <keyframe>
    <!-- qpos: yaw shoulder elbow wrist, finger_l finger_r, knob, box (pos, quat) -->
    <key name="open" qpos="0 0 0 0  0.002 0.002  0  0 0.728 0.6 1 0 0 0"/>
    <key name="closed" qpos="0 0 0 0  0.008 0.008  0  0 0.728 0.6 1 0 0 0"/>
  </keyframe>
</mujoco>
"""

SHELF = """
<mujoco>
  <worldbody>
    <body name="shelf" pos="0 0.74 0.4">
      <geom name="shelf_board" type="box" pos="0 0 0.1555" size="0.08 0.08 0.01" rgba="0.6 0.4 0.2 1"/>
      <geom name="shelf_post" type="box" pos="0 0.07 0.07" size="0.02 0.01 0.075" rgba="0.6 0.4 0.2 1"/>
    </body>
    <body name="box" pos="0 0.728 0.6">
      <freejoint name="box_free"/>
      <geom name="box_geom" type="box" size="0.04 0.04 0.035" rgba="0.85 0.15 0.15 1"/>
    </body>
  </worldbody>
</mujoco>
"""

# A plate 0.4 x 0.3 x 0.04 m: 8 vertices, 12 triangles.
PLATE_OBJ = "\n".join(
    [f"v {x} {y} {z}" for z in (-0.02, 0.02) for x, y in ((-0.2, -0.15), (0.2, -0.15), (0.2, 0.15), (-0.2, 0.15))]
    + [
        f"f {a} {b} {c}"
        for a, b, c in (
            (1, 3, 2),
            (1, 4, 3),
            (5, 6, 7),
            (5, 7, 8),
            (1, 2, 6),
            (1, 6, 5),
            (2, 3, 7),
            (2, 7, 6),
            (3, 4, 8),
            (3, 8, 7),
            (4, 1, 5),
            (4, 5, 8),
        )  # fmt: skip
    ]
)

URDF = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base">
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
    <collision><origin xyz="0.3 0.3 0"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <link name="upper">
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.3 0 0"/><geometry><box size="0.4 0.04 0.04"/></geometry></collision>
  </link>
  <link name="lower">
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.2 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="hip" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="knee" type="revolute"><parent link="upper"/><child link="lower"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint>
</robot>
"""


def _write_scene(folder, name="scene.xml", defaults="", arm_class="", excludes=""):
    (folder / "shelf.xml").write_text(SHELF)
    (folder / "plate.obj").write_text(PLATE_OBJ)
    xml = SCENE.replace("<!--DEFAULTS-->", defaults).replace("<!--EXCLUDES-->", excludes)
    xml = xml.replace(
        '<body name="base" pos="0 0 0.45"><!--ARMCLASS-->', f'<body name="base" pos="0 0 0.45"{arm_class}>'
    )
    (folder / name).write_text(xml)
    return folder / name


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("user_robot")


@pytest.fixture(scope="module")
def scene(folder):
    return _write_scene(folder)


@pytest.fixture(scope="module")
def robot(scene):
    return UserRobot(scene, ARM)


@pytest.fixture(scope="module")
def checker(robot):
    return robot.validity_checker()


@pytest.fixture(scope="module")
def carrying(robot):
    return robot.validity_checker([BOX_AT_HAND], grasp=GRASP)


def _body_position(robot, checker, name):
    return checker.data.xpos[robot.model.body(name).id].copy()


# ---- loading -----------------------------------------------------------------------------------
def test_include_and_mesh_load(robot):
    model = robot.model
    assert model.nmesh == 1 and model.geom("cabinet").type == mujoco.mjtGeom.mjGEOM_MESH
    assert model.body("shelf").id > 0 and model.body("box").id > 0  # from the included file


def test_planned_joints_and_limits_come_from_the_model(robot):
    assert robot.joint_names == tuple(ARM) and robot.ambient_dim == 4
    np.testing.assert_array_equal(robot.qpos_indices, [0, 1, 2, 3])
    np.testing.assert_allclose(robot.lower, [-3.14, -2.0, -3.1, -1.5])
    np.testing.assert_allclose(robot.upper, [3.14, 2.0, 3.1, 1.5])
    moved = {robot.body_name(b) for b in robot.moved_bodies}
    assert moved == {"link1", "link2", "link3", "hand", "finger_l", "finger_r"}


def test_joints_in_any_order(scene):
    robot = UserRobot(scene, ["elbow", "yaw"])
    np.testing.assert_array_equal(robot.qpos_indices, [2, 0])
    np.testing.assert_allclose(robot.upper, [3.1, 3.14])
    checker = robot.validity_checker()
    assert checker.is_valid(np.array([0.0, 0.0])) and not checker.is_valid(np.array([-3.0, 0.0]))  # folded


@pytest.mark.parametrize(
    ("keyframe", "fingers"), [(None, 0.0), ("open", 0.002), (0, 0.002), ("closed", 0.008), (1, 0.008)]
)
def test_keyframe_sets_the_unplanned_joints(scene, keyframe, fingers):
    robot = UserRobot(scene, ARM, keyframe=keyframe)
    finger_qpos = [robot.model.joint(name).qposadr[0] for name in ("finger_l", "finger_r")]
    np.testing.assert_allclose(robot.base_qpos[finger_qpos], fingers)
    checker = robot.validity_checker()
    checker.is_valid(np.array([0.3, 0.2, 0.1, 0.0]))
    np.testing.assert_allclose(checker.data.qpos[finger_qpos], fingers)  # what is checked
    np.testing.assert_allclose(checker.data.qpos[:4], [0.3, 0.2, 0.1, 0.0])


def test_urdf_compiles(tmp_path):
    (tmp_path / "two_link.urdf").write_text(URDF)
    robot = UserRobot(tmp_path / "two_link.urdf", ["hip", "knee"])
    np.testing.assert_allclose(robot.lower, [-1.5, -2.5])
    checker = robot.validity_checker()
    assert checker.is_valid(np.array([0.0, 0.0]))
    # The URDF's root link is merged into the world: its post stops the upper link at 45 degrees.
    assert checker.find_collision(np.array([math.pi / 4, 0.0]))[:2] == ("body 'world'", "body 'upper'")


# ---- what is a collision -----------------------------------------------------------------------
def test_the_resting_box_does_not_make_configurations_invalid(robot, checker):
    assert checker.is_valid(np.zeros(4))
    assert checker.data.ncon > 0  # MuJoCo does report the box on the board (and the knob on the table)
    bodies = {robot.body_name(robot.model.geom_bodyid[g]) for g in checker.data.contact.geom.ravel()}
    assert bodies == {"box", "shelf", "knob", "world"}


@pytest.mark.parametrize(
    ("q", "first", "second"),
    [
        (INTO_CABINET, "body 'link3' (geom 'link3_geom')", "body 'world' (geom 'cabinet')"),
        (INTO_SHELF, "body 'link3' (geom 'link3_geom')", "body 'shelf' (geom 'shelf_board')"),
        (FOLDED, "body 'link1' (geom 'link1_geom')", "body 'hand' (geom 'palm')"),
        (GRASP, "body 'hand' (geom 'palm')", "body 'box' (geom 'box_geom')"),  # the box is an obstacle
    ],
)
def test_the_arm_hitting_the_scene_or_itself_is_invalid(checker, q, first, second):
    assert not checker.is_valid(q)
    found = checker.find_collision(q)
    assert found[:2] == (first, second) and found[2] < 0


def test_self_collision_follows_exclude_and_contype(folder, checker):
    excluded = UserRobot(
        _write_scene(
            folder,
            "excluded.xml",
            excludes='<exclude body1="link1" body2="hand"/><exclude body1="link2" body2="hand"/>',
        ),
        ARM,
    ).validity_checker()
    assert excluded.is_valid(FOLDED) and not excluded.is_valid(INTO_CABINET)
    # Arm geoms contype=2 conaffinity=1: no pair of arm geoms is tested, arm-scene pairs still are.
    masked = UserRobot(
        _write_scene(
            folder,
            "masked.xml",
            defaults='<default><default class="arm"><geom contype="2" conaffinity="1"/></default></default>',
            arm_class=' childclass="arm"',
        ),
        ARM,
    ).validity_checker()
    assert masked.is_valid(FOLDED) and not masked.is_valid(INTO_CABINET) and not masked.is_valid(INTO_SHELF)
    assert not checker.is_valid(FOLDED)


def test_verdicts_match_the_contacts_of_mj_forward(robot, checker):
    """Valid iff no contact of mj_forward's full pipeline involves a moved body; batched == single."""
    rng = np.random.default_rng(0)
    Q = rng.uniform(robot.lower - 0.1, robot.upper + 0.1, size=(400, 4))
    batched = checker.are_valid(Q)
    np.testing.assert_array_equal(batched, [checker.is_valid(q) for q in Q])
    data, moved = mujoco.MjData(robot.model), set(robot.moved_bodies.tolist())
    inside = np.all((Q >= robot.lower) & (Q <= robot.upper), axis=1)
    assert not batched[~inside].any()
    for q, valid in zip(Q[inside], batched[inside]):
        data.qpos[:] = robot.base_qpos
        data.qpos[:4] = q
        mujoco.mj_forward(robot.model, data)
        bodies = robot.model.geom_bodyid[data.contact.geom]
        assert valid == (not np.isin(bodies, list(moved)).any())
    assert 0.2 < batched[inside].mean() < 0.9


def test_ompl_callback_and_counter(robot):
    checker = robot.validity_checker()
    assert checker(list(np.zeros(4))) is True and checker(list(FOLDED)) is False
    checker.are_valid(np.zeros((3, 4)))
    assert checker.n_checks == 5 and checker.ambient_dim == 4
    assert not checker.is_valid(np.array([np.nan, 0.0, 0.0, 0.0]))
    assert not checker.is_valid(np.array([0.0, 2.1, 0.0, 0.0]))  # outside the shoulder's range


# ---- attached bodies ---------------------------------------------------------------------------
def test_contacts_between_the_box_and_the_hand_are_ignored(robot, checker, carrying):
    assert not checker.is_valid(GRASP)  # palm 2 mm into the box
    assert carrying.is_valid(GRASP)
    assert robot.validity_checker([BOX_AT_HAND]).is_valid(GRASP)  # the grasp moment itself


def test_the_carried_box_moves_with_the_hand(robot, carrying):
    offsets = []
    for q in (GRASP, LIFTED, UNDER_CABINET, np.array([0.4, -0.5, 0.8, 1.0])):
        carrying.is_valid(q)
        hand, box = _body_position(robot, carrying, "hand"), _body_position(robot, carrying, "box")
        rotation = carrying.data.xmat[robot.model.body("hand").id].reshape(3, 3)
        offsets.append(rotation.T @ (box - hand))  # the box in the hand's frame
    np.testing.assert_allclose(offsets, [offsets[0]] * len(offsets), atol=1e-9)
    carrying.is_valid(LIFTED)
    assert _body_position(robot, carrying, "box")[2] > 0.7  # lifted with the arm
    np.testing.assert_allclose(robot.base_qpos[7:10], [0.0, 0.728, 0.6])  # the rest pose is unchanged


def test_the_carried_box_collides_with_the_cabinet(robot, checker, carrying):
    assert checker.is_valid(UNDER_CABINET)
    assert not carrying.is_valid(UNDER_CABINET)
    assert carrying.find_collision(UNDER_CABINET)[:2] == (
        "body 'box' (geom 'box_geom')",
        "body 'world' (geom 'cabinet')",
    )
    assert robot.validity_checker([BOX_AT_HAND]).is_valid(UNDER_CABINET)  # grasp=None: the box stays at rest


def test_lifting_the_box_is_fine_pushing_it_through_the_shelf_is_not(robot, carrying):
    assert carrying.is_valid(LIFTED)
    assert carrying.is_valid(NUDGED)  # 1.0 mm into the board: within the 0.5 mm at rest + 1 mm
    assert SUPPORT_TOLERANCE == 1e-3
    found = carrying.find_collision(PUSHED)
    assert found[:2] == ("body 'shelf' (geom 'shelf_board')", "body 'box' (geom 'box_geom')")
    assert -0.005 < found[2] < -0.0015
    # A grasp of its own (raised): the box hangs in the air relative to that grasp, and touches nothing.
    assert robot.validity_checker([BOX_AT_HAND], grasp=LIFTED).is_valid(GRASP + [0.0, -0.3, 0.0, 0.0])


def test_fingers_are_part_of_the_carrier(scene):
    """Fingers on unplanned slide joints are rigid with the hand: their contacts with the box are ignored."""
    closed = UserRobot(scene, ARM, keyframe="closed")  # fingers 3 mm into the box at GRASP
    plain = closed.validity_checker()
    plain.is_valid(GRASP)
    touching = {closed.body_name(closed.model.geom_bodyid[g]) for g in plain.data.contact.geom.ravel()}
    assert {"finger_l", "finger_r", "hand", "box"} <= touching
    assert closed.validity_checker([BOX_AT_HAND], grasp=GRASP).is_valid(GRASP)
    assert closed.validity_checker([Attachment("box", "finger_l")], grasp=GRASP).is_valid(GRASP)
    assert not closed.validity_checker([Attachment("box", "link3")], grasp=GRASP).is_valid(GRASP)  # palm, fingers


# ---- errors ------------------------------------------------------------------------------------
def test_missing_and_broken_files(tmp_path):
    with pytest.raises(InvalidData, match="'.*nowhere.xml' does not exist"):
        UserRobot(tmp_path / "nowhere.xml", ARM)
    broken = tmp_path / "broken.xml"
    broken.write_text('<mujoco><worldbody><geom type="box"/></worldbody></mujoco>')
    with pytest.raises(InvalidData, match="MuJoCo cannot compile .*size 0 must be positive") as error:
        UserRobot(broken, ARM)
    assert "\n" not in str(error.value)
    missing_include = tmp_path / "missing_include.xml"
    missing_include.write_text('<mujoco><include file="absent.xml"/></mujoco>')
    with pytest.raises(InvalidData, match="MuJoCo cannot compile .*absent.xml"):
        UserRobot(missing_include, ARM)


@pytest.mark.parametrize(
    ("joints", "keyframe", "error", "match"),
    [
        (
            ["yaw", "elbw"],
            None,
            UnknownName,
            "Unknown joint 'elbw'. Available: box_free, elbow, finger_l, finger_r, knob, shoulder, wrist, yaw.",
        ),
        (["yaw", "knob"], None, InvalidOption, "Joint 'knob' has no range; .*range="),
        (["box_free"], None, InvalidOption, "Joint 'box_free' is a free joint; a planned joint must be a hinge"),
        ([], None, InvalidOption, "joints is empty"),
        (["yaw", "yaw"], None, InvalidOption, "joints lists yaw more than once"),
        ("yaw", None, InvalidOption, "joints must be a list of joint names"),
        (ARM, "half_open", UnknownName, "Unknown keyframe 'half_open'. Available: closed, open."),
        (ARM, 2, InvalidOption, "Keyframe 2 does not exist: the model has 2 keyframe"),
        (ARM, True, InvalidOption, "keyframe must be an index, a name or None"),
    ],
)
def test_bad_joints_and_keyframes(scene, joints, keyframe, error, match):
    with pytest.raises(error, match=match):
        UserRobot(scene, joints, keyframe=keyframe)


@pytest.mark.parametrize(
    ("q", "match"),
    [
        (
            [0.0, 0.0, 0.0],
            r"start has shape \(3,\), but the robot has d=4 planned joints \(yaw, shoulder, elbow, wrist\)",
        ),
        ([0.0, 2.5, 0.0, 0.0], r"start: joint 'shoulder' = 2.5 is outside its range \[-2, 2\]"),
        ([0.0, 0.0, np.nan, 0.0], "start: joint 'elbow' = nan; give a finite value"),
        (
            INTO_CABINET,
            "start is in collision: body 'link3' \\(geom 'link3_geom'\\) touches body 'world' \\(geom 'cabinet'\\) "
            "\\(penetration 129.4 mm\\)",
        ),
    ],
)
def test_check_configuration_names_the_problem(robot, q, match):
    with pytest.raises(InvalidOption, match=match) as error:
        robot.check_configuration(q, "start")
    assert "\n" not in str(error.value)


def test_check_configuration_passes_and_uses_attachments(robot):
    robot.check_configuration(np.zeros(4), "start")
    with pytest.raises(InvalidOption, match="body 'hand' .* touches body 'box'"):
        robot.check_configuration(GRASP, "transition into carry")
    robot.check_configuration(GRASP, "transition into carry", attachments=[BOX_AT_HAND])


@pytest.mark.parametrize(
    ("attachments", "grasp", "error", "match"),
    [
        ([Attachment("shelf", "hand")], None, InvalidOption, "Body 'shelf' has no free joint.*<freejoint/>"),
        ([Attachment("box", "shelf")], None, InvalidOption, "Body 'shelf' does not move with the planned joints.*hand"),
        ([Attachment("cup", "hand")], None, UnknownName, "Unknown body 'cup'. Available: .*box"),
        ([BOX_AT_HAND, Attachment("box", "link3")], None, InvalidOption, "attached more than once"),
        ([BOX_AT_HAND], [0.0, 0.0], InvalidOption, "grasp has shape"),
        ([BOX_AT_HAND], [0.0, 0.0, 4.0, 0.0], InvalidOption, "grasp: joint 'elbow' = 4 is outside"),
    ],
)
def test_bad_attachments(robot, attachments, grasp, error, match):
    with pytest.raises(error, match=match):
        robot.validity_checker(attachments, grasp=grasp)


@pytest.mark.parametrize(("body", "to", "match"), [("box", "box", "to itself"), ("", "hand", "must be a body name")])
def test_attachment_checks_its_fields(body, to, match):
    with pytest.raises(InvalidOption, match=match):
        Attachment(body, to)


# ---- pictures ----------------------------------------------------------------------------------
def test_render_path_writes_a_png(robot, tmp_path):
    reach = np.linspace([0.0, -0.3, 0.3, 0.0], GRASP, 5)
    carry = np.linspace(GRASP, UNDER_CABINET + [0.0, -0.3, 0.0, 0.0], 6)
    path = np.vstack([reach, carry])
    out = tmp_path / "user_path.png"
    robot.render_path(
        path, out, stage_index=[0] * 5 + [1] * 6, attachments=[(), (BOX_AT_HAND,)], width=160, height=120, n_ghosts=3
    )
    image = matplotlib.image.imread(out)
    assert image.shape[:2] == (120, 160) and image.std() > 0.01


def test_render_path_rejects_bad_input(robot, tmp_path):
    with pytest.raises(UnknownName, match="Unknown site 'tip'. Available: ee."):
        robot.render_path(np.zeros((2, 4)), tmp_path / "x.png", site="tip")
    with pytest.raises(InvalidOption, match="stage_index must give"):
        robot.render_path(np.zeros((2, 4)), tmp_path / "x.png", stage_index=[0, 1], attachments=[()])
