"""Models read for planning: the same numbers as the estimators, and planning without torch or scikit-learn."""

import subprocess
import sys

import numpy as np
import pytest

import learned_constraints as lc
from learned_constraints import CheckpointError
from learned_constraints.constraint.planning_model import (
    VAE_DEFAULT_FOOT_STEPS,
    VAE_EVALUATOR_CONSTANTS,
    PlanningECoMaNN,
    PlanningVAE,
)
from learned_constraints.kinematic_features import KinematicFeatures
from learned_constraints.vae import estimator as vae
from problems.datasets import generate_dataset
from problems.robots import load_model


def sphere_points(n, seed=0):
    points = np.random.default_rng(seed).standard_normal((n, 3))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """Small models saved: ECoMaNN on q, without hidden layers (an affine h), on site poses, and a VAE; each
    with the fitted estimator
    (the same numbers as ``lc.load`` of its file: tests/learned_constraints/test_checkpoints.py)."""
    folder = tmp_path_factory.mktemp("planning_models")
    quick = dict(refinement_iterations=0, codim=1, mining_rounds=0, progress=False, seed=0)
    plane, _ = generate_dataset("plane", 300, seed=0, progress=False)
    features = KinematicFeatures.from_model(load_model("arm3"), ["j1", "j2", "j3"], ["ee"])
    rng = np.random.default_rng(3)
    tilted_plane = np.column_stack([rng.uniform(-1, 1, 300), rng.uniform(-1, 1, 300), np.zeros(300)])
    tilted_plane[:, 2] = 0.3 * tilted_plane[:, 0] - 0.2 * tilted_plane[:, 1] + 0.5
    models = {
        "ecomann": (lc.ECoMaNN(epochs=2, **quick).fit(sphere_points(300)), sphere_points(40, seed=1)),
        "ecomann affine": (lc.ECoMaNN(hidden_sizes=(), **quick).fit(tilted_plane), tilted_plane[:40]),
        "ecomann features": (
            lc.ECoMaNN(epochs=2, hidden_sizes=(16, 16), features=features, **quick).fit(plane),
            plane[:40],
        ),
        "vae": (
            lc.VAE(latent_dim=2, hidden_sizes=(16, 16), epochs=10, batch_size=32, seed=0, progress=False).fit(
                sphere_points(300)
            ),
            sphere_points(40, seed=1),
        ),
    }
    out = {}
    for name, (model, points) in models.items():
        path = folder / f"{name.replace(' ', '_')}.npz"
        model.save(path)
        noisy = points + 0.05 * np.random.default_rng(2).standard_normal(points.shape)
        out[name] = (model, lc.load_for_planning(path), noisy, path)
    return out


@pytest.mark.parametrize("name", ["ecomann", "ecomann affine", "ecomann features", "vae"])
def test_the_planning_model_gives_the_estimators_numbers(saved, name):
    """To 1e-12 for ECoMaNN (its projections on site poses to 1e-10: torch's and numpy's forward
    kinematics round differently, by about 1e-16, and the Newton iterations carry that further); the
    VAE's planning model runs the VAE's own compiled evaluator (the same numbers bit for bit: the next
    test), which agrees with its torch path to 1e-9."""
    estimator, light, X, path = saved[name]
    tolerance = 1e-9 if name == "vae" else 1e-12
    projection_tolerance = {"vae": 1e-9, "ecomann features": 1e-10}.get(name, 1e-12)
    assert isinstance(light, PlanningVAE if name == "vae" else PlanningECoMaNN)
    assert (light.ambient_dim, light.codim, light.path) == (estimator.ambient_dim, estimator.codim, path)
    h, J = estimator.value_and_jacobian(X)
    light_h, light_J = light.value_and_jacobian(X)
    np.testing.assert_allclose(light_h, h, rtol=0, atol=tolerance)
    np.testing.assert_allclose(light_J, J, rtol=0, atol=tolerance)
    np.testing.assert_allclose(light.h(X), estimator.h(X), rtol=0, atol=tolerance)
    projected, converged = estimator.project(X, tol=1e-8)
    light_projected, light_converged = light.project(X, tol=1e-8)
    np.testing.assert_array_equal(light_converged, converged)
    np.testing.assert_allclose(light_projected, projected, rtol=0, atol=projection_tolerance)
    np.testing.assert_array_equal(light.near_data(X), estimator.near_data(X))
    np.testing.assert_allclose(light.retry_starts(X), estimator.retry_starts(X), rtol=0, atol=1e-12)
    far = X[:5] + 3.0  # pulled in (ECoMaNN) or reconstructed (the VAE), as the batch does it
    one_by_one = np.array([light.retry_start(np.ascontiguousarray(x)) for x in far])
    np.testing.assert_allclose(one_by_one, light.retry_starts(far), rtol=0, atol=1e-12)
    assert not np.allclose(one_by_one, far)
    assert not light.near_data(far).any()
    if name != "vae":
        np.testing.assert_array_equal(light.leaves_constants(X), estimator.leaves_constants(X))
        for (weight, bias), (light_weight, light_bias) in zip(estimator.mlp_layers(), light.mlp_layers()):
            np.testing.assert_array_equal(light_weight, weight)
            np.testing.assert_array_equal(light_bias, bias)


@pytest.mark.parametrize("name", ["ecomann", "ecomann affine", "ecomann features", "vae"])
def test_a_constraint_of_the_planning_model_equals_the_estimators(saved, name):
    """Bit for bit: the same compiled kernels and the same packed weights."""
    estimator, light, X, _ = saved[name]
    heavy_constraint = lc.LearnedConstraint(estimator)
    light_constraint = lc.LearnedConstraint(light)
    assert (heavy_constraint.evaluation, light_constraint.evaluation) == ("compiled", "compiled")
    h, J = heavy_constraint.value_and_jacobian(X)
    light_h, light_J = light_constraint.value_and_jacobian(X)
    np.testing.assert_array_equal(light_h, h)
    np.testing.assert_array_equal(light_J, J)
    for x in X[:10]:
        a, b = x.copy(), x.copy()
        assert heavy_constraint.project(a) == light_constraint.project(b)
        np.testing.assert_array_equal(a, b)
    assert light_constraint.model_file == str(saved[name][3])


def test_the_mirrored_constants_equal_the_estimators():
    assert VAE_EVALUATOR_CONSTANTS == {"damping": vae.GRAM_DAMPING, "max_step": vae.MAX_LATENT_STEP}
    assert VAE_DEFAULT_FOOT_STEPS == vae.DEFAULT_FOOT_STEPS == lc.VAE(latent_dim=2).foot_steps


def test_a_file_that_is_not_a_model_is_refused_alike(tmp_path):
    path = tmp_path / "data.npz"
    np.savez(path, q=np.zeros((3, 2)))
    with pytest.raises(CheckpointError, match="is not a learned-constraints model"):
        lc.load_for_planning(path)
    with pytest.raises(CheckpointError, match="does not exist"):
        lc.load_for_planning(tmp_path / "missing.npz")


_PLAN_WITHOUT_TORCH = """
import sys
import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou
import learned_constraints as lc

ou.setLogLevel(ou.LOG_ERROR)

constraint = lc.LearnedConstraint(lc.load_for_planning(sys.argv[1]))
start, goal = np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0])
assert constraint.project(start) and constraint.project(goal)
space, si = lc.constrained_state_space(-2 * np.ones(3), 2 * np.ones(3), constraint)
setup = og.SimpleSetup(si)
setup.setStateValidityChecker(lambda state: True)
s, g = si.allocState(), si.allocState()
s.copy(start.tolist())
g.copy(goal.tolist())
setup.setStartAndGoalStates(s, g, 1e-3)
setup.setPlanner(og.RRTConnect(si))
solved = bool(setup.solve(10.0))
print(solved, "torch" in sys.modules, "sklearn" in sys.modules)
"""


def test_planning_with_a_saved_model_imports_neither_torch_nor_sklearn(saved):
    done = subprocess.run(
        [sys.executable, "-c", _PLAN_WITHOUT_TORCH, str(saved["ecomann"][3])],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1].split() == ["True", "False", "False"]
