"""The stroke recorder of examples/own_robot: real MuJoCo, real mink, scored by the example's ground truth."""

import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "own_robot"
sys.path.insert(0, str(EXAMPLE))
scene = pytest.importorskip("scene")
pytest.importorskip("mink")
mujoco = pytest.importorskip("mujoco")
ground_truth = pytest.importorskip("ground_truth")
record_strokes = pytest.importorskip("record_strokes")

HAND_POSITION_NOISE, HAND_ANGLE_NOISE, JOINT_NOISE = 0.003, 0.005, 1e-3


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return mujoco.MjModel.from_xml_path(str(scene.write_scene(tmp_path_factory.mktemp("scene"))))


def _options(**changes) -> "record_strokes.StrokeOptions":
    settings = dict(n_strokes=2, points_per_stroke=80, seed=3, outlier_share=0.1, progress=False)
    settings |= dict(
        hand_position_noise=HAND_POSITION_NOISE, hand_angle_noise=HAND_ANGLE_NOISE, joint_noise=JOINT_NOISE
    )
    return record_strokes.StrokeOptions(**(settings | changes))


@pytest.fixture(scope="module")
def recorded(model):
    return record_strokes.record_strokes(model, _options())


def test_strokes_have_one_row_per_tick_and_a_column_per_joint(recorded):
    strokes, statistics = recorded
    assert len(strokes) == 2 and len(statistics.transition) == 2
    for stroke, transition in zip(strokes, statistics.transition, strict=True):
        assert stroke.shape == (80, len(scene.ARM_JOINTS)) and stroke.dtype == np.float64
        assert transition.shape == (80,) and transition.dtype == bool


def test_the_same_seed_gives_the_same_strokes_and_another_seed_others(model, recorded):
    strokes, _ = recorded
    again, _ = record_strokes.record_strokes(model, _options())
    other, _ = record_strokes.record_strokes(model, _options(seed=4))
    assert all(np.array_equal(a, b) for a, b in zip(strokes, again, strict=True))
    assert not np.allclose(strokes[0], other[0])


def test_points_on_the_height_are_as_close_to_the_truth_as_the_hand(model, recorded):
    strokes, statistics = recorded
    summary = record_strokes.error_summary(model, strokes, statistics.transition)
    on_height, transition = summary["on height"], summary["transition"]
    # The hand's error is Gaussian-like with these standard deviations; the encoder's 1e-3 rad on
    # 7 joints adds about 1 mm and 3e-3 rad.
    assert on_height["median_position"] < 2 * HAND_POSITION_NOISE
    assert on_height["max_position"] < 5 * HAND_POSITION_NOISE
    assert on_height["median_angle"] < 2 * HAND_ANGLE_NOISE
    assert on_height["max_angle"] < 5 * HAND_ANGLE_NOISE
    # The transitions lower the tool from 8 cm above, tilted by up to 0.3 rad: well off the constraint.
    assert transition["median_position"] > 5 * HAND_POSITION_NOISE
    assert transition["median_angle"] > 5 * HAND_ANGLE_NOISE


def test_the_transition_share_is_the_one_asked_for(recorded):
    _, statistics = recorded
    mask = np.concatenate(statistics.transition)
    assert mask.mean() == pytest.approx(0.1)
    for transition in statistics.transition:  # lowered at the start, lifted at the end
        assert transition[:4].all() and transition[-4:].all() and not transition[4:-4].any()


def test_no_recorded_point_touches_anything(model, recorded):
    strokes, _ = recorded
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(scene.HOME_KEY).id)
    robot = scene.robot_geoms(model)
    arm = [model.joint(name).qposadr[0] for name in scene.ARM_JOINTS]
    for q in np.concatenate(strokes):
        data.qpos[arm] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        assert scene.count_robot_contacts(data, robot) == 0


def test_the_strokes_are_saved_one_array_each(recorded, tmp_path):
    strokes, _ = recorded
    record_strokes.save_strokes(tmp_path / "strokes.npz", strokes)
    with np.load(tmp_path / "strokes.npz") as saved:
        assert sorted(saved.files) == ["stroke_00", "stroke_01"]
        assert np.array_equal(saved["stroke_01"], strokes[1])


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"n_strokes": 0}, "n_strokes must be > 0"),
        ({"points_per_stroke": 5}, "points_per_stroke must be >= 10"),
        ({"joint_noise": -1e-3}, "joint_noise must be >= 0"),
        ({"hand_angle_noise": float("nan")}, "hand_angle_noise must be >= 0"),
        ({"outlier_share": 0.6}, r"outlier_share must be in \[0, 0.5\]"),
        ({"radius_range": (0.6, 0.3)}, "radius_range must be"),
    ],
)
def test_bad_options_are_refused(change, message):
    with pytest.raises(ValueError, match=message):
        _options(**change)


def test_the_true_errors_are_zero_on_the_projection_and_measure_the_offset(model):
    kinematics = ground_truth.ArmKinematics(model)
    start = np.array([list(scene.HOME_ARM)])
    projected, converged = ground_truth.project_onto_truth(kinematics, start)
    position, angle = ground_truth.true_errors(model, projected)
    assert converged.all() and position[0] < 1e-8 and angle[0] < 1e-8
    position, angle = ground_truth.true_errors(model, start)  # home: pointing down, 12.5 mm below the height
    assert position[0] == pytest.approx(ground_truth.HEIGHT - 0.48747, abs=1e-5) and angle[0] < 1e-6
