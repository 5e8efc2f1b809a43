"""Local PCA: tangent and normal bases of a sampled manifold, and its number of constraints.

For every sample the K nearest other samples (scipy's cKDTree) and the sample itself form a local
neighbourhood; the eigenvectors of its mean-centred covariance split into a tangent basis (the
d - l largest eigenvalues) and a normal basis (the l smallest). Everything is one batched
eigendecomposition, no Python loop over points.

The number of constraints l is estimated from the eigenvalue spectra: for each candidate tangent
dimension m the score is the median over points of log(lambda_m / lambda_{m+1}) (the gap between
the m-th and (m+1)-th largest eigenvalue, on a log scale so that it does not depend on the data's
units or on anisotropy inside the tangent space; variances below 1e-4 of the largest are raised to
that floor, so exact zeros do not dominate); the best-scoring m gives l = d - m. The authors
took the mode of per-point argmax gaps of the raw eigenvalues, a vote on which the points of
higher-dimensional data split (``codim_votes_`` shows it); the median log-gap uses every point's
whole spectrum.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from ..exceptions import InvalidData, InvalidOption
from ..validation import check_samples

# Directions whose spread (standard deviation) in a neighbourhood is below 1 % of the largest are
# flat at the data's resolution: their variances are raised to this floor before taking log-gaps, so
# that exactly-zero variances (a circle sampled exactly in z = 0) do not outvote curvature.
_RELATIVE_VARIANCE_FLOOR = 1e-4


def default_n_neighbors(ambient_dim: int) -> int:
    """K used when none is given: ``max(10, 2 d)``.

    A neighbourhood must hold clearly more points than the tangent dimension (< d) for its
    covariance to show which directions are flat, but every extra neighbour widens it, and
    curvature then leaks into the normal eigenvalues (their share grows like r^4 against the
    tangent spread's r^2), so the margin of the codim estimate (``gap_scores_``) shrinks as K
    grows, until the wrong l wins. K = 2 d grows linearly with d; the authors' K = 2 * 2^d (128 for
    d = 6, 4096 for d = 11) makes the neighbourhood span most of the data.

    Args:
        ambient_dim: d, the ambient dimension.

    Returns:
        The number of neighbours K.
    """
    return max(10, 2 * int(ambient_dim))


class LocalPCA:
    """Tangent and normal bases from a PCA of every sample's K nearest neighbours.

    Args:
        n_neighbors: K, neighbours per point (the point itself is added). ``None``:
            :func:`default_n_neighbors` (``max(10, 2 d)``).
        codim: l, the number of constraints. ``None``: estimated from the eigenvalue gaps.

    Attributes:
        n_neighbors_: K used.
        codim_: l used (given or estimated).
        tangent_dim_: d - l.
        eigenvalues_: Local covariance eigenvalues, decreasing, shape (N, d).
        eigenvectors_: Matching unit eigenvectors as columns, shape (N, d, d).
        tangent_bases_: Shape (N, d, d - l).
        normal_bases_: Shape (N, d, l).
        neighbor_indices_: The K neighbours of each point (self excluded), shape (N, K).
        neighbor_distances_: Their distances, increasing, shape (N, K).
        gap_scores_: Median log eigenvalue gap for tangent dimension m = 1 .. d-1, shape (d-1,).
        codim_votes_: Fraction of points whose own largest log-gap gives l = 1 .. d-1, shape (d-1,).
    """

    def __init__(self, n_neighbors: int | None = None, codim: int | None = None) -> None:
        self.n_neighbors = n_neighbors
        self.codim = codim

    def fit(self, X: npt.ArrayLike) -> LocalPCA:
        """Compute the neighbourhoods, local bases and l.

        Args:
            X: Samples on the manifold, shape (N, d).

        Returns:
            self.

        Raises:
            InvalidData: NaN/inf, not 2-D, d < 2, or fewer than K + 1 points.
            InvalidOption: ``n_neighbors`` < 2, or ``codim`` not in 1 .. d-1.
        """
        X = check_samples(X)
        n_points, ambient_dim = X.shape
        if ambient_dim < 2:
            raise InvalidData(f"X has d={ambient_dim}; a manifold with constraints needs d >= 2.")
        n_neighbors = default_n_neighbors(ambient_dim) if self.n_neighbors is None else self.n_neighbors
        if not isinstance(n_neighbors, (int, np.integer)) or n_neighbors < 2:
            raise InvalidOption(f"n_neighbors must be an integer >= 2, got {n_neighbors!r}.")
        n_neighbors = int(n_neighbors)
        check_codim(self.codim, ambient_dim)
        if n_points < n_neighbors + 1:
            raise InvalidData(
                f"X has {n_points} points, but local PCA with K={n_neighbors} neighbours needs at least "
                f"{n_neighbors + 1}. Provide more samples or lower n_neighbors."
            )
        distances, indices = cKDTree(X).query(X, k=n_neighbors + 1)
        # Drop each point from its own list (not necessarily first when it has duplicates); where
        # the point is missing among exact duplicates, drop the farthest instead.
        is_self = indices == np.arange(n_points)[:, None]
        is_self[~is_self.any(axis=1), -1] = True
        is_self &= np.cumsum(is_self, axis=1) == 1
        keep = ~is_self
        self.neighbor_indices_ = indices[keep].reshape(n_points, n_neighbors)
        self.neighbor_distances_ = distances[keep].reshape(n_points, n_neighbors)

        neighbourhoods = X[np.concatenate([np.arange(n_points)[:, None], self.neighbor_indices_], axis=1)]
        centred = neighbourhoods - neighbourhoods.mean(axis=1, keepdims=True)  # (N, K+1, d)
        covariances = np.einsum("nki,nkj->nij", centred, centred) / n_neighbors
        eigenvalues, eigenvectors = np.linalg.eigh(covariances)  # increasing
        self.eigenvalues_ = np.maximum(eigenvalues[:, ::-1], 0.0)
        self.eigenvectors_ = eigenvectors[:, :, ::-1]

        floor = _RELATIVE_VARIANCE_FLOOR * np.maximum(self.eigenvalues_[:, :1], 1e-300)
        log_spectrum = np.log(np.maximum(self.eigenvalues_, floor))
        log_gaps = log_spectrum[:, :-1] - log_spectrum[:, 1:]  # (N, d-1); column m-1: tangent dim m
        self.gap_scores_ = np.median(log_gaps, axis=0)
        votes = np.bincount(ambient_dim - 1 - np.argmax(log_gaps, axis=1), minlength=ambient_dim)[1:]
        self.codim_votes_ = votes / n_points
        if self.codim is None:
            self.codim_ = int(ambient_dim - 1 - np.argmax(self.gap_scores_))
        else:
            self.codim_ = int(self.codim)
        self.tangent_dim_ = ambient_dim - self.codim_
        self.n_neighbors_ = n_neighbors
        self.tangent_bases_ = np.ascontiguousarray(self.eigenvectors_[:, :, : self.tangent_dim_])
        self.normal_bases_ = np.ascontiguousarray(self.eigenvectors_[:, :, self.tangent_dim_ :])
        return self

    @property
    def tangent_scale_(self) -> float:
        """sqrt of the mean tangent-space eigenvalue: the typical neighbourhood spread [data units]."""
        return float(np.sqrt(self.eigenvalues_[:, : self.tangent_dim_].mean()))


FEATURE_VARIANCE_FLOOR = 1e-6
"""In :func:`feature_normal_bases`, a direction of the features weighs 1 / (its local variance +
this share of the largest): the directions the data leave (almost) constant dominate."""


def feature_normal_bases(
    features: np.ndarray, feature_jacobians: np.ndarray, neighbor_indices: np.ndarray, codim: int
) -> tuple[np.ndarray, np.ndarray]:
    """Normal and tangent bases in x from the variation of features phi(x) over each neighbourhood.

    Where the constraint is a function of phi (a gripper's pose), the directions of phi that the
    samples near x_i leave constant are the constraint's; pulled back through dphi/dx they span
    the normal space at x_i. Each direction u_k of the local feature covariance (eigenvalue s_k)
    weighs 1 / (s_k + floor) (:data:`FEATURE_VARIANCE_FLOOR`), and the normals are the top ``codim``
    right singular vectors of W^(1/2) dphi/dx. Directions of phi that no motion of x reaches
    (orthogonal to the image of dphi/dx) drop out by themselves. Exact, to first order, for a
    constraint linear in phi, where local PCA in x errs by the manifold's curvature.

    Args:
        features: phi at the samples, shape (N, n).
        feature_jacobians: dphi/dx at the samples, shape (N, n, d).
        neighbor_indices: The K neighbours of each sample, shape (N, K).
        codim: l, the number of constraints.

    Returns:
        ``(normal_bases (N, d, l), tangent_bases (N, d, d - l))``, orthonormal columns.
    """
    differences = features[neighbor_indices] - features[:, None, :]  # (N, K, n)
    covariance = differences.transpose(0, 2, 1) @ differences / neighbor_indices.shape[1]
    variances, directions = np.linalg.eigh(covariance)
    floor = FEATURE_VARIANCE_FLOOR * variances[:, -1:]
    weighted = (directions / np.sqrt(variances.clip(min=0.0) + floor)[:, None, :]).transpose(0, 2, 1)
    _, _, right = np.linalg.svd(weighted @ feature_jacobians)  # rows of right: strongest first
    bases = right.transpose(0, 2, 1)
    return np.ascontiguousarray(bases[:, :, :codim]), np.ascontiguousarray(bases[:, :, codim:])


def check_codim(codim: int | None, ambient_dim: int) -> None:
    """Raise unless ``codim`` is None or an integer in 1 .. d-1.

    Raises:
        InvalidOption: ``codim`` out of range or not an integer.
    """
    if codim is None:
        return
    if not isinstance(codim, (int, np.integer)) or isinstance(codim, bool):
        raise InvalidOption(f"codim must be an integer or None, got {codim!r}.")
    if not 1 <= codim < ambient_dim:
        raise InvalidOption(
            f"codim={codim} is out of range for d={ambient_dim}: the number of constraints l must satisfy "
            f"1 <= l <= d-1 = {ambient_dim - 1}. Pass codim=None to estimate it."
        )
