"""The MuJoCo validity checker: single and batched checks agree, limits and collisions are caught,
OMPL's callback works, and attached objects change the free space."""

import mujoco
import numpy as np
import pytest

from learned_constraints.exceptions import DimensionMismatch, InvalidData, InvalidOption
from problems.attached_objects import ObjectShape, scene_with_object
from problems.robots import joint_limits, load_model, load_spec
from problems.validity import MujocoValidityChecker


@pytest.fixture(scope="module")
def scene():
    return load_model("arm6", "cup_carry")


@pytest.fixture(scope="module")
def checker(scene):
    return MujocoValidityChecker(scene, lower=joint_limits(scene)[0], upper=joint_limits(scene)[1])


def _reference(model, q):
    data = mujoco.MjData(model)
    data.qpos[: len(q)] = q
    mujoco.mj_forward(model, data)  # the full pipeline, not the checker's shortcut
    return data.ncon == 0


def test_batched_equals_single_equals_mj_forward(scene, checker):
    rng = np.random.default_rng(0)
    lower, upper = joint_limits(scene)
    Q = rng.uniform(lower - 0.2, upper + 0.2, size=(600, 6))  # some outside the limits
    batched = checker.are_valid(Q)
    single = np.array([checker.is_valid(q) for q in Q])
    np.testing.assert_array_equal(batched, single)
    inside = np.all((Q >= lower) & (Q <= upper), axis=1)
    assert not batched[~inside].any()
    reference = np.array([_reference(scene, q) for q in Q[inside]])
    np.testing.assert_array_equal(batched[inside], reference)
    assert 0.2 < batched.mean() < 0.9  # both verdicts occur
    assert checker.n_checks >= 1200


def test_home_is_valid_and_obstacle_contact_is_not(scene, checker):
    assert checker.is_valid(np.zeros(6))
    assert not checker.is_valid(np.array([0.0, 1.9, 0.0, 0.0, 0.0, 0.0]))  # arm bent into the floor


def test_ompl_callback_reads_the_state(checker):
    class State(list):
        pass

    assert checker(State([0.0] * 6)) is True
    assert checker(State([0.0, 1.9, 0, 0, 0, 0])) is False


def test_an_attached_cup_changes_the_free_space():
    spec = load_spec("arm6", "cup_carry")
    plain = load_model("arm6", "cup_carry")
    cup = ObjectShape("cup", "cylinder", (0.035, 0.05))
    carried = scene_with_object(spec, cup, "hand", plain.site_pos[0], plain.site_quat[0])
    lower, upper = joint_limits(plain)
    without = MujocoValidityChecker(plain, lower=lower, upper=upper)
    with_cup = MujocoValidityChecker(carried, lower=lower, upper=upper)
    Q = np.random.default_rng(3).uniform(lower, upper, size=(1500, 6))
    a, b = without.are_valid(Q), with_cup.are_valid(Q)
    assert not np.any(b & ~a)  # the cup only removes free space
    assert np.any(a & ~b)  # and it does remove some
    # A cup left in the world blocks the arm where it stands, but not the hand closing around it.
    placed = scene_with_object(spec, cup, None, (0.55, 0.6, 0.455), free_of=("hand",))
    names = {mujoco.mj_id2name(placed, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(placed.nbody)}
    assert "cup" in names and placed.nexclude == plain.nexclude + 1


def test_bad_arguments(scene, checker):
    with pytest.raises(InvalidOption, match="qpos_indices must lie in"):
        MujocoValidityChecker(scene, qpos_indices=[0, 9])
    with pytest.raises(DimensionMismatch, match="Joint limits must have shape"):
        MujocoValidityChecker(scene, lower=np.zeros(3))
    with pytest.raises(DimensionMismatch, match="d=3 columns"):
        checker.are_valid(np.zeros((2, 3)))
    with pytest.raises(InvalidData, match="NaN or inf"):
        checker.are_valid(np.full((1, 6), np.nan))
    with pytest.raises(InvalidOption, match="geom_type must be one of"):
        ObjectShape("x", "sphere", (0.1,))
    with pytest.raises(InvalidOption, match="no body 'gripper'"):
        scene_with_object(
            load_spec("arm6", "cup_carry"), ObjectShape("x", "box", (0.1, 0.1, 0.1)), "gripper", (0, 0, 0)
        )
