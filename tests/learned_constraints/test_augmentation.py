"""Augmentation: offsets along aligned normals, labels, mirror slots, cleaning, far field."""

import numpy as np
import pytest

from learned_constraints import InvalidOption
from learned_constraints.ecomann.augmentation import augment, far_field_points, offset_coefficients


def sphere_with_normals(n, seed=0):
    x = np.random.default_rng(seed).normal(size=(n, 3))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x, x[:, :, None].copy()  # outward unit normals, shape (N, 3, 1)


def test_copies_lie_at_their_level_along_the_normal():
    X, normals = sphere_with_normals(200)
    data = augment(X, normals, epsilon=0.05, n_levels=3, rng=np.random.default_rng(0))
    assert data.points.shape == (200, 1 + 3 * 2, 3)
    np.testing.assert_array_equal(data.levels, [0, 1, 1, 2, 2, 3, 3])
    np.testing.assert_allclose(data.targets, 0.05 * data.levels)
    distances = np.linalg.norm(data.points - X[:, None], axis=2)
    np.testing.assert_allclose(distances, np.broadcast_to(data.targets, distances.shape), atol=1e-12)
    radii = np.linalg.norm(data.points, axis=2)
    outward = data.coefficients[data.directions[1:], 0] > 0
    expected = np.broadcast_to(1 + data.targets[1:][outward], (200, outward.sum()))
    np.testing.assert_allclose(radii[:, 1:][:, outward], expected, atol=1e-12)


def test_mirror_slots_hold_the_opposite_offset():
    X, normals = sphere_with_normals(50)
    data = augment(X, normals, epsilon=0.1, n_levels=2, rng=np.random.default_rng(0))
    offsets = data.points - X[:, None]
    np.testing.assert_allclose(offsets[:, data.mirror_slots], -offsets, atol=1e-12)
    assert data.mirror_slots[0] == 0


def test_cleaning_drops_copies_that_pass_the_centre_of_the_sphere():
    X, normals = sphere_with_normals(2000)
    data = augment(X, normals, epsilon=0.3, n_levels=5, rng=np.random.default_rng(0))
    inward = data.coefficients[data.directions, 0] < 0
    deep = inward & (data.levels >= 4)  # 1.2 and 1.5 inwards: past the centre
    shallow = inward & (data.levels == 1) | (~inward & (data.levels > 0))
    assert data.valid[:, 0].all()
    assert data.valid[:, deep].mean() < 0.05
    assert data.valid[:, shallow].mean() > 0.95
    assert 0 < data.kept_fraction < 1


def test_coefficients_are_unit_and_signed_pairs():
    rng = np.random.default_rng(0)
    assert offset_coefficients(1, rng).tolist() == [[1.0], [-1.0]]
    coefficients = offset_coefficients(3, rng)
    assert coefficients.shape == (12, 3)
    np.testing.assert_allclose(np.linalg.norm(coefficients, axis=1), 1.0)
    np.testing.assert_allclose(coefficients[6:], -coefficients[:6])


def test_far_field_points_fill_the_box_with_offsets_from_the_nearest_sample():
    X, _ = sphere_with_normals(500)
    points, offsets = far_field_points(X, 3, np.random.default_rng(0))
    assert points.shape == (500, 3, 3) and offsets.shape == (500, 3, 3)
    assert points.min() >= -1.2 - 1e-9 and points.max() <= 1.2 + 1e-9
    pairwise = np.linalg.norm(points.reshape(-1, 1, 3) - X[None], axis=2)
    np.testing.assert_allclose(np.linalg.norm(offsets, axis=2).ravel(), pairwise.min(axis=1))
    np.testing.assert_allclose(offsets.reshape(-1, 3), points.reshape(-1, 3) - X[pairwise.argmin(axis=1)])


@pytest.mark.parametrize(
    "options, match",
    [({"epsilon": 0.0, "n_levels": 2}, "epsilon must be > 0"), ({"epsilon": 0.1, "n_levels": 0}, "n_levels must be")],
)
def test_bad_options_are_refused(options, match):
    X, normals = sphere_with_normals(20)
    with pytest.raises(InvalidOption, match=match):
        augment(X, normals, rng=np.random.default_rng(0), **options)
