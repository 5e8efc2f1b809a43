"""The Newton projection: batched onto analytic zero sets, its halving limit in numpy and numba alike, and the
one ridge of every minimum-norm step."""

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from learned_constraints.constraint.compiled_mlp import OK, mlp_kernels
from learned_constraints.ecomann.losses import gauss_newton_steps
from learned_constraints.newton import MAX_HALVINGS, RIDGE, gauss_newton_step, project_points
from learned_constraints.newton.point import min_norm_step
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


def line_x0_plus_x1(offset):
    """h(x) = x0 + x1 - offset in the plane: value (N, 1), Jacobian (N, 1, 2)."""

    def value_and_jacobian(X):
        return (X[:, :1] + X[:, 1:] - offset), np.ones((len(X), 1, 2))

    return value_and_jacobian


def test_bounded_projection_holds_a_coordinate_that_would_leave_the_box():
    box = (np.zeros(2), np.ones(2))
    start = np.array([[1.0, -0.5], [0.2, 0.3]])  # the first is clipped to (1, 0) first
    free, _ = project_points(line_x0_plus_x1(1.5), start, tol=1e-12)
    np.testing.assert_allclose(free, [[1.5, 0.0], [0.7, 0.8]], atol=1e-12)  # the nearest points of the line
    kept, converged = project_points(line_x0_plus_x1(1.5), start, tol=1e-12, bounds=box)
    assert converged.all()
    # From (1, 0) the step (-0.25, -0.25) would take x0 to 1.25: x0 is held at 1 and x1 does the rest.
    np.testing.assert_allclose(kept, [[1.0, 0.5], [0.7, 0.8]], atol=1e-12)


def test_bounded_projection_with_no_zero_in_the_box_fails_inside_it():
    box = (np.zeros(2), np.ones(2))
    start = np.random.default_rng(0).uniform(-1, 2, size=(20, 2))
    projected, converged = project_points(line_x0_plus_x1(3.0), start, bounds=box)
    assert not converged.any()
    assert ((projected >= 0) & (projected <= 1)).all()


@settings(max_examples=25, deadline=None)
@given(half_width=st.floats(0.6, 2.0), seed=st.integers(0, 10_000))
def test_bounded_projection_onto_a_sphere_ends_in_the_box_and_on_the_sphere(half_width, seed):
    sphere = Sphere()
    box = (np.full(3, -half_width), np.full(3, half_width))
    X = np.random.default_rng(seed).uniform(-2, 2, size=(100, 3))
    projected, converged = project_points(sphere.value_and_jacobian, X, tol=1e-9, bounds=box)
    assert ((projected >= box[0]) & (projected <= box[1])).all()
    assert sphere.error(projected[converged]).max(initial=0.0) <= 1e-9
    assert converged.mean() > 0.9  # the active set walks a start along the faces to a corner cap


def test_numpy_numba_and_torch_steps_use_the_same_ridge():
    # Two rows 1e-8 apart: J J^T is singular to far below the ridge, so the step is ~ 1 / ridge.
    jacobian = np.array([[3.0, 6.0, 6.0], [3.0, 6.0, 6.0 + 1e-8]])
    values = np.array([1.0, 0.0])
    gram = jacobian @ jacobian.T + RIDGE * (jacobian**2).sum() * np.eye(2)
    expected = jacobian.T @ np.linalg.solve(gram, values)
    assert np.linalg.norm(expected) > 10.0  # the ridge, not J, sets the size of this step
    numba_step = np.empty(3)
    assert min_norm_step(values, jacobian, RIDGE, numba_step, np.empty((2, 2)), np.empty(2))
    torch_step = gauss_newton_steps(torch.from_numpy(values[None]), torch.from_numpy(jacobian[None]))[0].numpy()
    for step in (gauss_newton_step(values[None], jacobian[None])[0], numba_step, torch_step):
        np.testing.assert_allclose(step, expected, rtol=1e-3)


def test_a_step_is_halved_at_most_max_halvings_times_in_numpy_and_numba():
    # h(x) = tanh(x), compiled as a tanh MLP: from x = 5 the full step (5507) overshoots to where
    # |h| = 1 and 2^-10 of it is the first to reduce |h|; from x = 5.5 it would take 2^-11.
    evaluator, kernels = mlp_kernels([(np.ones((1, 1)), np.zeros(1)), (np.ones((1, 1)), np.zeros(1))])
    model = (evaluator.floats, evaluator.ints)
    batch_sizes = []

    def value_and_jacobian(X):
        values, jacobians = np.empty((len(X), 1)), np.empty((len(X), 1, 1))
        assert kernels.evaluate_many(np.ascontiguousarray(X), values, jacobians, *model) < 0
        batch_sizes.append(len(X))
        return values, jacobians

    starts = np.array([[5.0], [5.5], [-5.5], [0.3]])
    landed, converged = project_points(value_and_jacobian, starts, tol=1e-9, max_iter=50)
    assert MAX_HALVINGS == 10 and converged.tolist() == [True, False, False, True]
    np.testing.assert_array_equal(landed[1:3], starts[1:3])  # no step reduced |h|: the start is kept
    assert np.abs(np.tanh(landed[converged])).max() <= 1e-9
    batch_sizes.clear()
    project_points(value_and_jacobian, starts[1:2], tol=1e-9, max_iter=50)
    assert batch_sizes == [1] * (1 + MAX_HALVINGS + 1)  # the start, then 2^0 ... 2^-MAX_HALVINGS
    cache_x, cache_h, cache_J = np.full(1, np.nan), np.empty(1), np.empty((1, 1))
    for start, batched_landing, batched_converged in zip(starts, landed, converged):
        x = start.copy()
        status = kernels.project(x, 1e-9, 50, cache_x, cache_h, cache_J, *model)
        assert (status == OK) == batched_converged
        np.testing.assert_allclose(x, batched_landing, rtol=0, atol=1e-12)
