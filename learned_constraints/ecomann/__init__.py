"""ECoMaNN: an equality constraint h(q) = 0 learned from on-manifold samples only.

The estimator (:mod:`.estimator`) first tries an affine h in its inputs (:mod:`.affine_fit`); otherwise
it trains a tanh network on the samples' local geometry: local PCA (:mod:`.local_pca`), consistently
oriented normals (:mod:`.normal_alignment`), off-manifold copies along them (:mod:`.augmentation`),
the ECoMaNN loss (:mod:`.losses`) and a refinement of the zero set onto the samples
(:mod:`.zero_set_refinement`).
"""

from .estimator import ECoMaNN

__all__ = ["ECoMaNN"]
