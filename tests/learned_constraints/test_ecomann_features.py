"""ECoMaNN on kinematic features: the network sees site poses; h, J, the compiled constraint and checkpoints agree."""

import subprocess
import sys

import numpy as np
import pytest

import learned_constraints as lc
from learned_constraints import DimensionMismatch
from learned_constraints.ecomann.estimator import FEATURE_LEVELS
from learned_constraints.kinematic_features import KinematicFeatures
from learned_constraints_cli.cli import main
from problems.datasets import generate_dataset
from problems.robots import load_model, scene_path


@pytest.fixture(scope="module")
def plane_data():
    q, _ = generate_dataset("plane", 400, seed=0, progress=False)
    return q


@pytest.fixture(scope="module")
def features():
    return KinematicFeatures.from_model(load_model("arm3"), ["j1", "j2", "j3"], ["ee"])


@pytest.fixture(scope="module")
def model(plane_data, features):
    # The network path (with hidden_sizes=None the plane, affine in the site pose, gets an affine h).
    return lc.ECoMaNN(
        hidden_sizes=(36, 24, 18, 10),
        refinement_iterations=0,
        codim=1,
        epochs=3,
        mining_rounds=1,
        progress=False,
        seed=0,
        features=features,
    ).fit(plane_data)


def test_the_network_reads_the_site_pose(model, features):
    assert model.features_ is features
    assert model.network_.layers[0].in_features == features.n_features == 12
    assert model.ambient_dim == 3 and model.codim == 1


def test_with_features_the_copies_keep_to_the_feature_levels(model):
    assert model.n_levels_ == FEATURE_LEVELS
    assert model.output_scale_ == pytest.approx(model.epsilon_ * FEATURE_LEVELS)


def test_with_features_there_is_no_far_field_and_no_mining(model):
    # The fixture asks for a mining round; with features far from the data is not off the constraint.
    assert model.mined_points_ == []
    assert all(record["validation_far_field"] == 0 for record in model.history_)
    assert all(record["validation_far_landing"] == 0 for record in model.history_)
    assert all(record["validation_norm_level"] > 0 for record in model.history_)


def test_the_jacobian_is_the_derivative_of_h(model, plane_data):
    Q = plane_data[:20]
    step = 1e-6
    numeric = np.stack(
        [(model.h(Q + step * e) - model.h(Q - step * e)) / (2 * step) for e in np.eye(3)],
        axis=-1,
    )
    np.testing.assert_allclose(model.jacobian(Q), numeric, atol=1e-6)


def test_the_compiled_constraint_equals_the_model(model, plane_data):
    constraint = lc.LearnedConstraint(model)
    assert constraint.evaluation == "compiled"
    H, J = model.value_and_jacobian(plane_data[:30])
    value, jacobian = np.zeros(1), np.zeros((1, 3))
    for q, h, j in zip(plane_data[:30], H, J):
        constraint.function(q, value)
        constraint.jacobian(q, jacobian)
        np.testing.assert_allclose(value, h, atol=1e-12)
        np.testing.assert_allclose(jacobian, j, atol=1e-10)
    x = plane_data[0] + np.array([0.05, -0.04, 0.03])
    assert constraint.project(x)
    assert np.linalg.norm(model.h(x[None])) < 1e-4


def test_a_checkpoint_keeps_the_features(model, plane_data, tmp_path):
    model.save(tmp_path / "m.npz")
    loaded = lc.load(tmp_path / "m.npz")
    assert loaded.features_.site_names == ("ee",) and loaded.features_.joint_names == ("j1", "j2", "j3")
    np.testing.assert_array_equal(loaded.h(plane_data), model.h(plane_data))


def test_the_same_seed_gives_the_same_model(model, plane_data, features):
    again = lc.ECoMaNN(**model.get_params()).fit(plane_data)
    np.testing.assert_array_equal(again.h(plane_data), model.h(plane_data))


def test_features_of_other_joints_are_refused(features, plane_data):
    with pytest.raises(DimensionMismatch, match="The features take d=3 joints"):
        lc.ECoMaNN(refinement_iterations=0, epochs=1, progress=False, features=features).fit(
            np.hstack([plane_data, plane_data[:, :1]])
        )


def test_train_with_a_robot_from_the_command_line(plane_data, tmp_path, capsys):
    data, out = tmp_path / "q.npy", tmp_path / "m.npz"
    np.save(data, plane_data)
    command = [sys.executable, "-m", "learned_constraints", "train", "ecomann", "--data", str(data), "--out", str(out)]
    robot = [
        "--robot",
        str(scene_path("arm3")),
        "--joints",
        "j1,j2,j3",
        "--sites",
        "ee",
        "--epochs",
        "1",
        "--refinement-iterations",
        "0",
        "--quiet",
    ]
    robot += ["--mining-rounds", "0"]
    completed = subprocess.run(command + robot, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr
    assert lc.load(out).features_.site_names == ("ee",)
    arguments = command[3:]  # the refusals in this process: the same main() as the console script
    assert main(arguments + robot[:4] + ["--sites", "nose"]) == 2
    assert "Unknown site 'nose'. Available: ee" in capsys.readouterr().err
    assert main(arguments + ["--sites", "ee"]) == 2
    assert "give --robot too" in capsys.readouterr().err


def test_the_constraint_knows_where_its_data_are(model, plane_data):
    constraint = lc.LearnedConstraint(model)
    assert constraint.near_data(plane_data[:50]).all()
    far = plane_data[0] + np.array([0.0, 3.0, -3.0])  # far outside the demonstrated joint box
    assert not constraint.near_data(far[None]).any()
