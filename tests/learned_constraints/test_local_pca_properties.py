"""Property tests of local PCA: a rigid motion of the data moves the bases with it."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from learned_constraints.ecomann.local_pca import LocalPCA


def _noisy_sphere(seed: int, n: int = 400) -> np.ndarray:
    X = np.random.default_rng(seed).normal(size=(n, 3))
    return X / np.linalg.norm(X, axis=1, keepdims=True)


def _normal_projectors(pca: LocalPCA) -> np.ndarray:
    """Sign- and rotation-free description of each normal space: N N^T, shape (N, d, d)."""
    N = pca.normal_bases_
    return N @ np.swapaxes(N, 1, 2)


@settings(max_examples=20, deadline=None)
@given(
    rotation_seed=st.integers(0, 2**32 - 1),
    translation=st.lists(st.floats(-5, 5), min_size=3, max_size=3),
    data_seed=st.integers(0, 1000),
)
def test_rigid_motion_moves_the_bases(rotation_seed, translation, data_seed):
    X = _noisy_sphere(data_seed)
    R = Rotation.random(random_state=rotation_seed).as_matrix()
    moved = X @ R.T + np.asarray(translation)
    original, transformed = LocalPCA().fit(X), LocalPCA().fit(moved)
    assert original.codim_ == transformed.codim_ == 1
    np.testing.assert_array_equal(original.neighbor_indices_, transformed.neighbor_indices_)
    expected = R @ _normal_projectors(original) @ R.T
    np.testing.assert_allclose(_normal_projectors(transformed), expected, atol=1e-8)
    np.testing.assert_allclose(transformed.eigenvalues_, original.eigenvalues_, atol=1e-10)


@settings(max_examples=10, deadline=None)
@given(data_seed=st.integers(0, 1000))
def test_sphere_normals_are_radial(data_seed):
    X = _noisy_sphere(data_seed, n=2000)
    normals = LocalPCA().fit(X).normal_bases_[:, :, 0]
    # Each normal is (anti)parallel to the point itself, up to the curvature of a small patch.
    alignment = np.abs(np.sum(normals * X, axis=1))
    assert np.median(alignment) > 0.99
