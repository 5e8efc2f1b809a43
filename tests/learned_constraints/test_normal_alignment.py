"""Normal alignment: consistent signs (l = 1) and frames (l > 1) across the manifold."""

import numpy as np

from learned_constraints.ecomann.local_pca import LocalPCA
from learned_constraints.ecomann.normal_alignment import (
    align_normal_bases,
    align_to_feature_directions,
    alignment_agreement,
    procrustes_rotations,
    spanning_tree_parents,
    tree_depths,
)


def random_orthogonal(rng, n, l):
    q, _ = np.linalg.qr(rng.normal(size=(n, l, l)))
    return q


def sphere_points(n, seed=0, center=(0.0, 0.0, 0.0)):
    x = np.random.default_rng(seed).normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True) + np.asarray(center)


def test_sphere_normals_all_point_to_the_same_side():
    X = sphere_points(1500)
    pca = LocalPCA().fit(X)
    signs = np.random.default_rng(1).choice([-1.0, 1.0], size=(len(X), 1, 1))
    aligned, parents = align_normal_bases(pca.normal_bases_ * signs, pca.neighbor_indices_, pca.neighbor_distances_)
    radial = np.einsum("nd,nd->n", aligned[:, :, 0], X)
    assert np.all(radial > 0.9) or np.all(radial < -0.9)
    assert (parents < 0).sum() == 1
    assert alignment_agreement(aligned, parents).min() > 0.9


def test_circle_frames_are_consistent_after_random_scrambling():
    rng = np.random.default_rng(2)
    t = rng.uniform(0, 2 * np.pi, 600)
    X = np.c_[np.cos(t), np.sin(t), np.zeros_like(t)]
    pca = LocalPCA(codim=2).fit(X)
    scrambled = pca.normal_bases_ @ random_orthogonal(rng, len(X), 2)
    aligned, _ = align_normal_bases(scrambled, pca.neighbor_indices_, pca.neighbor_distances_)
    # Coordinates of each aligned frame in the (radial, z) frame must be one and the same matrix.
    radial = np.c_[np.cos(t), np.sin(t), np.zeros_like(t)]
    coordinates = np.stack([np.einsum("nd,ndl->nl", radial, aligned), aligned[:, 2, :]], axis=1)
    assert np.abs(coordinates - coordinates[0]).max() < 1e-2
    # The aligned frames span the same normal spaces as the input.
    np.testing.assert_allclose(
        aligned @ np.swapaxes(aligned, 1, 2), scrambled @ np.swapaxes(scrambled, 1, 2), atol=1e-12
    )


def test_disconnected_components_get_one_root_each():
    X = np.concatenate([sphere_points(400, 0), sphere_points(400, 1, center=(10.0, 0.0, 0.0))])
    pca = LocalPCA().fit(X)
    aligned, parents = align_normal_bases(pca.normal_bases_, pca.neighbor_indices_, pca.neighbor_distances_)
    assert (parents < 0).sum() == 2
    for part, centre in ((slice(0, 400), 0.0), (slice(400, 800), 10.0)):
        offsets = X[part] - np.array([centre, 0.0, 0.0])
        radial = np.einsum("nd,nd->n", aligned[part, :, 0], offsets)
        assert np.all(radial > 0.9) or np.all(radial < -0.9)


def test_tree_parents_and_depths_of_a_chain():
    x = np.arange(6, dtype=float)[:, None] * np.array([[1.0, 0.0]])
    indices = np.array([[1, 2], [0, 2], [1, 3], [2, 4], [3, 5], [4, 3]])
    distances = np.linalg.norm(x[indices] - x[:, None], axis=2)
    parents = spanning_tree_parents(indices, distances)
    np.testing.assert_array_equal(parents, [-1, 0, 1, 2, 3, 4])
    np.testing.assert_array_equal(tree_depths(parents), [0, 1, 2, 3, 4, 5])


def test_procrustes_recovers_a_known_rotation():
    rng = np.random.default_rng(3)
    frames, _ = np.linalg.qr(rng.normal(size=(20, 5, 2)))
    rotations = random_orthogonal(rng, 20, 2)
    found = procrustes_rotations(frames, frames @ rotations)
    np.testing.assert_allclose(found, rotations, atol=1e-12)


def test_parallel_sheets_get_facing_normals_so_h_need_not_cross_zero_between_them():
    rng = np.random.default_rng(4)
    xy = rng.uniform(-1, 1, (800, 2))
    X = np.c_[xy, np.where(np.arange(800) < 400, 0.0, 0.5)]  # two sheets z = 0 and z = 0.5
    pca = LocalPCA().fit(X)
    for seed in range(3):
        signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=(800, 1, 1))
        aligned, parents = align_normal_bases(
            pca.normal_bases_ * signs, pca.neighbor_indices_, pca.neighbor_distances_, X
        )
        assert (parents < 0).sum() == 2
        lower, upper = np.sign(aligned[:400, 2, 0]), np.sign(aligned[400:, 2, 0])
        assert len(set(lower)) == 1 and len(set(upper)) == 1
        assert lower[0] == -upper[0]  # both towards each other, or both away


def test_feature_frames_follow_the_constraint_in_the_features():
    # The circle x0^2 + x1^2 = 1, x2 = 0 is linear in phi(x) = (x0^2 + x1^2, x2, x0, x1): whatever
    # frame each sample is given, the aligned frame, written in the constraint's own normals
    # (radial, e2), must be one and the same orthogonal matrix at every sample.
    rng = np.random.default_rng(3)
    t = rng.uniform(0, 2 * np.pi, 400)
    X = np.c_[np.cos(t), np.sin(t), np.zeros_like(t)]
    own = np.stack([X, np.broadcast_to([0.0, 0.0, 1.0], X.shape)], axis=2)  # (N, 3, 2): radial, e2
    given = own @ random_orthogonal(rng, len(X), 2)
    jacobians = np.zeros((len(X), 4, 3))
    jacobians[:, 0, :2] = 2 * X[:, :2]
    jacobians[:, 1, 2] = 1.0
    jacobians[:, 2, 0] = jacobians[:, 3, 1] = 1.0
    aligned = align_to_feature_directions(given, jacobians)
    in_own = np.einsum("ndk,ndm->nkm", own, aligned)
    np.testing.assert_allclose(in_own @ in_own.transpose(0, 2, 1), np.broadcast_to(np.eye(2), in_own.shape), atol=1e-9)
    np.testing.assert_allclose(in_own, np.broadcast_to(in_own[0], in_own.shape), atol=1e-9)
