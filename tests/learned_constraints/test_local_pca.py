"""Local PCA: bases, codim estimate from eigenvalue gaps, neighbourhoods and input errors."""

import numpy as np
import pytest

from learned_constraints import InvalidData, InvalidOption
from learned_constraints.ecomann.local_pca import LocalPCA, default_n_neighbors


def sphere_points(n, seed=0):
    x = np.random.default_rng(seed).normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def circle_points(n, seed=0):
    t = np.random.default_rng(seed).uniform(0, 2 * np.pi, n)
    return np.c_[np.cos(t), np.sin(t), np.zeros(n)]


def plane_points(n, seed=0):
    xy = np.random.default_rng(seed).uniform(-1, 1, (n, 2))
    return np.c_[xy, 0.5 * xy[:, 0] - 0.2 * xy[:, 1] + 0.3]


@pytest.mark.parametrize("points, codim", [(sphere_points(1500), 1), (circle_points(500), 2), (plane_points(800), 1)])
def test_codim_is_estimated_from_eigenvalue_gaps(points, codim):
    pca = LocalPCA().fit(points)
    assert pca.codim_ == codim
    assert pca.tangent_dim_ == 3 - codim
    assert pca.normal_bases_.shape == (len(points), 3, codim)
    assert pca.tangent_bases_.shape == (len(points), 3, 3 - codim)


def test_sphere_normals_are_radial_and_bases_orthonormal():
    X = sphere_points(2000)
    pca = LocalPCA().fit(X)
    radial_part = np.abs(np.einsum("nd,nd->n", pca.normal_bases_[:, :, 0], X))
    assert np.median(radial_part) > 0.999
    bases = np.concatenate([pca.tangent_bases_, pca.normal_bases_], axis=2)
    gram = np.swapaxes(bases, 1, 2) @ bases
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=1e-10)
    assert np.all(np.diff(pca.eigenvalues_, axis=1) <= 1e-15)


def test_codim_can_be_overridden():
    pca = LocalPCA(codim=2).fit(sphere_points(500))
    assert pca.codim_ == 2 and pca.normal_bases_.shape[2] == 2


def test_neighbours_exclude_the_point_itself_even_with_duplicates():
    X = sphere_points(300)
    X = np.concatenate([X, X[:5]])  # exact duplicates
    pca = LocalPCA(n_neighbors=8).fit(X)
    assert pca.neighbor_indices_.shape == (305, 8)
    assert not np.any(pca.neighbor_indices_ == np.arange(305)[:, None])
    assert np.all(np.diff(pca.neighbor_distances_, axis=1) >= 0)
    assert pca.neighbor_distances_[0, 0] == 0.0  # its duplicate is its nearest neighbour


def test_default_neighbours_grow_linearly_with_d():
    assert default_n_neighbors(3) == 10
    assert default_n_neighbors(8) == 16
    assert default_n_neighbors(11) == 22


@pytest.mark.parametrize(
    "X, options, error, match",
    [
        (np.full((50, 3), np.nan), {}, InvalidData, "NaN or inf"),
        (np.zeros(30), {}, InvalidData, "2-D"),
        (sphere_points(10), {}, InvalidData, "at least 11"),
        (np.zeros((50, 1)), {}, InvalidData, "d >= 2"),
        (sphere_points(50), {"codim": 3}, InvalidOption, "1 <= l <= d-1 = 2"),
        (sphere_points(50), {"codim": 0}, InvalidOption, "out of range"),
        (sphere_points(50), {"n_neighbors": 1}, InvalidOption, "n_neighbors must be an integer >= 2"),
    ],
)
def test_bad_input_is_refused(X, options, error, match):
    with pytest.raises(error, match=match):
        LocalPCA(**options).fit(X)


def test_normals_from_features_are_exact_for_a_constraint_linear_in_them():
    """arm6's hand axis upright (orient): the axis' x and y are two features; their normals come out exact."""
    from learned_constraints.ecomann.local_pca import feature_normal_bases
    from learned_constraints.kinematic_features import KinematicFeatures
    from problems.datasets import generate_dataset
    from problems.robots import load_model

    X, _ = generate_dataset("orient", 800, seed=0, progress=False)
    model = load_model("arm6")
    features = KinematicFeatures.from_model(model, [model.joint(i).name for i in range(6)], ["ee"])
    phi, jacobians = features.value_and_jacobian(X)
    pca = LocalPCA(codim=2).fit(X)
    normals, tangents = feature_normal_bases(phi, jacobians, pca.neighbor_indices_, 2)
    true = np.linalg.qr(jacobians[:, [5, 8], :].transpose(0, 2, 1))[0]  # d(axis x, axis y)/dq: (N, 6, 2)

    def largest_angle(bases):
        cosines = np.linalg.svd(true.transpose(0, 2, 1) @ bases, compute_uv=False)
        return np.arccos(np.clip(cosines.min(axis=1), -1.0, 1.0))

    assert np.median(largest_angle(normals)) < 1e-3 < 0.05 < np.median(largest_angle(pca.normal_bases_))
    np.testing.assert_allclose(true.transpose(0, 2, 1) @ tangents, 0.0, atol=1e-2)
    np.testing.assert_allclose(
        tangents.transpose(0, 2, 1) @ tangents, np.broadcast_to(np.eye(4), (800, 4, 4)), atol=1e-12
    )
