"""End-effector constraints from MuJoCo FK: values, Jacobians vs finite differences, OMPL interface,
the one-callback projection."""

import numpy as np
import ompl.base as ob
import pytest

from learned_constraints.batched_constraint import BatchedConstraint, as_batched_constraint
from learned_constraints.exceptions import DimensionMismatch, InvalidData, InvalidOption
from problems.analytic import AnalyticManifold
from problems.robot_manifolds import (
    EndEffectorAtPoint,
    EndEffectorOnPlane,
    EndEffectorUpright,
    Handover,
    TiltCone,
    inverse_kinematics,
    upright_residual,
)
from problems.robots import Kinematics, joint_limits, load_model


@pytest.fixture(scope="module")
def arm3():
    return Kinematics(load_model("arm3"))


@pytest.fixture(scope="module")
def arm6():
    return Kinematics(load_model("arm6"))


@pytest.fixture(scope="module")
def pair():
    return Kinematics(load_model("handover"), sites=("ee", "tray"))


def _samples(kinematics, n=40, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(*joint_limits(kinematics.model, kinematics.ambient_dim), size=(n, kinematics.ambient_dim))


def _finite_differences(manifold, X, step=1e-6):
    J = np.empty((len(X), manifold.codim, X.shape[1]))
    for i in range(X.shape[1]):
        e = np.zeros(X.shape[1])
        e[i] = step
        J[:, :, i] = (manifold.h(X + e) - manifold.h(X - e)) / (2 * step)
    return J


def _manifolds(arm3, arm6, pair):
    return [
        EndEffectorOnPlane(arm3, (0.0, 0.0, 1.0), 0.3),
        EndEffectorOnPlane(arm3, (1.0, 1.0, 0.0), 0.2),
        EndEffectorUpright(arm6),
        EndEffectorAtPoint(arm6, (0.5, 0.1, 0.6)),
        Handover(pair),
    ]


def test_jacobians_match_finite_differences(arm3, arm6, pair):
    for manifold in _manifolds(arm3, arm6, pair):
        X = _samples(manifold.kinematics)
        if isinstance(manifold, (EndEffectorUpright, Handover)):
            z = manifold.kinematics.evaluate(X, jacobians=False).rotations[:, 0, :, 2]
            X = X[z[:, 2] > -0.5]  # away from the excluded downward pole, where h blows up
        J = manifold.jacobians(X)
        np.testing.assert_allclose(J, _finite_differences(manifold, X), atol=1e-6, err_msg=manifold.name)


def test_compiled_callbacks_equal_mujoco(arm3, arm6, pair):
    # OMPL's one-state callbacks and value_and_jacobian run compiled kernels of the site poses;
    # h and jacobians are MuJoCo's own kinematics. One manifold per kernel function: each instance
    # compiles a module of its own on a machine that has none cached.
    for manifold in _manifolds(arm3, arm6, pair)[1:]:
        assert isinstance(manifold, (AnalyticManifold, ob.Constraint))
        X = _samples(manifold.kinematics, n=5, seed=3)
        truth_values, truth_jacobians = manifold.h(X), manifold.jacobians(X)
        values, jacobians = manifold.value_and_jacobian(X)
        np.testing.assert_allclose(values, truth_values, atol=1e-10, err_msg=manifold.name)
        np.testing.assert_allclose(jacobians, truth_jacobians, atol=1e-10, err_msg=manifold.name)
        for x, value, jacobian in zip(X, truth_values, truth_jacobians):
            out = np.empty(manifold.codim)
            manifold.function(x, out)
            np.testing.assert_allclose(out, value, atol=1e-10)
            out_jacobian = np.empty((manifold.codim, manifold.ambient_dim), order="F")  # OMPL's layout
            manifold.jacobian(x, out_jacobian)
            np.testing.assert_allclose(out_jacobian, jacobian, atol=1e-10)


def test_the_manifolds_meet_the_planners_protocol_and_project_inside_a_box(arm3, arm6, pair):
    for manifold in _manifolds(arm3, arm6, pair):
        assert isinstance(manifold, BatchedConstraint) and as_batched_constraint(manifold) is manifold
    plane = EndEffectorOnPlane(arm3, (0.0, 0.0, 1.0), 0.3)
    lower, upper = joint_limits(arm3.model, arm3.ambient_dim)
    projected, converged = plane.project_points(_samples(arm3), bounds=(lower, upper))
    assert converged.sum() >= 20 and ((projected >= lower) & (projected <= upper)).all()
    assert plane.error(projected[converged]).max() <= 1e-10


def test_batched_callbacks_give_nan_rows_for_nan_states(arm3):
    manifold = EndEffectorOnPlane(arm3, (0.0, 0.0, 1.0), 0.3)
    X = _samples(arm3, n=3)
    X[1, 0] = np.nan
    values, jacobians = manifold.value_and_jacobian(X)
    assert np.isnan(values[1]).all() and np.isnan(jacobians[1]).all()
    np.testing.assert_allclose(values[[0, 2]], manifold.h(X[[0, 2]]), atol=1e-10)
    with pytest.raises(DimensionMismatch, match="shape"):
        manifold.value_and_jacobian(X[:, :2])
    with pytest.raises(InvalidData, match="finite"):
        manifold.function(X[1], np.empty(1))


def test_upright_residual_is_zero_only_upward():
    up, down, tilted = np.array([0, 0, 1.0]), np.array([0, 0, -1.0]), np.array([np.sin(0.1), 0, np.cos(0.1)])
    assert np.allclose(upright_residual(up), 0)
    assert np.linalg.norm(upright_residual(down)) > 1e8  # excluded, not a zero
    assert np.isclose(np.linalg.norm(upright_residual(tilted)), 2 * np.tan(0.05))


def test_project_lands_within_the_tolerance_and_counts_as_satisfied(arm6, pair):
    for manifold in (EndEffectorUpright(arm6), Handover(pair)):
        rng = np.random.default_rng(5)
        lower, upper = joint_limits(manifold.kinematics.model, manifold.ambient_dim)
        successes = 0
        for _ in range(20):
            x = rng.uniform(lower, upper)
            if manifold.project(x):
                successes += 1
                assert np.linalg.norm(manifold.h(x[None])[0]) <= manifold.getTolerance()
                assert manifold.isSatisfied(x)
        assert successes >= 15


def test_inverse_kinematics_reaches_and_reports_unreachable(arm6):
    q = inverse_kinematics(arm6, [0.8, 0.3, 1.0, 0, 0.3, 0], [0.55, 0.6, 0.455], upright=True)
    position, rotation = arm6.pose(q)
    np.testing.assert_allclose(position, [0.55, 0.6, 0.455], atol=1e-10)
    np.testing.assert_allclose(rotation[:, 2], [0, 0, 1], atol=1e-10)
    with pytest.raises(InvalidOption, match="out of reach"):
        inverse_kinematics(arm6, np.zeros(6), [3.0, 0.0, 0.5])
    with pytest.raises(InvalidOption, match="needs a position, upright=True, or both"):
        inverse_kinematics(arm6, np.zeros(6))


def test_tilt_cone_is_zero_inside_and_grows_outside(arm6):
    cone = TiltCone(arm6, tolerance=0.1)
    inside = inverse_kinematics(arm6, [0.8, 0.3, 1.0, 0, 0.3, 0], [0.55, 0.6, 0.455], upright=True)
    tilted = inside.copy()
    tilted[5] += 0.0  # roll about the cup axis keeps it upright
    tilted[4] += 0.3  # pitching the wrist tilts it by 0.3 rad
    values = cone.h(np.array([inside, tilted]))
    assert values[0, 0] == 0.0
    assert values[1, 0] > 0.1
    assert np.isclose(np.degrees(cone.max_tilt), 5.72, atol=0.01)
    J = cone.jacobians(np.array([inside, tilted]))
    assert np.all(J[0] == 0.0) and np.linalg.norm(J[1]) > 0


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda k: EndEffectorOnPlane(k, (0.0, 0.0, 0.0)), "non-zero 3-vector"),
        (lambda k: EndEffectorAtPoint(k, (0.0, np.nan, 0.0)), "finite 3-vector"),
        (lambda k: TiltCone(k, tolerance=0.0), "tilt tolerance must be > 0"),
        (lambda k: Handover(k), "two sites"),
    ],
)
def test_bad_parameters_raise(arm6, build, message):
    with pytest.raises(InvalidOption, match=message):
        build(arm6)
