"""Kinematic features: site poses and Jacobians equal MuJoCo's, in numpy, torch and numba, and survive a checkpoint."""

import json

import mujoco
import numpy as np
import pytest
import torch

from learned_constraints import DimensionMismatch, InvalidData, InvalidOption, UnknownName
from learned_constraints.compiled_kinematics import evaluate_point
from learned_constraints.kinematic_features import FIXED, HINGE, SLIDE, KinematicFeatures
from problems.robots import load_model

# A free-floating object first in qpos; a mount on an unplanned hinge; then 7 planned joints (j4 a
# slide) with off-centre anchors, varied axes, rotated bodies, `ref` values, an unplanned hinge and
# an unplanned ball joint inside the chain, and two joints in one body.
ARM_XML = """
<mujoco model="arm7">
  <compiler angle="radian"/>
  <worldbody>
    <body name="object" pos="1 1 0.2">
      <freejoint name="object_free"/>
      <geom type="box" size="0.05 0.05 0.05"/>
      <site name="object_site"/>
    </body>
    <body name="mount" pos="0.1 -0.2 0.3" quat="0.9 0.1 0.3 0.2">
      <joint name="mount_yaw" axis="0 0 1" pos="0.05 0 0"/>
      <geom type="sphere" size="0.05"/>
      <site name="mount_site" pos="0 0 0.05"/>
      <body name="l1" pos="0 0 0.1" euler="0.1 0.2 0.3">
        <joint name="j1" axis="0 0 1" pos="0.01 0.02 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.03"/>
        <body name="l2" pos="0 0.05 0.2" quat="0.8 -0.2 0.1 0.4">
          <joint name="j2" axis="0 1 0" pos="0 0 0.03" ref="0.4"/>
          <geom type="capsule" fromto="0 0 0 0.1 0 0.3" size="0.03"/>
          <body name="l3" pos="0.1 0 0.3">
            <joint name="j3" axis="1 1 0" pos="0.02 0 0"/>
            <geom type="sphere" size="0.03"/>
            <body name="l4" pos="0 0 0.2" euler="0.5 0 0">
              <joint name="fixed_hinge" axis="0 1 0" pos="0 0.01 0" ref="0.25"/>
              <geom type="sphere" size="0.03"/>
              <body name="l5" pos="0 0 0.1">
                <joint name="j4" type="slide" axis="0 0.6 0.8" ref="0.05"/>
                <joint name="j5" axis="1 0 0" pos="0 0 0.02"/>
                <geom type="sphere" size="0.03"/>
                <site name="elbow" pos="0.03 0 0" euler="0.2 0.1 0"/>
                <body name="l6" pos="0 0.1 0.15" quat="0.7 0.7 0.1 0">
                  <joint name="wrist_ball" type="ball" pos="0 0 0.01"/>
                  <geom type="sphere" size="0.03"/>
                  <body name="l7" pos="0 0 0.05">
                    <joint name="j6" axis="0.3 -0.5 0.8" pos="0.01 0.01 0.01"/>
                    <geom type="sphere" size="0.03"/>
                    <body name="l8" pos="0 0 0.08" euler="0 0.3 0.1">
                      <joint name="j7" axis="0 0 1"/>
                      <geom type="sphere" size="0.03"/>
                      <site name="tool" pos="0.02 -0.01 0.06" euler="0.4 -0.2 0.9"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="home" qpos="1 1 0.2 1 0 0 0  0.3  0.1 0.2 0.3 0.7 0.02 -0.3  0.9 0.2 -0.3 0.1  0.4 0.5"/>
  </keyframe>
</mujoco>
"""
ARM_JOINTS = ("j3", "j1", "j2", "j7", "j4", "j6", "j5")  # deliberately not in model order
ARM_SITES = ("tool", "elbow")


@pytest.fixture(scope="module")
def arm_model():
    return mujoco.MjModel.from_xml_string(ARM_XML)


@pytest.fixture(scope="module")
def arm_features(arm_model):
    return KinematicFeatures.from_model(arm_model, ARM_JOINTS, ARM_SITES, keyframe="home")


def random_configurations(n_samples, ambient_dim, seed=0):
    return np.random.default_rng(seed).uniform(-2.0, 2.0, size=(n_samples, ambient_dim))


def mujoco_reference(model, joints, sites, keyframe, Q):
    """Site poses and Jacobians from mj_kinematics / mj_jacSite, in the features' layout (N, n), (N, n, d)."""
    data = mujoco.MjData(model)
    joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in joints]
    site_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name) for name in sites]
    features, jacobians = np.zeros((len(Q), 12 * len(sites))), np.zeros((len(Q), 12 * len(sites), len(joints)))
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for n, q in enumerate(Q):
        if keyframe is None:
            mujoco.mj_resetData(model, data)
        else:
            mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe))
        data.qpos[model.jnt_qposadr[joint_ids]] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        for s, site in enumerate(site_ids):
            rotation = data.site_xmat[site].reshape(3, 3)
            features[n, 12 * s : 12 * s + 3] = data.site_xpos[site]
            features[n, 12 * s + 3 : 12 * s + 12] = rotation.ravel()
            mujoco.mj_jacSite(model, data, jacp, jacr, site)
            for k, joint in enumerate(joint_ids):
                dof = model.jnt_dofadr[joint]
                jacobians[n, 12 * s : 12 * s + 3, k] = jacp[:, dof]
                jacobians[n, 12 * s + 3 : 12 * s + 12, k] = np.cross(jacr[:, dof], rotation, axisb=0, axisc=0).ravel()
    return features, jacobians


@pytest.mark.parametrize(
    "joints, keyframe",
    [(ARM_JOINTS, "home"), (ARM_JOINTS, None), (ARM_JOINTS + ("mount_yaw",), "home"), (("j5", "j2"), 0)],
)
def test_poses_and_jacobians_equal_mujoco(arm_model, joints, keyframe):
    features = KinematicFeatures.from_model(arm_model, joints, ARM_SITES, keyframe=keyframe)
    Q = random_configurations(50, len(joints))
    reference_keyframe = "home" if keyframe == 0 else keyframe
    expected_features, expected_jacobians = mujoco_reference(arm_model, joints, ARM_SITES, reference_keyframe, Q)
    values, jacobians = features.value_and_jacobian(Q)
    assert values.shape == (50, 24) and jacobians.shape == (50, 24, len(joints))
    np.testing.assert_allclose(values, expected_features, rtol=0, atol=1e-10)
    np.testing.assert_allclose(jacobians, expected_jacobians, rtol=0, atol=1e-9)


def test_the_keyframe_moves_the_unplanned_joints(arm_model):
    at_home = KinematicFeatures.from_model(arm_model, ARM_JOINTS, ARM_SITES, keyframe="home")
    at_qpos0 = KinematicFeatures.from_model(arm_model, ARM_JOINTS, ARM_SITES)
    Q = random_configurations(5, 7)
    assert np.abs(at_home.value_and_jacobian(Q)[0] - at_qpos0.value_and_jacobian(Q)[0]).max() > 0.01


def test_the_chains_fold_fixed_steps(arm_features):
    _, arrays = arm_features.to_checkpoint()
    kinds, starts = arrays["step_kind"], arrays["site_step_start"]
    for start, stop in zip(starts[:-1], starts[1:]):
        site_kinds = kinds[start:stop]
        assert site_kinds[0] != FIXED  # the leading fixed steps are part of the base pose
        assert not ((site_kinds[:-1] == FIXED) & (site_kinds[1:] == FIXED)).any()
    assert (kinds == HINGE).sum() == 6 + 4  # tool: j1, j2, j3, j5, j6, j7; elbow: j1, j2, j3, j5
    assert (kinds == SLIDE).sum() == 2


def test_numpy_torch_and_numba_agree(arm_features):
    Q = random_configurations(50, 7, seed=1)
    values, jacobians = arm_features.value_and_jacobian(Q)
    torch_values, torch_jacobians = arm_features.torch_value_and_jacobian(torch.from_numpy(Q))
    assert torch_values.dtype == torch.float64
    np.testing.assert_allclose(torch_values.numpy(), values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(torch_jacobians.numpy(), jacobians, rtol=0, atol=1e-12)
    f_out, J_out = np.empty(24), np.full((24, 7), np.nan)
    for q, value, jacobian in zip(Q, values, jacobians):
        evaluate_point(q, f_out, J_out, *arm_features.chain_arrays().values())
        np.testing.assert_allclose(f_out, value, rtol=0, atol=1e-12)
        np.testing.assert_allclose(J_out, jacobian, rtol=0, atol=1e-12)


def test_torch_autograd_equals_the_jacobian(arm_features):
    Q = torch.from_numpy(random_configurations(8, 7, seed=2)).requires_grad_(True)
    values, jacobians = arm_features.torch_value_and_jacobian(Q)
    for i in range(values.shape[1]):
        (gradient,) = torch.autograd.grad(values[:, i].sum(), Q, retain_graph=True)
        torch.testing.assert_close(gradient, jacobians[:, i, :].detach(), rtol=0, atol=1e-12)


def test_torch_jacobian_is_differentiable(arm_features):
    Q = torch.from_numpy(random_configurations(2, 7, seed=3)).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda Q: arm_features.torch_value_and_jacobian(Q)[1], (Q,), fast_mode=True)


def test_torch_float32(arm_features):
    Q = random_configurations(10, 7, seed=4)
    values, jacobians = arm_features.torch_value_and_jacobian(torch.from_numpy(Q).float())
    assert values.dtype == jacobians.dtype == torch.float32
    expected_values, expected_jacobians = arm_features.value_and_jacobian(Q)
    np.testing.assert_allclose(values.numpy(), expected_values, atol=1e-5)
    np.testing.assert_allclose(jacobians.numpy(), expected_jacobians, atol=1e-5)


def test_checkpoint_round_trip_needs_no_model(arm_features):
    meta, arrays = arm_features.to_checkpoint()
    loaded = KinematicFeatures.from_checkpoint(json.loads(json.dumps(meta)), arrays)
    assert loaded.joint_names == ARM_JOINTS and loaded.site_names == ARM_SITES and loaded.keyframe == "home"
    Q = random_configurations(20, 7, seed=5)
    for original, restored in zip(arm_features.value_and_jacobian(Q), loaded.value_and_jacobian(Q)):
        np.testing.assert_array_equal(original, restored)
    buffers = [(np.empty(24), np.empty((24, 7))) for _ in range(2)]
    for features, (f_out, J_out) in zip((arm_features, loaded), buffers):
        evaluate_point(Q[0], f_out, J_out, *features.chain_arrays().values())
    np.testing.assert_array_equal(buffers[0][0], buffers[1][0])
    np.testing.assert_array_equal(buffers[0][1], buffers[1][1])


def _corrupt(arrays, name, change):
    arrays = {key: value.copy() for key, value in arrays.items()}
    if change is None:
        del arrays[name]
    else:
        arrays[name] = change(arrays[name])
    return arrays


@pytest.mark.parametrize(
    "name, change, match",
    [
        ("step_axis", None, r"\['step_axis'\] are missing"),
        ("step_offset", lambda a: a[:-1], "'step_offset' must be real and finite with shape"),
        ("base_position", lambda a: a * np.nan, "'base_position' must be real and finite"),
        ("step_joint", lambda a: a + 0.5, "'step_joint' must hold integers"),
        ("step_kind", lambda a: a + 7, "'step_kind' must be 0, 1 or 2"),
        ("step_joint", lambda a: a + 7, r"'step_joint' is outside \[0, 7\)"),
        ("step_axis", lambda a: 2 * a, "'step_axis' of a hinge or slide is not a unit vector"),
        ("base_rotation", lambda a: 1.1 * a, "'base_rotation' holds a non-rotation"),
        ("step_rotation", lambda a: -a, "'step_rotation' holds a non-rotation"),
        ("site_step_start", lambda a: a[::-1], "'site_step_start' must rise from 0 to the number of steps"),
        ("step_kind", lambda a: np.zeros_like(a), "site 0 has no hinge or slide step"),
    ],
)
def test_corrupt_checkpoint_arrays_are_refused(arm_features, name, change, match):
    meta, arrays = arm_features.to_checkpoint()
    with pytest.raises(InvalidData, match=match):
        KinematicFeatures.from_checkpoint(meta, _corrupt(arrays, name, change))


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("kind", "model", "its kind is not 'kinematic_features'"),
        ("version", 2, "version 2, expected 1"),
        ("joint_names", "j1", "'joint_names' must be a non-empty list of strings"),
        ("joint_names", ["j1"] * 7, "'joint_names' names an entry twice"),
        ("site_names", ["tool"], r"'site_step_start' must be real and finite with shape \(2,\); got shape \(3,\)"),
        ("keyframe", 1.5, "'keyframe' must be an int, a string or None"),
    ],
)
def test_corrupt_checkpoint_meta_is_refused(arm_features, key, value, match):
    meta, arrays = arm_features.to_checkpoint()
    with pytest.raises(ValueError, match=match):
        KinematicFeatures.from_checkpoint({**meta, key: value}, arrays)


@pytest.mark.parametrize(
    "joints, sites, keyframe, error, match",
    [
        (("j1", "nope"), ARM_SITES, None, UnknownName, "Unknown joint 'nope'. Available: .*fixed_hinge, j1, j2"),
        (ARM_JOINTS, ("tool", "hand"), None, UnknownName, "Unknown site 'hand'. Available: elbow, mount_site"),
        (("j1", "j2", "j1"), ARM_SITES, None, InvalidOption, "Joint 'j1' is given twice"),
        (ARM_JOINTS, (), None, InvalidOption, "No sites given"),
        ((), ARM_SITES, None, InvalidOption, "No joints given"),
        (
            ("j1", "wrist_ball"),
            ARM_SITES,
            None,
            InvalidOption,
            "'wrist_ball' is a mjJNT_BALL joint; only hinge and slide joints can be planned",
        ),
        (("j1", "object_free"), ARM_SITES, None, InvalidOption, "'object_free' is a mjJNT_FREE joint"),
        (ARM_JOINTS, ("tool", "object_site"), None, InvalidOption, "'object_site' does not depend on any planned"),
        (ARM_JOINTS, ("mount_site",), None, InvalidOption, "'mount_site' does not depend on any planned"),
        (("j6", "j7"), ("tool", "elbow"), None, InvalidOption, "'elbow' does not depend on any planned"),
        (ARM_JOINTS, ARM_SITES, "away", UnknownName, r"Unknown keyframe 'away'. Available: 0 \(home\)"),
        (ARM_JOINTS, ARM_SITES, 3, UnknownName, r"Unknown keyframe '3'. Available: 0 \(home\)"),
    ],
)
def test_bad_names_are_refused(arm_model, joints, sites, keyframe, error, match):
    with pytest.raises(error, match=match):
        KinematicFeatures.from_model(arm_model, joints, sites, keyframe=keyframe)


def test_keyframe_of_a_model_without_keyframes_is_refused():
    model = load_model("arm6")
    with pytest.raises(InvalidOption, match="has no keyframes"):
        KinematicFeatures.from_model(model, ["j1"], ["ee"], keyframe=0)


@pytest.mark.parametrize(
    "Q, error, match",
    [
        (np.zeros(7), InvalidData, r"expected \(N, 7\)"),
        (np.zeros((3, 6)), DimensionMismatch, "d=6 columns, but the model or problem has d=7"),
        (np.full((2, 7), np.nan), InvalidData, "NaN or inf in 2 row"),
    ],
)
def test_bad_configurations_are_refused(arm_features, Q, error, match):
    with pytest.raises(error, match=match):
        arm_features.value_and_jacobian(Q)
    with pytest.raises(error, match=match):
        arm_features.torch_value_and_jacobian(torch.from_numpy(Q))


def test_torch_needs_a_floating_tensor(arm_features):
    with pytest.raises(InvalidData, match="floating-point torch.Tensor"):
        arm_features.torch_value_and_jacobian(torch.zeros((2, 7), dtype=torch.int64))
    with pytest.raises(InvalidData, match="floating-point torch.Tensor"):
        arm_features.torch_value_and_jacobian(np.zeros((2, 7)))


def test_compiled_kernel_checks_buffer_shapes(arm_features):
    chain = arm_features.chain_arrays().values()
    with pytest.raises(ValueError, match="shapes"):
        evaluate_point(np.zeros(7), np.empty(12), np.empty((24, 7)), *chain)
    with pytest.raises(ValueError, match="shapes"):
        evaluate_point(np.zeros(6), np.empty(24), np.empty((24, 7)), *chain)


def test_from_mjcf_reads_the_file_and_records_its_path(tmp_path, arm_features):
    path = tmp_path / "arm.xml"
    path.write_text(ARM_XML)
    features = KinematicFeatures.from_mjcf(path, ARM_JOINTS, ARM_SITES, keyframe="home")
    assert features.to_checkpoint()[0]["mjcf"] == str(path)
    assert arm_features.to_checkpoint()[0]["mjcf"] is None
    Q = random_configurations(5, 7)
    np.testing.assert_array_equal(features.value_and_jacobian(Q)[0], arm_features.value_and_jacobian(Q)[0])


def test_from_mjcf_errors(tmp_path):
    with pytest.raises(InvalidOption, match="'.*missing.xml' does not exist"):
        KinematicFeatures.from_mjcf(tmp_path / "missing.xml", ["j1"], ["tool"])
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><body><joint type='bogus'/></body></worldbody></mujoco>")
    with pytest.raises(InvalidData, match="MuJoCo cannot compile .*invalid keyword: 'bogus'") as raised:
        KinematicFeatures.from_mjcf(path, ["j1"], ["tool"])
    assert "\n" not in str(raised.value)


def test_project_robot_arm6():
    model = load_model("arm6")
    joints = ("j1", "j2", "j3", "j4", "j5", "j6")
    features = KinematicFeatures.from_model(model, joints, ["ee"])
    assert features.ambient_dim == 6 and features.n_features == 12
    Q = random_configurations(50, 6, seed=6)
    expected_values, expected_jacobians = mujoco_reference(model, joints, ["ee"], None, Q)
    values, jacobians = features.value_and_jacobian(Q)
    np.testing.assert_allclose(values, expected_values, rtol=0, atol=1e-10)
    np.testing.assert_allclose(jacobians, expected_jacobians, rtol=0, atol=1e-9)
