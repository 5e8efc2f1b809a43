"""LearnedConstraint: exact against autograd, projects onto the learned zero set, plans with every
constrained state space, rejects NaN and mismatched dimensions, returns exact Python bools."""

import textwrap

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import pytest
import torch

import learned_constraints as lc
import learned_constraints.constraint.learned_constraint as constraint_module
from learned_constraints.batched_constraint import BatchedConstraint, DataSupport
from learned_constraints.constraint.compiled_mlp import CompiledEvaluator, mlp_arrays
from learned_constraints.constraint.fitted_model import EvaluatorModel, TanhMLPModel, TrainingDataModel
from learned_constraints.constraint.mlp_evaluation import mlp_evaluate
from learned_constraints.constraint.packed_arrays import pack_arrays
from learned_constraints.networks import TanhMLP
from planners.constraint_stack import StackedConstraint
from problems.analytic import Plane

torch.set_num_threads(1)


class TorchSphere(lc.LearnedManifold):
    """A "learned sphere": a tanh MLP regressed onto h(q) = ||q|| - 1 (torch only)."""

    def fit(self, n_steps: int = 300, seed: int = 0) -> "TorchSphere":
        generator = torch.Generator().manual_seed(seed)
        rng = np.random.default_rng(seed)
        self.network_ = TanhMLP(3, (24, 16), 1, generator=generator)
        optimizer = torch.optim.Adam(self.network_.parameters(), lr=5e-3)
        for _ in range(n_steps):
            directions = rng.standard_normal((256, 3))
            directions /= np.linalg.norm(directions, axis=1, keepdims=True)
            points = torch.from_numpy(directions * rng.uniform(0.5, 1.5, (256, 1)))
            loss = ((self.network_(points)[:, 0] - (points.norm(dim=1) - 1.0)) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        self.ambient_dim_, self.codim_ = 3, 1
        return self

    def _h_torch(self, Q):
        return self.network_(Q)


class LayersSphere(TorchSphere):
    """Exposes its layers, as ECoMaNN does."""

    def mlp_layers(self):
        return self.network_.numpy_weights()


class EvaluatorSphere(TorchSphere):
    """Brings its own jitted evaluator, as the VAE does."""

    def compiled_evaluator(self):
        layers = self.network_.numpy_weights()
        floats, ints = pack_arrays(mlp_arrays(layers))
        return CompiledEvaluator(layers[0][0].shape[1], layers[-1][0].shape[0], floats, ints, evaluate=mlp_evaluate)


def as_model(cls, fitted):
    model = cls.__new__(cls)
    model.__dict__.update(fitted.__dict__)
    return model


@pytest.fixture(scope="module")
def sphere_model():
    return as_model(LayersSphere, TorchSphere().fit())


@pytest.fixture(scope="module")
def compiled(sphere_model):
    return lc.LearnedConstraint(sphere_model)


@pytest.fixture(scope="module")
def autograd(sphere_model):
    return lc.LearnedConstraint(sphere_model, evaluation="autograd")


def evaluate(constraint, x):
    h = np.empty(constraint.codim)
    J = np.empty((constraint.codim, constraint.ambient_dim), order="F")
    x = np.array(x, dtype=np.float64)
    x.flags.writeable = False  # as OMPL passes it
    constraint.function(x, h)
    constraint.jacobian(x, J)
    return h, J


def random_points(n, seed=0):
    return np.random.default_rng(seed).uniform(-1.5, 1.5, (n, 3))


def assert_fast_path_equals_autograd(model, constraint):
    reference = lc.LearnedConstraint(model, evaluation="autograd")
    for x in random_points(25):
        h, J = evaluate(constraint, x)
        h_ref, J_ref = evaluate(reference, x)
        np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-9)
    X = random_points(10, seed=1)
    np.testing.assert_allclose(np.stack([evaluate(constraint, x)[0] for x in X]), model.h(X), atol=1e-9)
    np.testing.assert_allclose(np.stack([evaluate(constraint, x)[1] for x in X]), model.jacobian(X), atol=1e-9)


def test_compiled_equals_autograd_from_mlp_layers(sphere_model, compiled, autograd):
    assert compiled.evaluation == "compiled" and autograd.evaluation == "autograd"
    assert (compiled.getAmbientDimension(), compiled.getCoDimension()) == (3, 1)
    assert_fast_path_equals_autograd(sphere_model, compiled)


def test_compiled_equals_autograd_from_compiled_evaluator(sphere_model):
    model = as_model(EvaluatorSphere, sphere_model)
    constraint = lc.LearnedConstraint(model)
    assert constraint.evaluation == "compiled"
    assert_fast_path_equals_autograd(model, constraint)


def test_model_without_compiled_path_falls_back_to_autograd_with_warning(sphere_model):
    with pytest.warns(RuntimeWarning, match="falls back to evaluation='autograd'"):
        constraint = lc.LearnedConstraint(as_model(TorchSphere, sphere_model))
    assert constraint.evaluation == "autograd"


def test_jacobian_cache_is_not_stale(compiled, sphere_model):
    x1, x2 = random_points(2, seed=5)
    evaluate(compiled, x1)
    J = np.empty((1, 3), order="F")
    compiled.jacobian(x2, J)
    np.testing.assert_allclose(J, sphere_model.jacobian(x2[None])[0], atol=1e-12)


def test_batched_evaluation_is_the_callbacks_and_the_models(compiled, sphere_model):
    X = random_points(7)
    values, jacobians = compiled.value_and_jacobian(X)
    np.testing.assert_allclose(values, sphere_model.h(X), rtol=0, atol=1e-12)
    np.testing.assert_allclose(jacobians, sphere_model.jacobian(X), rtol=0, atol=1e-12)
    for x, value, jacobian in zip(X, values, jacobians):
        callback_value, callback_jacobian = evaluate(compiled, x)  # the OMPL callbacks' own numbers
        np.testing.assert_array_equal(value, callback_value)
        np.testing.assert_array_equal(jacobian, callback_jacobian)
    np.testing.assert_array_equal(compiled.h(X), values)
    np.testing.assert_array_equal(compiled.jacobians(X), jacobians)
    with pytest.raises(lc.DimensionMismatch, match=r"shape \(N, 3\)"):
        compiled.value_and_jacobian(X[:, :2])
    X[2, 1] = np.nan  # a diverged batch row: NaN out, the other rows as before
    nan_values, nan_jacobians = compiled.value_and_jacobian(X)
    assert np.isnan(nan_values[2]).all() and np.isnan(nan_jacobians[2]).all()
    np.testing.assert_array_equal(np.delete(nan_values, 2, axis=0), np.delete(values, 2, axis=0))


def test_batched_evaluation_by_autograd_is_the_models(autograd, sphere_model):
    X = random_points(5)
    X[3, 0] = np.inf
    values, jacobians = autograd.value_and_jacobian(X)
    assert np.isnan(values[3]).all() and np.isnan(jacobians[3]).all()
    finite = [0, 1, 2, 4]
    np.testing.assert_allclose(values[finite], sphere_model.h(X[finite]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(jacobians[finite], sphere_model.jacobian(X[finite]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("which", ["compiled", "autograd"])
def test_project_lands_on_the_learned_zero_set(which, compiled, autograd, sphere_model):
    constraint = {"compiled": compiled, "autograd": autograd}[which]
    successes = 0
    for x in random_points(30, seed=2):
        if np.linalg.norm(x) < 0.3:
            continue
        result = constraint.project(x)
        assert type(result) is bool
        if result:
            successes += 1
            assert abs(sphere_model.h(x[None])[0, 0]) < constraint.getTolerance()
    assert successes >= 25


def test_project_override_matches_ompls_own_newton(sphere_model, compiled):
    ompl_newton = lc.LearnedConstraint(sphere_model, project_override=False)
    assert ompl_newton.project.__self__ is ompl_newton
    for x in random_points(10, seed=3):
        ours, theirs = x.copy(), x.copy()
        assert compiled.project(ours) == ompl_newton.project(theirs)
        np.testing.assert_allclose(ours, theirs, atol=1e-9)


@pytest.mark.parametrize("which", ["compiled", "autograd"])
def test_project_converges_from_far_outside_the_training_data(which, compiled, autograd, sphere_model):
    """Where the learned h flattens out, full Newton steps overshoot; halved steps still converge."""
    constraint = {"compiled": compiled, "autograd": autograd}[which]
    for x in np.array([[2.0, 2.0, 2.0], [-1.9, 0.3, 1.8], [0.1, -2.0, -1.9]]):
        assert constraint.project(x) is True
        assert abs(sphere_model.h(x[None])[0, 0]) < constraint.getTolerance()
        assert np.all(np.abs(x) < 2.0)


@pytest.mark.parametrize("which", ["compiled", "autograd"])
def test_model_project_and_the_constraint_land_at_the_same_points(which, compiled, autograd, sphere_model):
    """One Newton projection: the model's batched ``project`` (numpy, the model's torch h) and the OMPL
    constraint's (numba kernels, or the batched routine on the torch h one point at a time)."""
    constraint = {"compiled": compiled, "autograd": autograd}[which]
    X = random_points(60, seed=9) * 1.3
    X[:4] = [[0.0, 0.0, 0.0], [30.0, 0.0, 0.0], [0.0, 1e-3, 0.0], [-8.0, 9.0, 7.0]]
    limits = {"tol": constraint.getTolerance(), "max_iter": constraint.getMaxIterations()}
    landed, converged = sphere_model.project(X, bounds=None, **limits)
    for start, model_landing, model_converged in zip(X, landed, converged):
        x = start.copy()
        assert constraint.project(x) is bool(model_converged)
        if model_converged:
            np.testing.assert_allclose(x, model_landing, rtol=0, atol=1e-12)
        else:  # walked through the flat far field, where rounding differences of h grow
            np.testing.assert_allclose(x, model_landing, rtol=1e-3)
    assert 40 <= converged.sum() < len(X)


def test_project_accepts_an_ompl_state(compiled):
    space, si = lc.constrained_state_space([-2] * 3, [2] * 3, compiled)
    state = si.allocState()
    state.copy([0.1, 0.2, 1.4])
    result = compiled.project(state)
    assert result is True
    q = np.array([state[i] for i in range(3)])
    assert abs(compiled.h(q[None])[0, 0]) < compiled.getTolerance()
    assert compiled.isSatisfied(state) is True


def test_tolerance_and_iterations_reach_ompl(sphere_model):
    constraint = lc.LearnedConstraint(sphere_model, tolerance=1e-9, max_iterations=7)
    assert constraint.getTolerance() == 1e-9 and constraint.getMaxIterations() == 7
    x = np.array([0.3, -0.2, 1.2])
    assert constraint.project(x) is True
    assert abs(sphere_model.h(x[None])[0, 0]) < 1e-9


def test_nan_state_raises(compiled, autograd):
    nan_state = np.array([0.0, np.nan, 1.0])
    for constraint in (compiled, autograd):
        with pytest.raises(lc.InvalidData, match="state with NaN or inf"):
            constraint.function(nan_state, np.empty(1))
        with pytest.raises(lc.InvalidData, match="state with NaN or inf"):
            constraint.jacobian(nan_state, np.empty((1, 3), order="F"))
        with pytest.raises(lc.InvalidData, match="state with NaN or inf"):
            constraint.project(nan_state.copy())


def test_nan_state_raises_through_ompl(compiled):
    space, si = lc.constrained_state_space([-2] * 3, [2] * 3, compiled)
    state = si.allocState()
    state.copy([0.0, float("nan"), 1.0])
    with pytest.raises(lc.InvalidData, match="NaN"):
        compiled.project(state)


def test_dimension_mismatch_raises(compiled):
    with pytest.raises(lc.DimensionMismatch, match="Model was trained with d=3 but the state space has d=4"):
        lc.constrained_state_space([-2] * 4, [2] * 4, compiled)
    with pytest.raises(lc.DimensionMismatch, match=r"trained with d=3 \(l=1\), but got a state of shape \(4,\)"):
        compiled.function(np.zeros(4), np.empty(1))
    with pytest.raises(lc.DimensionMismatch, match="output of shape"):
        compiled.jacobian(np.zeros(3), np.empty((1, 4), order="F"))
    with pytest.raises(lc.DimensionMismatch, match="has d=3 but the state space has d=2"):
        lc.constrained_state_space([-1, -1], [1, 1], Plane())


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"evaluation": "jit"}, lc.UnknownName, "Unknown evaluation 'jit'. Available: autograd, compiled"),
        ({"tolerance": 0.0}, lc.InvalidOption, "tolerance must be a finite number > 0"),
        ({"max_iterations": 0}, lc.InvalidOption, "max_iterations must be an integer >= 1"),
    ],
)
def test_bad_options_raise(sphere_model, kwargs, error, match):
    with pytest.raises(error, match=match):
        lc.LearnedConstraint(sphere_model, **kwargs)


def test_unfitted_or_foreign_model_raises():
    with pytest.raises(lc.NotFitted, match="not fitted"):
        lc.LearnedConstraint(LayersSphere())
    with pytest.raises(lc.InvalidOption, match="needs a fitted model"):
        lc.LearnedConstraint(object())


def test_space_helper_rejects_bad_kind_bounds_and_anchors(compiled):
    with pytest.raises(lc.UnknownName, match="Available: atlas, projected, tangent_bundle"):
        lc.constrained_state_space([-2] * 3, [2] * 3, compiled, kind="chart")
    with pytest.raises(lc.InvalidData, match="lower bound below its upper bound"):
        lc.constrained_state_space([2] * 3, [-2] * 3, compiled)
    with pytest.raises(lc.InvalidData, match="off the manifold"):
        lc.constrained_state_space([-2] * 3, [2] * 3, compiled, kind="atlas", anchors=[[0.0, 0.0, 0.2]])
    with pytest.raises(lc.DimensionMismatch, match=r"anchors\[0\] has shape \(2,\)"):
        lc.constrained_state_space([-2] * 3, [2] * 3, compiled, kind="atlas", anchors=[[0.0, 1.0]])


def solve_on_sphere(constraint, kind):
    """Plan from the learned south pole to the north pole around a band with one gap."""
    start, goal = np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0])
    assert constraint.project(start) and constraint.project(goal)
    space, si = lc.constrained_state_space([-2] * 3, [2] * 3, constraint, kind=kind, anchors=[start, goal])
    assert isinstance(si, ob.TangentBundleSpaceInformation) == (kind == "tangent_bundle")
    setup = og.SimpleSetup(si)
    setup.setStateValidityChecker(lambda s: bool(abs(s[2]) > 0.1 or abs(np.arctan2(s[1], s[0])) < 0.3))
    start_state, goal_state = si.allocState(), si.allocState()
    start_state.copy(start.tolist())
    goal_state.copy(goal.tolist())
    setup.setStartAndGoalStates(start_state, goal_state, 1e-3)
    planner = og.RRTConnect(si)
    if kind != "projected":
        planner.setRange(space.getRho_s())
    setup.setPlanner(planner)
    status = setup.solve(10.0)
    solved = bool(status == ob.PlannerStatus.EXACT_SOLUTION)
    path = setup.getSolutionPath()
    path.interpolate()
    points = np.array([[path.getState(i)[j] for j in range(3)] for i in range(path.getStateCount())])
    return solved, points


@pytest.mark.parametrize("kind", ["projected", "atlas", "tangent_bundle"])
def test_solves_with_every_constrained_state_space(kind, compiled, sphere_model):
    solved, points = solve_on_sphere(compiled, kind)
    assert solved
    assert len(points) > 10
    learned_violation = np.abs(sphere_model.h(points)).max()
    assert learned_violation < (2e-4 if kind == "projected" else 2e-3)
    assert np.abs(np.linalg.norm(points, axis=1) - 1.0).max() < 0.15  # the fit of the sphere itself
    crossing = points[np.abs(points[:, 2]) < 0.1]
    assert (np.abs(np.arctan2(crossing[:, 1], crossing[:, 0])) < 0.3).all()


def test_works_inside_a_stacked_constraint(compiled, sphere_model):
    plane = Plane((0.0, 0.0, 1.0), 0.0)
    stacked = StackedConstraint([compiled, plane])
    x = np.array([0.6, 0.5, 0.2])
    h, J = np.empty(2), np.empty((2, 3), order="F")
    stacked.function(x, h)
    stacked.jacobian(x, J)
    np.testing.assert_allclose(h, [sphere_model.h(x[None])[0, 0], 0.2], atol=1e-12)
    np.testing.assert_allclose(J[0], sphere_model.jacobian(x[None])[0, 0], atol=1e-12)
    np.testing.assert_allclose(J[1], [0.0, 0.0, 1.0], atol=1e-12)
    assert stacked.project(x) is True  # OMPL's Newton over both rows: the learned circle
    assert abs(x[2]) < 1e-4 and abs(sphere_model.h(x[None])[0, 0]) < 1e-4


def test_the_constraint_meets_the_planners_protocol(compiled, sphere_model):
    assert isinstance(compiled, BatchedConstraint) and isinstance(compiled, DataSupport)
    X = random_points(30)
    projected, converged = compiled.project_points(X)
    assert converged.sum() >= 20
    assert np.abs(sphere_model.h(projected[converged])).max() <= 1e-8
    # A model that knows no training data is trusted everywhere.
    assert not isinstance(sphere_model, TrainingDataModel)
    assert compiled.near_data(X).all() and compiled.toward_data(X) is X and compiled.distance_to_data(X[0]) is None


def test_the_model_protocols_choose_the_compiled_path():
    assert isinstance(LayersSphere(), TanhMLPModel) and not isinstance(LayersSphere(), EvaluatorModel)
    assert isinstance(EvaluatorSphere(), EvaluatorModel) and not isinstance(EvaluatorSphere(), TanhMLPModel)


@pytest.fixture(scope="module")
def ecomann(shared_model):
    """ECoMaNN(refinement_iterations=0, epochs=3, seed=0) on 2000 unit-sphere points (tests/conftest.py)."""
    return shared_model("sphere_ecomann")


def test_ecomann_compiled_equals_autograd_and_projects(ecomann):
    constraint = lc.LearnedConstraint(ecomann)
    assert constraint.evaluation == "compiled"
    assert_fast_path_equals_autograd(ecomann, constraint)
    landed = [x for x in random_points(20, seed=4) if np.linalg.norm(x) > 0.5 and constraint.project(x)]
    assert len(landed) >= 12
    assert np.abs(ecomann.h(np.array(landed))).max() < constraint.getTolerance()


def test_documented_snippet_plans_from_a_saved_model(ecomann, tmp_path):
    path = tmp_path / "sphere.npz"
    ecomann.save(path)
    docstring = constraint_module.__doc__
    block = docstring.split("solved path::\n\n")[1].split("\n\n")[0]
    namespace = {"lc": lc, "np": np, "ob": ob, "og": og}
    exec(textwrap.dedent(block).replace('"sphere.npz"', repr(str(path))), namespace)
    assert namespace["solved"].asString() == "Exact solution"


@pytest.fixture(scope="module")
def cap_model(shared_model):
    """ECoMaNN taught only the cap z > 0.3 of the unit sphere: beyond it h is an extrapolation (tests/conftest.py)."""
    return shared_model("cap_ecomann")


def test_a_projection_that_lands_outside_the_bounds_is_retried_near_the_data(cap_model):
    lower, upper = np.array([-1.5, -1.5, -0.2]), np.array([1.5, 1.5, 1.5])
    bounded = lc.LearnedConstraint(cap_model)
    bounded.set_bounds(lower, upper)
    for start in ([0.0, 0.0, -2.0], [0.0, 0.0, -0.5], [1.0, 1.0, -1.0]):
        plain = np.array(start)
        assert lc.LearnedConstraint(cap_model).project(plain) is True
        assert plain[2] < lower[2]  # the learned zero set below the data, outside the box
        x = np.array(start)
        assert bounded.project(x) is True
        assert ((x >= lower) & (x <= upper)).all()
        assert np.linalg.norm(cap_model.h(x[None])) <= bounded.getTolerance()
        assert abs(np.linalg.norm(x) - 1.0) < 0.05  # on the sphere, near the cap


def test_the_state_space_helper_gives_the_constraint_its_bounds(cap_model):
    constraint = lc.LearnedConstraint(cap_model)
    lc.constrained_state_space([-1.5, -1.5, -0.2], [1.5, 1.5, 1.5], constraint)
    x = np.array([0.0, 0.0, -2.0])
    assert constraint.project(x) is True and x[2] >= -0.2
    with pytest.raises(lc.DimensionMismatch, match="do not fit this constraint's d=3"):
        constraint.set_bounds(np.zeros(2), np.ones(2))


def test_an_ecomann_tells_the_constraint_where_its_data_lie(ecomann):
    assert isinstance(ecomann, TrainingDataModel) and isinstance(ecomann, TanhMLPModel)
    constraint = lc.LearnedConstraint(ecomann)
    far = np.array([0.0, 0.0, 3.0])
    distance, radius = constraint.distance_to_data(far)
    assert distance == pytest.approx(np.linalg.norm(ecomann.samples_ - far, axis=1).min())
    assert distance > radius
    assert constraint.near_data(np.array([far, ecomann.samples_[0]])).tolist() == [False, True]
