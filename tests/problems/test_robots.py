"""The MJCF robots: they load, are collision-free at home, filter self-collision, and their batched
kinematics agrees with MuJoCo's single-state functions."""

import mujoco
import numpy as np
import pytest

from learned_constraints.exceptions import InvalidOption, UnknownName
from problems.robots import ROBOTS, Kinematics, joint_limits, load_model, robot_info, scene_path, site_id


@pytest.fixture(scope="module")
def arm6():
    return load_model("arm6", "scene")


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_every_scene_loads_and_is_collision_free_at_home(robot):
    info = robot_info(robot)
    for scene in info.scenes:
        model = load_model(robot, scene)
        assert model.nq == info.ambient_dim == model.nv
        data = mujoco.MjData(model)
        data.qpos[:] = info.home
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        assert data.ncon == 0, f"{robot}/{scene} has contacts at home"
        assert site_id(model, "ee") >= 0


def test_links_collide_with_each_other_and_with_obstacles(arm6):
    """The bitmask scheme tests link-link and link-obstacle pairs (a wrong scheme silently disables them)."""
    data = mujoco.MjData(arm6)
    rng = np.random.default_rng(0)
    lower, upper = joint_limits(arm6)
    pairs = set()
    for _ in range(3000):
        data.qpos[:] = rng.uniform(lower, upper)
        mujoco.mj_kinematics(arm6, data)
        mujoco.mj_collision(arm6, data)
        for contact in data.contact[: data.ncon]:
            bodies = {int(arm6.geom_bodyid[contact.geom1]), int(arm6.geom_bodyid[contact.geom2])}
            pairs.add(frozenset(bodies))
    world = 0
    self_pairs = [p for p in pairs if world not in p]
    obstacle_pairs = [p for p in pairs if world in p]
    assert self_pairs and obstacle_pairs
    # Adjacent bodies never appear (parent-child filtering plus the base-link1 exclude).
    for pair in self_pairs:
        a, b = sorted(pair)
        assert arm6.body_parentid[b] != a


def test_base_and_first_link_are_excluded():
    """The base is welded to the world, so MuJoCo's parent filter does not cover base-link1."""
    spec = mujoco.MjSpec.from_file(str(scene_path("arm6", "scene")))
    excluded = {(e.bodyname1, e.bodyname2) for e in spec.excludes}
    assert ("base", "link1") in excluded


def test_batched_kinematics_matches_single_state(arm6):
    kinematics = Kinematics(arm6, chunk=64)
    rng = np.random.default_rng(1)
    Q = rng.uniform(*joint_limits(arm6), size=(150, 6))  # several chunks, batch path
    kin = kinematics.evaluate(Q)
    data = mujoco.MjData(arm6)
    jacp, jacr = np.zeros((3, 6)), np.zeros((3, 6))
    for row in (0, 63, 64, 149):
        data.qpos[:] = Q[row]
        mujoco.mj_kinematics(arm6, data)
        mujoco.mj_comPos(arm6, data)
        mujoco.mj_jacSite(arm6, data, jacp, jacr, 0)
        np.testing.assert_allclose(kin.positions[row, 0], data.site_xpos[0], atol=1e-12)
        np.testing.assert_allclose(kin.rotations[row, 0], data.site_xmat[0].reshape(3, 3), atol=1e-12)
        np.testing.assert_allclose(kin.jacp[row, 0], jacp, atol=1e-12)
        np.testing.assert_allclose(kin.jacr[row, 0], jacr, atol=1e-12)
    small = kinematics.evaluate(Q[:3])  # single-state loop path
    np.testing.assert_allclose(small.jacp, kin.jacp[:3], atol=1e-12)


def test_position_jacobian_matches_finite_differences(arm6):
    kinematics = Kinematics(arm6)
    q = np.array([0.3, -0.4, 1.1, 0.2, 0.5, -0.7])
    _, _, jacp, _ = kinematics.pose_and_jacobian(q)
    numeric = np.empty((3, 6))
    for i in range(6):
        step = np.zeros(6)
        step[i] = 1e-6
        numeric[:, i] = (kinematics.pose(q + step)[0] - kinematics.pose(q - step)[0]) / 2e-6
    np.testing.assert_allclose(jacp, numeric, atol=1e-8)


def test_handover_has_two_sites_and_eight_joints():
    model = load_model("handover", "handover")
    kinematics = Kinematics(model, sites=("ee", "tray"))
    q = np.array([0, 0, 0, 0, 0, 0, 0.8, -0.3])
    kin = kinematics.evaluate(q[None])
    np.testing.assert_allclose(kin.positions[0, 1, :2], [0.8, -0.3])  # the tray rides on the base


def test_errors_name_what_is_available(arm6):
    with pytest.raises(UnknownName, match="Unknown robot 'arm7'. Available: arm3, arm6, handover"):
        load_model("arm7")
    with pytest.raises(UnknownName, match="Unknown scene of robot 'arm3' 'kitchen'"):
        load_model("arm3", "kitchen")
    with pytest.raises(UnknownName, match="Unknown site 'gripper'"):
        Kinematics(arm6, sites=("gripper",))
    with pytest.raises(InvalidOption, match="chunk must be >= 1"):
        Kinematics(arm6, chunk=0)
