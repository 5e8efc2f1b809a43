"""The affine constraint: found in noisy strokes with outliers, l from the Jacobians' rank, rejected where curved."""

import numpy as np
import pytest

import learned_constraints as lc
from learned_constraints import InvalidData
from learned_constraints.ecomann.affine_fit import fit_affine_constraint
from learned_constraints.kinematic_features import KinematicFeatures
from problems.datasets import generate_dataset
from problems.robots import load_model

NOISE = 1e-3


def _identity_jacobians(X: np.ndarray) -> np.ndarray:
    return np.broadcast_to(np.eye(X.shape[1]), (len(X), X.shape[1], X.shape[1]))


def _flat_strokes(seed: int, n_strokes: int = 10, n_per_stroke: int = 100, outlier_share: float = 0.05):
    """Strokes on the flat x3 = 0.3 + 0.5 x0, x4 = -0.2 x1 in R^5 (l = 2), with noise and lifted pieces.

    Returns:
        ``(X (N, 5), groups (N,), outlier mask (N,), true normal basis (5, 2), a point on the flat (5,))``.
    """
    rng = np.random.default_rng(seed)
    basis = np.array([[1, 0, 0, 0.5, 0], [0, 1, 0, 0, -0.2], [0, 0, 1, 0, 0]], dtype=float)  # tangent rows
    point = np.array([0, 0, 0, 0.3, 0])
    points, groups, outliers = [], [], []
    for stroke in range(n_strokes):
        start, velocity = rng.uniform(-1, 1, 3), rng.normal(size=3)
        path = start + np.cumsum(0.01 * (velocity + 0.3 * rng.normal(size=(n_per_stroke, 3))), axis=0)
        X = point + path @ basis + rng.normal(scale=NOISE, size=(n_per_stroke, 5))
        lifted = np.zeros(n_per_stroke, dtype=bool)
        lifted[: int(round(outlier_share * n_per_stroke))] = True
        X[lifted, 3] += rng.uniform(0.02, 0.1, lifted.sum())  # the tool lifted off the flat
        points.append(X)
        groups.append(np.full(n_per_stroke, stroke))
        outliers.append(lifted)
    normals = np.linalg.svd(basis)[2][3:].T
    return np.concatenate(points), np.concatenate(groups), np.concatenate(outliers), normals, point


def test_strokes_with_noise_and_outliers_give_the_flat_and_its_outliers():
    X, groups, outliers, normals, point = _flat_strokes(seed=0)
    fit = fit_affine_constraint(X, _identity_jacobians(X), groups)
    assert fit.accepted, fit.reason
    assert fit.codim == 2
    # The lifted points are set aside, hardly any others.
    assert fit.set_aside[outliers].mean() > 0.9
    assert fit.set_aside[~outliers].mean() < 0.01
    # The learned flat passes through the middle of the noise: its normals and offset match the true ones
    # far better than the noise (the mean over N points).
    learned_normals = np.linalg.svd(fit.matrix)[2][:2].T
    assert np.linalg.norm(learned_normals @ learned_normals.T - normals @ normals.T) < 0.01
    true_points = point + np.random.default_rng(1).uniform(-1, 1, (200, 3)) @ np.array(
        [[1, 0, 0, 0.5, 0], [0, 1, 0, 0, -0.2], [0, 0, 1, 0, 0]]
    )
    assert np.median(fit.residuals(true_points)) < NOISE / 5


def test_the_whitened_h_measures_distance():
    X, groups, _, normals, point = _flat_strokes(seed=2, outlier_share=0.0)
    fit = fit_affine_constraint(X, _identity_jacobians(X), groups)
    offsets = np.random.default_rng(3).normal(size=(50, 2))
    off_flat = point + offsets @ normals.T
    assert fit.residuals(off_flat) == pytest.approx(np.linalg.norm(offsets, axis=1), rel=0.02)


def test_a_curved_manifold_is_rejected_with_a_reason():
    q, _ = generate_dataset("sphere", 500, seed=0, progress=False)
    fit = fit_affine_constraint(q, _identity_jacobians(q), np.zeros(len(q), dtype=int))
    assert not fit.accepted
    assert "no clear split" in fit.reason


def test_a_slightly_curved_constraint_fails_on_held_out_strokes():
    # Strokes on a large sphere: each is nearly flat, and the flat through all of them is wrong between them.
    rng = np.random.default_rng(4)
    strokes, groups = [], []
    for stroke in range(8):
        direction = rng.normal(size=3)
        direction[2] = abs(direction[2]) + 3  # around the pole
        centre = 20 * direction / np.linalg.norm(direction)
        tangent = np.cross(centre, rng.normal(size=3))
        tangent /= np.linalg.norm(tangent)
        angles = np.linspace(-0.02, 0.02, 60)  # arcs of 0.8 on the sphere of radius 20
        points = np.cos(angles)[:, None] * centre + 20 * np.sin(angles)[:, None] * tangent
        points += rng.normal(scale=1e-4, size=points.shape)
        strokes.append(points)
        groups.append(np.full(60, stroke))
    X = np.concatenate(strokes)
    fit = fit_affine_constraint(X, _identity_jacobians(X), np.concatenate(groups))
    assert not fit.accepted


@pytest.fixture(scope="module")
def arm_plane():
    """The arm3 plane dataset (the end effector on a plane: affine in its position) and the site-pose features."""
    q, _ = generate_dataset("plane", 600, seed=0, progress=False)
    held_out, _ = generate_dataset("plane", 200, seed=1, progress=False)
    features = KinematicFeatures.from_model(load_model("arm3"), ["j1", "j2", "j3"], ["ee"])
    return q, held_out, features


def test_ecomann_picks_the_affine_h_on_site_poses_and_it_holds_on_held_out_samples(arm_plane, tmp_path):
    q, held_out, features = arm_plane
    model = lc.ECoMaNN(hidden_sizes=(), features=features, progress=False).fit(
        q, demonstrations=np.arange(len(q)) // 100
    )
    assert model.hidden_sizes_ == () and model.codim == 1
    assert model.affine_fit_.accepted
    assert model.n_demonstrations_ == 6
    assert np.abs(model.h(held_out)).max() < 1e-6
    projected, converged = model.project(held_out + np.random.default_rng(0).normal(scale=0.05, size=held_out.shape))
    assert converged.all()
    assert np.abs(model.h(projected)).max() < 1e-5
    model.save(tmp_path / "plane.npz")
    loaded = lc.load(tmp_path / "plane.npz")
    assert loaded.hidden_sizes_ == () and loaded.demonstration_names_ == model.demonstration_names_
    assert np.array_equal(loaded.set_aside_, model.set_aside_)
    np.testing.assert_allclose(loaded.h(held_out), model.h(held_out), atol=1e-14)


def test_the_affine_model_compiles_as_an_ompl_constraint(arm_plane):
    q, held_out, features = arm_plane
    model = lc.ECoMaNN(hidden_sizes=(), features=features, progress=False).fit(q)
    constraint = lc.LearnedConstraint(model)
    value, jacobian = np.zeros(1), np.zeros((1, 3))
    constraint.function(held_out[0], value)
    constraint.jacobian(held_out[0], jacobian)
    np.testing.assert_allclose(value, model.h(held_out[:1])[0], atol=1e-12)
    np.testing.assert_allclose(jacobian, model.jacobian(held_out[:1])[0], atol=1e-10)


def test_hidden_sizes_empty_refuses_a_curved_manifold():
    q, _ = generate_dataset("sphere", 300, seed=0, progress=False)
    with pytest.raises(InvalidData, match="No affine constraint fits the data"):
        lc.ECoMaNN(hidden_sizes=(), progress=False).fit(q)


def test_strokes_that_cannot_tell_l_ask_for_codim():
    # Great circles of the unit sphere: nearly every neighbourhood lies along one stroke, a curve.
    rng = np.random.default_rng(0)
    strokes = []
    for _ in range(4):
        frame = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        angles = np.linspace(0, 2 * np.pi, 300, endpoint=False)
        strokes.append(np.cos(angles)[:, None] * frame[:, 0] + np.sin(angles)[:, None] * frame[:, 1])
    X = np.concatenate(strokes)
    groups = np.repeat(np.arange(4), 300)
    with pytest.raises(InvalidData, match=r"cannot tell the number of constraints l: 90%.*Pass codim"):
        lc.ECoMaNN(epochs=1, progress=False).fit(X, demonstrations=groups)
    # One demonstration, or l given: no question asked (l given: trained).
    forced = lc.ECoMaNN(codim=1, epochs=1, mining_rounds=0, refinement_iterations=0, progress=False)
    assert forced.fit(X[::4], demonstrations=groups[::4]).codim == 1


def test_the_combinations_in_h_keep_their_rank_at_every_sample():
    # Upright (orient): the rotation's third column and third row are both constant, four first-order
    # constants for l = 2. Mixing column and row entries loses rank at some yaw, where the zero set of h
    # branches off the manifold; the chosen combinations keep J well conditioned at every sample.
    from problems.datasets import site_features

    q, _ = generate_dataset("orient", 600, seed=0, progress=False)
    features = site_features("orient")
    values, jacobians = features.value_and_jacobian(q)
    fit = fit_affine_constraint(values, jacobians, np.zeros(len(q), dtype=int))
    assert fit.accepted and fit.codim == 2
    smallest = np.linalg.svd(np.einsum("lf,nfd->nld", fit.matrix, jacobians), compute_uv=False)[:, -1]
    assert smallest.min() > 0.3 * np.median(smallest)
