"""Projection-success protocol, checked with an exact learned manifold (the sphere in torch)."""

import numpy as np
import pytest
import torch

from learned_constraints import DimensionMismatch, InvalidOption, LearnedManifold
from learned_constraints.evaluation import evaluate_projection, sample_bounding_box
from problems.analytic import Sphere


class ExactSphere(LearnedManifold):
    """h(q) = ||q|| - 1 written in torch: a LearnedManifold whose answer is known."""

    def __init__(self):
        self.ambient_dim_, self.codim_ = 3, 1

    def _h_torch(self, Q):
        return torch.linalg.vector_norm(Q, dim=1, keepdim=True) - 1.0


def sphere_points(n, seed=0):
    x = np.random.default_rng(seed).normal(size=(n, 3))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def test_an_exact_model_succeeds_everywhere():
    X = sphere_points(500)
    report = evaluate_projection(ExactSphere(), X, Sphere(), n_probes=200, seed=1)
    assert report.success_fraction == 1.0 and report.converged_fraction == 1.0
    assert report.median_true_error < 1e-5
    assert report.learned_h_mean < 1e-12 and report.learned_h_std < 1e-12
    assert report.to_dict()["n_probes"] == 200


def test_a_wrong_ground_truth_gives_no_success():
    report = evaluate_projection(ExactSphere(), sphere_points(500), Sphere(radius=1.5), n_probes=100)
    assert report.success_fraction == 0.0 and report.median_true_error is None


def test_without_ground_truth_only_learned_statistics():
    report = evaluate_projection(ExactSphere(), 1.1 * sphere_points(500), None, n_probes=50)
    assert report.success_fraction is None and report.median_true_error is None
    assert report.learned_h_mean == pytest.approx(0.1)


def test_probes_are_seeded_and_inside_the_box():
    X = np.random.default_rng(0).uniform([-1, 0, 2], [1, 3, 2.5], size=(100, 3))
    probes = sample_bounding_box(X, 1000, seed=3)
    assert np.all(probes >= X.min(0)) and np.all(probes <= X.max(0))
    np.testing.assert_array_equal(probes, sample_bounding_box(X, 1000, seed=3))


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"n_probes": 0}, InvalidOption, "n_probes must be"),
        ({"threshold": 0.0}, InvalidOption, "threshold must be > 0"),
        ({"X": np.zeros((10, 4))}, DimensionMismatch, "d=4"),
    ],
)
def test_bad_arguments_are_refused(kwargs, error, match):
    arguments = {"X": sphere_points(50), **kwargs}
    with pytest.raises(error, match=match):
        evaluate_projection(ExactSphere(), ground_truth=Sphere(), **arguments)


class HOnly:
    """A ground truth that can evaluate h but not project."""

    def h(self, X):
        return Sphere().h(X)


def cap_probes(n_probes, seed):
    """Data on a cap of the unit sphere (z > 0.8), the evaluation's box probes, and which of them
    the radial (true) projection keeps inside the cap's box: ``(X, probes, in_box)``."""
    X = sphere_points(4000, seed=2)
    X = X[X[:, 2] > 0.8]
    probes = sample_bounding_box(X, n_probes, seed=seed)
    radial = probes / np.linalg.norm(probes, axis=1, keepdims=True)
    return X, probes, np.all((radial >= X.min(0)) & (radial <= X.max(0)), axis=1)


def test_success_is_split_by_where_the_true_projection_ends():
    X, _, in_box = cap_probes(300, seed=4)
    report = evaluate_projection(ExactSphere(), X, Sphere(), n_probes=300, seed=4)
    assert 0.05 < in_box.mean() < 0.95
    assert report.true_in_box_fraction == pytest.approx(in_box.mean())
    # The exact model lands on the true sphere from every probe, so it succeeds in both parts.
    assert report.success_fraction_in_box == 1.0 and report.success_fraction_outside_box == 1.0
    assert f"for {100 * in_box.mean():.1f} % of the probes" in report.split_summary()


class PlaneAtZ(LearnedManifold):
    """h(q) = q_z - 0.9: projections move straight down or up onto that plane (in one step)."""

    def __init__(self):
        self.ambient_dim_, self.codim_ = 3, 1

    def _h_torch(self, Q):
        return Q[:, 2:3] - 0.9


def test_the_split_success_counts_each_part_separately():
    # The plane z = 0.9 is within 0.1 of the unit sphere only near the z axis, so which probes
    # succeed is known in closed form, and so is where their radial (true) projections end.
    X, probes, in_box = cap_probes(400, seed=5)
    report = evaluate_projection(PlaneAtZ(), X, Sphere(), n_probes=400, seed=5)
    success = np.abs(np.sqrt((probes[:, :2] ** 2).sum(1) + 0.81) - 1.0) < 0.1
    assert 0.05 < success.mean() < 0.95 and 0.05 < in_box.mean() < 0.95
    assert report.success_fraction == pytest.approx(success.mean())
    assert report.success_fraction_in_box == pytest.approx(success[in_box].mean())
    assert report.success_fraction_outside_box == pytest.approx(success[~in_box].mean())


def test_the_split_is_left_out_when_the_ground_truth_cannot_project():
    report = evaluate_projection(ExactSphere(), sphere_points(200), HOnly(), n_probes=50)
    assert report.success_fraction == 1.0
    assert report.true_in_box_fraction is None and report.success_fraction_in_box is None
    assert report.split_summary() is None
