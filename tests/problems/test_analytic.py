"""Analytic manifolds: exact Jacobians, OMPL and batched interfaces agree, projections land on them."""

import numpy as np
import pytest

from learned_constraints import InvalidOption
from problems.analytic import AffineSubspace, Intersection, Paraboloid, Plane, Sphere, UnitCircle3D

MANIFOLDS = [
    Sphere(),
    Sphere((1.0, -2.0, 0.5, 3.0), 2.5),
    Paraboloid(0.5, 0.5),
    Paraboloid(-0.5, -0.5),
    Plane((1.0, 2.0, -1.0), 0.3),
    UnitCircle3D(),
]


@pytest.mark.parametrize("manifold", MANIFOLDS, ids=repr)
def test_jacobian_matches_central_differences(manifold):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(20, manifold.ambient_dim))
    J = manifold.jacobians(X)
    assert J.shape == (20, manifold.codim, manifold.ambient_dim)
    step = 1e-6
    for k in range(manifold.ambient_dim):
        e = np.zeros(manifold.ambient_dim)
        e[k] = step
        numeric = (manifold.h(X + e) - manifold.h(X - e)) / (2 * step)
        np.testing.assert_allclose(J[:, :, k], numeric, atol=1e-6)


@pytest.mark.parametrize("manifold", MANIFOLDS, ids=repr)
def test_ompl_interface_equals_batched(manifold):
    rng = np.random.default_rng(1)
    for x in rng.normal(size=(5, manifold.ambient_dim)):
        value = np.full(manifold.codim, np.nan)
        jacobian = np.full((manifold.codim, manifold.ambient_dim), np.nan, order="F")
        manifold.function(x, value)
        manifold.jacobian(x, jacobian)
        np.testing.assert_allclose(value, manifold.h(x[None])[0], atol=1e-14)
        np.testing.assert_allclose(jacobian, manifold.jacobians(x[None])[0], atol=1e-14)


@pytest.mark.parametrize("manifold", MANIFOLDS, ids=repr)
def test_projection_lands_on_manifold(manifold):
    rng = np.random.default_rng(2)
    X = rng.uniform(-1.5, 1.5, size=(200, manifold.ambient_dim))
    X[np.linalg.norm(X, axis=1) < 1e-3] += 0.1
    projected, converged = manifold.project_points(X)
    assert converged.mean() > 0.95
    assert manifold.error(projected[converged]).max() < 1e-9


def test_ompl_project_moves_state_onto_sphere():
    sphere = Sphere()
    x = np.array([0.3, -0.2, 0.1])
    assert sphere.project(x) is True
    assert abs(np.linalg.norm(x) - 1.0) < 1e-4


def test_sphere_jacobian_at_centre_is_a_unit_row():
    J = Sphere().jacobians(np.zeros((1, 3)))
    assert np.isfinite(J).all() and np.isclose(np.linalg.norm(J), 1.0)


def test_affine_subspace_distance_is_euclidean():
    plane = AffineSubspace([[0.0, 0.0, 2.0]], [1.0])  # 2 z = 1, i.e. z = 0.5
    assert plane.error(np.array([[5.0, -3.0, 2.5]]))[0] == pytest.approx(2.0)


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: Sphere((0.0, 0.0, 0.0), -1.0), "radius must be > 0"),
        (lambda: Sphere((0.0, np.nan, 0.0), 1.0), "finite vector"),
        (lambda: AffineSubspace([[1.0, 0.0], [2.0, 0.0]], [0.0, 1.0]), "linearly independent"),
        (lambda: AffineSubspace([[1.0, 0.0]], [0.0, 1.0]), "offsets must have shape"),
        (lambda: Intersection([Sphere(), Sphere((0.0, 0.0), 1.0)]), "must share d"),
    ],
)
def test_bad_parameters_raise(build, match):
    with pytest.raises(Exception, match=match) as info:
        build()
    assert isinstance(info.value, (InvalidOption, ValueError))
