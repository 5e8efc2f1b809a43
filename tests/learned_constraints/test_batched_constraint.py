"""The planners' constraint protocol: who meets it, the adapter of plain OMPL constraints, the errors."""

import numpy as np
import ompl.base as ob
import pytest

from learned_constraints import InvalidOption
from learned_constraints.batched_constraint import (
    BatchedConstraint,
    DataSupport,
    PointwiseConstraint,
    as_batched_constraint,
    data_support,
)
from planners import StackedConstraint
from problems import Paraboloid, Plane, Sphere, UnitCircle3D
from problems.ompl_sphere_demo import SphereConstraint  # OMPL's demo sphere: function and jacobian only


class RadialSphere(SphereConstraint):
    """The same sphere with a projection of its own, which the adapter must use."""

    def __init__(self) -> None:
        super().__init__()
        self.n_projections = 0

    def project(self, x) -> bool:
        self.n_projections += 1
        x[:] = x / np.linalg.norm(x)
        return True


class NeverInitialised(ob.Constraint):
    def __init__(self) -> None:
        pass


class NoFunction(ob.Constraint):
    def __init__(self) -> None:
        super().__init__(3, 1)


class ModelLike:
    ambient_dim, codim = 3, 1

    def value_and_jacobian(self, X):
        return np.zeros((len(X), 1)), np.zeros((len(X), 1, 3))


@pytest.mark.parametrize(
    "make",
    [Sphere, Paraboloid, Plane, UnitCircle3D, lambda: StackedConstraint([Sphere(), SphereConstraint()])],
    ids=["sphere", "paraboloid", "plane", "circle", "stack"],
)
def test_the_project_constraints_meet_the_protocol_and_pass_unchanged(make):
    constraint = make()
    assert isinstance(constraint, BatchedConstraint)
    assert as_batched_constraint(constraint) is constraint
    assert not isinstance(constraint, DataSupport)


def test_a_plain_constraint_is_wrapped_once():
    plain = SphereConstraint()
    assert not isinstance(plain, BatchedConstraint)
    wrapped = as_batched_constraint(plain)
    assert isinstance(wrapped, PointwiseConstraint) and isinstance(wrapped, BatchedConstraint)
    assert wrapped.constraint is plain and as_batched_constraint(wrapped) is wrapped
    assert (wrapped.getAmbientDimension(), wrapped.getCoDimension()) == (3, 1)
    assert wrapped.getTolerance() == plain.getTolerance() and wrapped.getMaxIterations() == plain.getMaxIterations()


def test_the_derived_batch_equals_the_analytic_sphere():
    X = np.random.default_rng(0).normal(size=(20, 3))
    X[3] = np.nan
    values, jacobians = as_batched_constraint(SphereConstraint()).value_and_jacobian(X)
    expected_values, expected_jacobians = Sphere().value_and_jacobian(X)
    finite = np.isfinite(X).all(axis=1)
    np.testing.assert_allclose(values[finite], expected_values[finite], rtol=1e-14)
    np.testing.assert_allclose(jacobians[finite], expected_jacobians[finite], rtol=1e-14)
    assert np.isnan(values[3]).all() and np.isnan(jacobians[3]).all()  # a NaN row is never handed to function


def test_the_derived_projections_land_on_the_sphere():
    wrapped = as_batched_constraint(SphereConstraint())
    X = np.random.default_rng(1).uniform(-2.0, 2.0, size=(50, 3))
    projected, converged = wrapped.project_points(X)
    assert converged.all() and np.abs(np.linalg.norm(projected, axis=1) - 1.0).max() < 1e-8
    lower, upper = np.full(3, -0.8), np.full(3, 0.8)
    projected, converged = wrapped.project_points(X, bounds=(lower, upper))
    assert converged.sum() > 25 and ((projected >= lower) & (projected <= upper)).all()
    x = np.array([0.3, -0.2, 1.7])
    assert wrapped.project(x) is True  # OMPL's own Newton on the plain function and jacobian
    assert abs(np.linalg.norm(x) - 1.0) <= wrapped.getTolerance()


def test_a_plain_constraints_own_projection_is_kept():
    plain = RadialSphere()
    x = np.array([0.0, 3.0, 4.0])
    assert as_batched_constraint(plain).project(x) is True
    assert plain.n_projections == 1
    np.testing.assert_allclose(x, [0.0, 0.6, 0.8])


def test_points_of_the_wrong_shape_raise():
    with pytest.raises(InvalidOption, match=r"shape \(N, 3\).*got \(4,\)"):
        as_batched_constraint(SphereConstraint()).value_and_jacobian(np.zeros(4))


@pytest.mark.parametrize(
    "make, match",
    [
        (
            lambda: "sphere",
            r"The stage is 'sphere', not an ompl\.base\.Constraint\. .*subclasses ob\.Constraint.*jacobian",
        ),
        (ModelLike, r"not an ompl\.base\.Constraint\. It looks like a fitted model: .*lc\.LearnedConstraint\(model\)"),
        (NeverInitialised, r"never initialised as an ob\.Constraint: call super\(\)\.__init__\(d, l\)"),
        (NoFunction, r"defines no function\(x, out\)"),
    ],
    ids=["string", "model", "uninitialised", "no-function"],
)
def test_what_is_no_usable_constraint_is_refused(make, match):
    with pytest.raises(InvalidOption, match=match):
        as_batched_constraint(make(), "The stage")


def test_a_constraint_without_data_support_is_trusted_everywhere():
    support = data_support(Sphere())
    X = np.ones((4, 3))
    assert support.near_data(X).tolist() == [True] * 4
    assert support.toward_data(X) is X
    assert support.distance_to_data(X[0]) is None
    support.set_bounds(np.zeros(3), np.ones(3))


def test_a_constraint_with_data_support_gives_its_own():
    class Taught(Sphere):
        def set_bounds(self, lower, upper):
            pass

        def near_data(self, X):
            return np.zeros(len(X), dtype=bool)

        def toward_data(self, X):
            return X

        def distance_to_data(self, x):
            return 1.0, 0.5

    taught = Taught()
    assert data_support(taught) is taught
