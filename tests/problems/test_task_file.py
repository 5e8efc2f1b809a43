"""Task files: a user's MJCF, a free stage then a learned one, through the Python API and the CLI."""

import json
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import learned_constraints as lc
from learned_constraints import DimensionMismatch, InvalidData, InvalidOption, UnknownName
from planners import SequentialManifoldPlanner, SMPOptions, plan
from problems import load_task

ELBOW = 0.6  # the learned stage keeps the elbow at this angle (a plane in joint space)

SCENE = """
<mujoco model="task-test">
  <compiler angle="radian"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="shelf" pos="0.55 0.35 0.15"><geom name="shelf" type="box" size="0.08 0.08 0.15"/></body>
    <body name="box" pos="0.55 0.35 0.3195">
      <freejoint/><geom name="box" type="box" size="0.03 0.03 0.02"/>
    </body>
    <body name="pillar" pos="-0.5 0 0.5"><geom name="pillar" type="box" size="0.05 0.05 0.5"/></body>
    <body name="base" pos="0 0 0.07">
      <joint name="yaw" axis="0 0 1" range="-2.5 2.5"/>
      <geom name="base" type="cylinder" size="0.05 0.05"/>
      <body name="upper" pos="0 0 0.05">
        <joint name="shoulder" axis="0 1 0" range="-1.2 1.2"/>
        <geom name="upper" type="capsule" fromto="0 0 0 0 0 0.4" size="0.03"/>
        <body name="fore" pos="0 0 0.4">
          <joint name="elbow" axis="0 1 0" range="-2.0 2.0"/>
          <geom name="fore" type="capsule" fromto="0 0 0 0.3 0 0" size="0.025"/>
          <site name="tip" pos="0.3 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe><key name="home" qpos="0.55 0.35 0.3195 1 0 0 0 0 0 0"/></keyframe>
</mujoco>
"""
START = [0.0, 0.0, 0.0]
GOAL = [1.2, 0.3, ELBOW]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A scene and a model of the elbow-at-0.6 constraint learned from 800 demonstrations."""
    folder = tmp_path_factory.mktemp("task")
    (folder / "scene.xml").write_text(SCENE)
    rng = np.random.default_rng(0)
    demonstrations = np.column_stack([rng.uniform(-2.5, 2.5, 800), rng.uniform(-1.2, 1.2, 800), np.full(800, ELBOW)])
    model = lc.ECoMaNN(refinement_iterations=0, codim=1, epochs=4, mining_rounds=0, progress=False, seed=0).fit(
        demonstrations
    )
    model.save(folder / "elbow.npz")
    lc.ECoMaNN(refinement_iterations=0, codim=1, epochs=1, mining_rounds=0, progress=False).fit(
        demonstrations[:, :2]
    ).save(folder / "d2.npz")
    return folder


def write_task(folder: Path, text: str | None = None, **replace) -> Path:
    table = {
        "start": str(START),
        "goal": str(GOAL),
        "mjcf": '"scene.xml"',
        "joints": '["yaw", "shoulder", "elbow"]',
        "constraint": '"elbow.npz"',
    } | replace
    text = text or (
        f"start = {table['start']}\ngoal = {table['goal']}\n\n"
        f'[robot]\nmjcf = {table["mjcf"]}\njoints = {table["joints"]}\nkeyframe = "home"\n\n'
        '[[stage]]\nname = "reach"\nconstraint = "none"\n\n'
        f'[[stage]]\nname = "hold the elbow"\nconstraint = {table["constraint"]}\n'
    )
    path = folder / "task.toml"
    path.write_text(text)
    return path


def test_a_free_stage_then_a_learned_one(folder):
    problem = load_task(write_task(folder))
    assert problem.stage_names == ("reach", "hold the elbow")
    assert problem.stage_constraints()[0] is None
    result = plan(problem, SMPOptions(seed=1, project_endpoints=True))
    assert result.solved
    np.testing.assert_allclose(result.path[0], START)
    np.testing.assert_allclose(result.path[-1], GOAL)
    assert np.isnan(result.max_violation)  # no ground truth
    held = result.path[result.stage_index == 1]
    assert len(held) >= 2
    # The learned stage keeps its constraint: the demonstrations hold the elbow joint at 0.6, so the
    # learned h is affine in q (ECoMaNN's first try), as exact as the planner's tolerance.
    assert load_task(write_task(folder)).stage_constraints()[1].model.codim == 1
    assert result.max_model_violation < 1e-4
    assert np.abs(held[:, 2] - ELBOW).max() < 1e-4
    # The free stage moves the elbow off zero to reach the plane; every step is short.
    assert np.linalg.norm(np.diff(result.path, axis=0), axis=1).max() <= 0.1
    checker = problem.validity[1]()
    assert checker.are_valid(result.path).all()


def test_the_cli_plans_a_task_file_and_draws_it(folder):
    task, png = write_task(folder), folder / "plan.png"
    completed = subprocess.run(
        [sys.executable, "-m", "learned_constraints", "plan", str(task), "--json", "--seed", "1"]
        + ["--project-endpoints", "--plot", str(png)],
        capture_output=True,
        text=True,
    )
    assert completed.returncode == 0, completed.stderr
    result = json.loads(completed.stdout)
    assert result["solved"] and result["max_violation"] is None
    assert 0 <= result["max_model_violation"] < 1e-3
    assert [stage["name"] for stage in result["stages"]] == ["reach", "hold the elbow"]
    model_file = str(folder / "elbow.npz")
    assert result["constraint"] == ["none", model_file]
    assert [stage["constraint"] for stage in result["stages"]] == ["none", model_file]
    assert result["warnings"] == [] and "warning" not in completed.stderr
    assert png.stat().st_size > 10_000


_PLAN_WITHOUT_TORCH = """
import sys
from planners import SequentialManifoldPlanner, SMPOptions, plan
from problems import load_task

result = plan(load_task(sys.argv[1]), SMPOptions(seed=1, project_endpoints=True))
# the kernels come from the kernel cache's extension modules: numba is needed only to build them
print(result.solved, "torch" in sys.modules, "sklearn" in sys.modules, "numba" in sys.modules)
"""


def test_a_task_file_plans_without_torch_sklearn_or_numba(folder):
    task = write_task(folder)
    load_task(task)  # its kernels into the kernel cache, if this machine has not built them yet
    done = subprocess.run([sys.executable, "-c", _PLAN_WITHOUT_TORCH, str(task)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1].split() == ["True", "False", "False", "False"]


def test_a_goal_far_from_the_demonstrations_is_reported(folder):
    """The demonstrations cover the elbow plane at 0.6 (yaw, shoulder over their ranges): a goal with
    the elbow at 1.6 is 1.0 from all of them, far beyond the widest gap inside them."""
    problem = load_task(write_task(folder))
    inside = SequentialManifoldPlanner(problem, SMPOptions(project_endpoints=True))
    assert inside.warnings == []
    far_goal = problem.with_endpoints(goal=[1.2, 0.3, 1.6])
    outside = SequentialManifoldPlanner(far_goal, SMPOptions(project_endpoints=True))
    assert len(outside.warnings) == 1
    assert re.match(
        r"The goal lies 1(\.0+)? from the nearest demonstration of stage 'hold the elbow' \(joint space\), beyond "
        r"the widest gap inside the demonstrations \(0\.\d+\)",
        outside.warnings[0],
    ), outside.warnings[0]


def test_a_stage_with_its_own_goal(folder):
    text = (
        f"start = {START}\ngoal = {GOAL}\n[robot]\nmjcf = \"scene.xml\"\njoints = ['yaw', 'shoulder', 'elbow']\n"
        "[[stage]]\nconstraint = 'none'\ngoal = [0.6, 0.2, 0.9]\n[[stage]]\nconstraint = 'none'\n"
    )
    result = plan(load_task(write_task(folder, text)), SMPOptions(seed=0))
    assert result.solved
    np.testing.assert_allclose(result.path[result.stage_index == 0][-1], [0.6, 0.2, 0.9])
    assert result.max_model_violation == 0.0  # no stage has a constraint


@pytest.mark.parametrize(
    ("replace", "error", "message"),
    [
        (dict(joints='["yaw", "shoulder", "wrist"]'), UnknownName, "Unknown joint 'wrist'. Available: elbow,"),
        (dict(start="[0.0, 0.0]"), DimensionMismatch, "start in task file"),
        (dict(start="[0.0, 0.0, 2.5]"), InvalidOption, "'elbow' = 2.5 is outside its range"),
        (dict(goal='"up"'), InvalidOption, "The goal in task file"),
        (dict(start="[0.567, 1.2, -0.3]"), InvalidOption, "body 'fore' (geom 'fore') touches body 'shelf'"),
        (dict(constraint='"d2.npz"'), DimensionMismatch, "trained with d=2, but the robot has 3"),
        (dict(constraint='"missing.npz"'), InvalidOption, "which does not exist"),
        (dict(mjcf='"nowhere.xml"'), InvalidOption, "which does not exist"),
    ],
)
def test_bad_task_files_say_what_is_wrong(folder, replace, error, message):
    with pytest.raises(error, match=None) as raised:
        load_task(write_task(folder, **replace))
    assert message in str(raised.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("start = [0, 0, 0]\ngoal = [0, 0, 0]\n[robot]\nmjcf = 'scene.xml'\njoints = ['yaw']\n", "lacks 'stage'"),
        ("strat = [0]\n", "Unknown key 'strat'"),
        ("start = [0, 0, 0]\n[[stage]\n", "not valid TOML"),
        (
            "start = [0,0,0]\ngoal = [0,0,0]\nstage = []\n[robot]\nmjcf = 'scene.xml'\n"
            "joints = ['yaw','shoulder','elbow']",
            "has no stages",
        ),
        (
            "start = [0,0,0]\ngoal = [0,0,0]\n[robot]\nmjcf = 'scene.xml'\njoints = ['yaw','shoulder','elbow']\n"
            "[[stage]]\nconstraint = 'none'\nattach = { body = 'shelf', to = 'fore' }\n",
            "freejoint",
        ),
    ],
)
def test_malformed_task_files(folder, text, message):
    with pytest.raises((InvalidOption, InvalidData)) as raised:
        load_task(write_task(folder, text))
    assert message in str(raised.value)


def test_the_cli_refuses_a_bad_task_in_one_line_and_writes_nothing(folder):
    (folder / "broken.xml").write_text("<mujoco><worldbody><geom type='sphere'/></worldbody>")
    task, png = write_task(folder, mjcf='"broken.xml"'), folder / "never.png"
    completed = subprocess.run(
        [sys.executable, "-m", "learned_constraints", "plan", str(task), "--plot", str(png)],
        capture_output=True,
        text=True,
    )
    assert completed.returncode == 2
    assert len(completed.stderr.strip().splitlines()) == 1 and "MuJoCo" in completed.stderr
    assert not png.exists()


def test_the_scene_rests_its_box_on_the_shelf(folder):
    """The premise of the collision rule: the resting box touches its shelf in MuJoCo's own contacts."""
    model = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    pairs = {tuple(sorted(model.geom(int(g)).name for g in contact.geom)) for contact in data.contact}
    assert ("box", "shelf") in pairs
    assert load_task(write_task(folder)).validity[0]().is_valid(np.array(START))
