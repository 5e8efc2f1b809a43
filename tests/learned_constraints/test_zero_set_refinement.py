"""The zero-set refinement: a learned sphere exact to OMPL's tolerance, and OMPL's own conditions met.

The second part poses the conditions of OMPL's ``demos/ConstrainedPlanningSphere.py``
(:mod:`problems.ompl_sphere_demo`): the constraint's default tolerance, the true poles as start and
goal (never projected onto the learned sphere), three slotted walls, RRTConnect, and each of the
projected, atlas and tangent-bundle spaces.
"""

from __future__ import annotations

import numpy as np
import ompl.base as ob
import pytest

import learned_constraints as lc
from learned_constraints.ecomann.zero_set_refinement import refine_zero_set
from problems.ompl_sphere_demo import solve_sphere_demo


def sphere_points(n, seed):
    x = np.random.default_rng(seed).normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def models(shared_model):
    """The same short training without and with the default refinement."""
    trained = shared_model("sphere_ecomann")  # ECoMaNN(epochs=3, refinement_iterations=0, seed=0), tests/conftest.py
    refined = lc.ECoMaNN(epochs=3, progress=False, seed=0).fit(sphere_points(2000, seed=0))
    return trained, refined


def test_the_zero_set_moves_onto_the_manifold_to_within_ompl_tolerance(models):
    trained, refined = models
    held_out = sphere_points(5000, seed=1)
    before = np.linalg.norm(trained.h(held_out), axis=1)
    after = np.linalg.norm(refined.h(held_out), axis=1)
    assert np.median(after) < 2e-5 and np.percentile(after, 99) < 1e-4
    assert np.median(after) < np.median(before) / 20
    report = refined.refinement_
    assert report.iterations == 50 and report.max_after < report.max_before / 20 and not report.interrupted
    assert trained.refinement_ is None


def test_the_levels_around_the_zero_set_are_kept(models):
    trained, refined = models
    points = sphere_points(500, seed=2)
    for radius in (0.5, 0.8, 0.9, 0.95, 1.05, 1.1, 1.2, 1.5):  # ||h|| is about the distance to the sphere
        distance = abs(radius - 1.0)
        errors = [np.median(np.abs(np.linalg.norm(m.h(radius * points), axis=1) - distance)) for m in models]
        assert errors[1] <= 1.3 * errors[0] and errors[1] < 0.15 * distance
    norms = [np.linalg.norm(model.jacobian(points)[:, 0], axis=1) for model in (trained, refined)]
    np.testing.assert_allclose(norms[1], norms[0], rtol=0.1)  # the Jacobian on the manifold as trained


def test_the_report_survives_a_checkpoint(models, tmp_path):
    _, refined = models
    refined.save(tmp_path / "m.npz")
    loaded = lc.load(tmp_path / "m.npz")
    assert loaded.refinement_ == refined.refinement_
    points = sphere_points(100, seed=3)
    np.testing.assert_array_equal(loaded.h(points), refined.h(points))


def test_refinement_is_deterministic_and_zero_iterations_change_nothing(models):
    trained, _ = models
    inputs = (trained.samples_ - trained.input_offset_) / trained.input_scale_
    weights = [w.copy() for layer in trained.network_.numpy_weights() for w in layer]
    report = refine_zero_set(trained.network_, inputs, 0, np.random.default_rng(0))
    assert report.iterations == 0 and report.max_after == report.max_before
    assert all(np.array_equal(a, b) for a, b in zip(weights, (w for l in trained.network_.numpy_weights() for w in l)))


def test_a_negative_iteration_count_is_refused():
    with pytest.raises(lc.InvalidOption, match="refinement_iterations must be an integer >= 0"):
        lc.ECoMaNN(refinement_iterations=-1).fit(sphere_points(50, seed=0))


@pytest.mark.parametrize("space", ["PJ", "AT", "TB"])
def test_ompl_sphere_demo_conditions_solve_exactly_with_the_learned_sphere(models, space):
    _, refined = models
    constraint = lc.LearnedConstraint(refined)
    assert constraint.getTolerance() == ob.CONSTRAINT_PROJECTION_TOLERANCE  # OMPL's default, untouched
    # RRTConnect stops at its first path; the cap only has to outlast a busy machine (10 s did not,
    # for TB at load 4). AT/TB anchor charts at the true poles.
    run = solve_sphere_demo(constraint, space, time_limit=30.0)
    assert run.exact and run.checked
    # On the true sphere too; tangent-bundle states are lazy (on their charts, not projected).
    assert np.abs(np.linalg.norm(run.path, axis=1) - 1.0).max() < (1e-3 if space != "TB" else 0.06)


def test_a_wide_network_refines_its_last_layer_only():
    X = sphere_points(300, seed=4)
    model = lc.ECoMaNN(hidden_sizes=(64, 64, 64), epochs=1, mining_rounds=0, refinement_iterations=0, progress=False)
    model.fit(X)
    before = [w.copy() for layer in model.network_.numpy_weights() for w in layer]
    inputs = (X - model.input_offset_) / model.input_scale_
    report = refine_zero_set(model.network_, inputs, 3, np.random.default_rng(0))
    after = [w for layer in model.network_.numpy_weights() for w in layer]
    assert report.refined_parameters == 64 + 1  # the last layer: with the one before, 4225 > 2000
    assert all(np.array_equal(a, b) for a, b in zip(before[:6], after[:6]))  # the hidden layers as trained
    assert not np.array_equal(before[-2], after[-2])
    assert report.iterations == 3 and report.max_after < report.max_before
