"""Batched Gauss-Newton projection onto analytic zero sets."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from learned_constraints.projection import project_points
from problems.analytic import Sphere, UnitCircle3D


@settings(max_examples=25, deadline=None)
@given(
    center=st.lists(st.floats(-3, 3), min_size=3, max_size=3),
    radius=st.floats(0.2, 3.0),
    seed=st.integers(0, 10_000),
)
def test_projection_lands_on_any_sphere(center, radius, seed):
    sphere = Sphere(center, radius)
    X = np.asarray(center) + np.random.default_rng(seed).normal(size=(50, 3)) * 2 * radius
    projected, converged = project_points(sphere.value_and_jacobian, X, tol=1e-9)
    assert converged.all()
    assert sphere.error(projected).max() <= 1e-9
    # The projection of a point onto a sphere is along the ray from the centre.
    directions = (X - center) / np.linalg.norm(X - center, axis=1, keepdims=True)
    expected = np.asarray(center) + radius * directions
    np.testing.assert_allclose(projected, expected, atol=1e-7)


def test_projection_onto_codimension_two():
    circle = UnitCircle3D()
    X = np.random.default_rng(0).uniform(-2, 2, size=(300, 3))
    projected, converged = project_points(circle.value_and_jacobian, X, tol=1e-10)
    assert converged.mean() > 0.99
    assert circle.error(projected[converged]).max() < 1e-10


def test_points_already_on_the_manifold_stay():
    sphere = Sphere()
    X = np.eye(3)
    projected, converged = project_points(sphere.value_and_jacobian, X)
    assert converged.all()
    np.testing.assert_array_equal(projected, X)


def test_iteration_limit_reports_non_convergence():
    sphere = Sphere()
    X = np.full((4, 3), 50.0)
    projected, converged = project_points(sphere.value_and_jacobian, X, tol=1e-14, max_iter=0)
    assert not converged.any()
    np.testing.assert_array_equal(projected, X)
