"""The variational autoencoder baseline: a generator of manifold points, and an equality constraint.

The estimator (:mod:`.estimator`) samples its latent codes from a Gaussian mixture
(:mod:`.latent_mixture`); :mod:`.evaluation` holds the paper's VAE statistics.
"""

from .estimator import VAE

__all__ = ["VAE"]
