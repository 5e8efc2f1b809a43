"""Stacking constraints: rows in order, the OMPL and batched paths agree, projection onto the intersection."""

import numpy as np
import pytest

from learned_constraints import DimensionMismatch, InvalidOption
from planners import StackedConstraint, sample_intersection
from problems import Plane, Sphere


def test_rows_are_the_members_in_order():
    stack = StackedConstraint([Sphere(), Plane((0.0, 0.0, 1.0), 0.5)])
    assert (stack.getAmbientDimension(), stack.getCoDimension()) == (3, 2)
    x = np.array([0.3, 0.4, 1.2])
    value = np.full(2, np.nan)
    jacobian = np.full((2, 3), np.nan, order="F")
    stack.function(x, value)
    stack.jacobian(x, jacobian)
    np.testing.assert_allclose(value, [np.linalg.norm(x) - 1.0, 0.7])
    np.testing.assert_allclose(jacobian[1], [0.0, 0.0, 1.0])
    batch_value, batch_jacobian = stack.value_and_jacobian(x[None])
    np.testing.assert_allclose(batch_value[0], value)
    np.testing.assert_allclose(batch_jacobian[0], jacobian)


def test_ompl_projection_reaches_the_intersection():
    stack = StackedConstraint([Sphere(), Plane((0.0, 0.0, 1.0), 0.5)])
    x = np.array([0.9, 0.1, 0.2])
    assert stack.project(x) is True
    assert abs(np.linalg.norm(x) - 1.0) < 1e-4 and abs(x[2] - 0.5) < 1e-4


def test_sampled_intersection_points_satisfy_both():
    rng = np.random.default_rng(0)
    sphere, plane = Sphere(), Plane((0.0, 0.0, 1.0), 0.5)
    points = sample_intersection([sphere, plane], np.full(3, -2.0), np.full(3, 2.0), lambda x: True, 50, rng)
    assert points.shape == (50, 3)
    assert sphere.error(points).max() < 1e-8 and plane.error(points).max() < 1e-8
    # Spread around the circle, not clustered.
    assert np.ptp(np.arctan2(points[:, 1], points[:, 0])) > np.pi


def test_intersection_samples_are_projected_inside_the_bounds():
    # The unit sphere pokes out of a cube of half-width 0.6 everywhere but near its diagonals: a
    # free projection of the cube's points lands most of them outside. One round of 4 x 100 starts.
    lower, upper = np.full(3, -0.6), np.full(3, 0.6)
    points = sample_intersection([Sphere()], lower, upper, lambda x: True, 100, np.random.default_rng(0), max_rounds=1)
    assert points.shape == (100, 3)
    assert Sphere().error(points).max() < 1e-8
    assert ((points > lower) & (points < upper)).all()  # none held on a face by the projection


def test_validity_filters_intersection_samples():
    rng = np.random.default_rng(0)
    points = sample_intersection(
        [Sphere(), Plane((0.0, 0.0, 1.0), 0.0)], np.full(3, -2.0), np.full(3, 2.0), lambda x: bool(x[0] > 0), 20, rng
    )
    assert (points[:, 0] > 0).all()


def test_bad_members_raise():
    with pytest.raises(InvalidOption, match="at least one member"):
        StackedConstraint([])
    with pytest.raises(DimensionMismatch, match="share the ambient dimension"):
        StackedConstraint([Sphere(), Sphere((0.0, 0.0), 1.0)])
