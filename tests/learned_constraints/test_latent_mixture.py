"""The Gaussian mixture a VAE generates from: fitting, choosing K, sampling, checkpoint arrays."""

import numpy as np
import pytest

import learned_constraints as lc
from learned_constraints.vae.latent_mixture import LatentMixture


def two_clusters(n, seed=0):
    """Codes in two tight clusters at (-3, 0) and (3, 0), a quarter and three quarters of them."""
    rng = np.random.default_rng(seed)
    left = rng.random(n) < 0.25
    centres = np.where(left[:, None], [-3.0, 0.0], [3.0, 0.0])
    return centres + 0.1 * rng.standard_normal((n, 2))


def test_fit_recovers_two_clusters():
    mixture = LatentMixture.fit(two_clusters(2000), n_components=2, seed=0)
    order = np.argsort(mixture.means[:, 0])
    np.testing.assert_allclose(mixture.weights[order], [0.25, 0.75], atol=0.03)
    np.testing.assert_allclose(mixture.means[order], [[-3.0, 0.0], [3.0, 0.0]], atol=0.02)
    np.testing.assert_allclose(mixture.covariances[order], np.broadcast_to(0.01 * np.eye(2), (2, 2, 2)), atol=0.002)


def test_held_out_likelihood_chooses_more_components_for_clusters_than_for_one_gaussian():
    gaussian = np.random.default_rng(1).standard_normal((2000, 2))
    assert LatentMixture.fit(gaussian, seed=0).n_components == 1
    assert LatentMixture.fit(two_clusters(2000), seed=0).n_components > 1


def test_samples_come_from_the_clusters_and_repeat_by_seed():
    mixture = LatentMixture.fit(two_clusters(2000), n_components=2, seed=0)
    draws = mixture.sample(4000, np.random.default_rng(3))
    assert draws.shape == (4000, 2)
    distance_to_centre = np.abs(np.abs(draws[:, 0]) - 3.0)
    assert np.mean(distance_to_centre < 0.5) > 0.999  # none in the gap between the clusters
    assert abs(np.mean(draws[:, 0] < 0) - 0.25) < 0.03
    np.testing.assert_array_equal(draws, mixture.sample(4000, np.random.default_rng(3)))


def test_checkpoint_round_trip():
    mixture = LatentMixture.fit(two_clusters(500), n_components=3, seed=0)
    meta, arrays = mixture.to_checkpoint()
    assert meta == {} and set(arrays) == {"weights", "means", "covariances"}
    with pytest.raises(ValueError, match="has no covariances"):
        LatentMixture.from_checkpoint(meta, {"weights": arrays["weights"], "means": arrays["means"]})
    again = LatentMixture.from_checkpoint(meta, arrays)
    np.testing.assert_array_equal(
        again.sample(50, np.random.default_rng(0)), mixture.sample(50, np.random.default_rng(0))
    )


@pytest.mark.parametrize("n_components", [0, -2, 1.5, True])
def test_bad_number_of_components_raises(n_components):
    with pytest.raises(lc.InvalidOption, match="mixture_components must be an integer >= 1 or None"):
        LatentMixture.fit(two_clusters(100), n_components=n_components)


def test_more_components_than_codes_raises():
    with pytest.raises(lc.InvalidOption, match="mixture_components=101 exceeds the 100 training points"):
        LatentMixture.fit(two_clusters(100), n_components=101)


def test_inconsistent_parameters_are_refused():
    with pytest.raises(ValueError, match=r"weights \(K,\), means \(K, m\) and covariances \(K, m, m\)"):
        LatentMixture(np.ones(2) / 2, np.zeros((3, 2)), np.broadcast_to(np.eye(2), (2, 2, 2)))
    with pytest.raises(ValueError, match="must be finite, >= 0 and sum to 1"):
        LatentMixture(np.array([0.5, 0.6]), np.zeros((2, 2)), np.broadcast_to(np.eye(2), (2, 2, 2)))
    with pytest.raises(np.linalg.LinAlgError):
        LatentMixture(np.ones(1), np.zeros((1, 2)), -np.eye(2)[None])
