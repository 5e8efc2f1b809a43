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
