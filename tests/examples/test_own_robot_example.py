"""The "plan with your own robot" example, end to end as the README runs it (small N, one seed).

A real robot no one here wrote (the Franka Panda of gymnasium-robotics: meshes, includes), a
cluttered scene with a cup resting on a shelf, demonstrations as a plain .npy, training and
planning through the CLI only. The ground truth (gripper pointing down at a fixed height,
examples/own_robot/ground_truth.py) is known to this test alone.
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "own_robot"
sys.path.insert(0, str(EXAMPLE))
scene = pytest.importorskip("scene")
ground_truth = pytest.importorskip("ground_truth")


def run(*command: str, cwd: Path) -> subprocess.CompletedProcess:
    completed = subprocess.run([sys.executable, *command], cwd=cwd, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr[-2000:]
    return completed


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    folder = tmp_path_factory.mktemp("own_robot")
    shutil.copy(EXAMPLE / "task.toml", folder)
    run(str(EXAMPLE / "scene.py"), "--out-dir", str(folder), cwd=folder)
    record = [str(EXAMPLE / "record_demonstrations.py"), "-n", "2000", "--scene", "scene.xml", "--out", "demos.npy"]
    run(*record, cwd=folder)
    joints = ",".join(scene.ARM_JOINTS)
    cli = ["-m", "learned_constraints"]
    run(*cli, "train", "ecomann", "--data", "demos.npy", "--out", "pointing_down.npz", "--codim", "3", "--quiet",
        "--robot", "scene.xml", "--joints", joints, "--sites", scene.GRIP_SITE, "--keyframe", "home",
        "--epochs", "3", "--mining-rounds", "1", "--refinement-iterations", "3", cwd=folder)  # fmt: skip
    # RRTConnect keeps the test short; the README's default RRT* is measured by benchmarks/own_robot.py.
    plan = run(*cli, "plan", "task.toml", "--project-endpoints", "--planner", "rrtconnect", "--json", "--plot",
               "plan.png", cwd=folder)  # fmt: skip
    return folder, json.loads(plan.stdout)


def test_the_task_is_planned_reach_then_pointing_down_at_the_height(planned):
    folder, result = planned
    assert result["solved"]
    assert [stage["name"] for stage in result["stages"]] == ["reach", "carry pointing down"]
    assert result["max_violation"] is None  # the task file has no ground truth
    assert result["max_model_violation"] < 1e-4  # the path keeps the learned constraint
    path, stage_index = np.array(result["path"]), np.array(result["stage_index"])
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).max() <= 0.1
    model = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    position_error, angle_error = ground_truth.true_errors(model, path)
    assert angle_error[0] > 0.5 and position_error[0] > 0.1  # it starts tilted, 14 cm above the height
    assert angle_error[-1] < 1e-6 and position_error[-1] < 1e-6  # and ends on the true constraint
    for error in (position_error, angle_error):
        assert np.median(error[stage_index == 1]) < np.median(error[stage_index == 0])
    # The constraint is affine in the gripper's pose, and ECoMaNN learns it so: within a fraction of a
    # millimetre and of a degree of the truth (benchmarks/demonstration_regimes.py measures it).
    carry = np.flatnonzero(stage_index == 1)
    if len(carry) > 2:
        carry = carry[1:-1]  # without the transition point and the projected goal's step
    assert position_error[carry].max() < 1e-3
    assert angle_error[carry].max() < 5e-3
    assert (folder / "plan.png").stat().st_size > 20_000


def test_every_point_is_free_by_mujocos_own_contacts(planned):
    folder, result = planned
    model = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    data = mujoco.MjData(model)
    robot = scene.robot_geoms(model)
    qpos = scene.home_qpos()
    arm = [model.joint(name).qposadr[0] for name in scene.ARM_JOINTS]
    for q in result["path"]:
        data.qpos[:] = qpos
        data.qpos[arm] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        assert scene.count_robot_contacts(data, robot) == 0
