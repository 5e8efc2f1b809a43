"""A Gaussian mixture fitted to a VAE's latent codes, the density its generator samples from.

A VAE trained on manifold data leaves the prior N(0, I) and the aggregate posterior (where the
data's codes are) apart: draws from the prior land in holes between the codes and decode off the
manifold. Fitting a density to the codes after training and sampling from it instead ("ex-post
density estimation", Ghosh et al., ICLR 2020) removes most of that error. The mixture is fitted by
scikit-learn's ``GaussianMixture`` (full covariances, k-means initialisation); the number of
components is chosen by the log-likelihood of held-out codes. Sampling needs only numpy, so a
saved model generates without scikit-learn's fitting code.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidOption

COMPONENT_CANDIDATES = (1, 4, 16, 64, 256)
"""Numbers of components tried when none is given; only those with at least
``MIN_CODES_PER_COMPONENT`` training codes each."""
MIN_CODES_PER_COMPONENT = 5
HELD_OUT_FRACTION = 0.15
"""Share of the codes scored to choose the number of components."""
COVARIANCE_FLOOR = 1e-6
"""Added to every covariance's diagonal (scikit-learn's ``reg_covar``): codes of a deterministic
encoder can lie on a lower-dimensional set, where a full covariance would be singular."""


def check_component_count(n_components: object, n_points: int | None = None) -> None:
    """Raise InvalidOption unless ``n_components`` is None or an integer in 1..``n_points``."""
    if n_components is None:
        return
    if isinstance(n_components, bool) or not isinstance(n_components, (int, np.integer)) or n_components < 1:
        raise InvalidOption(f"mixture_components must be an integer >= 1 or None, got {n_components!r}.")
    if n_points is not None and n_components > n_points:
        raise InvalidOption(
            f"mixture_components={n_components} exceeds the {n_points} training points; use at most {n_points}."
        )


@dataclass(frozen=True, eq=False)
class LatentMixture:
    """A Gaussian mixture over R^m.

    Attributes:
        weights: Component weights, shape (K,), summing to 1.
        means: Component means, shape (K, m).
        covariances: Component covariances, shape (K, m, m), symmetric positive definite.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray

    def __post_init__(self) -> None:
        weights, means, covariances = (
            np.asarray(a, dtype=np.float64) for a in (self.weights, self.means, self.covariances)
        )
        k = weights.shape[0] if weights.ndim == 1 else -1
        if k < 1 or means.ndim != 2 or means.shape[0] != k or covariances.shape != (k, means.shape[1], means.shape[1]):
            raise ValueError(
                f"a latent mixture needs weights (K,), means (K, m) and covariances (K, m, m); got "
                f"{weights.shape}, {means.shape} and {covariances.shape}"
            )
        if not (np.all(np.isfinite(weights)) and np.all(weights >= 0) and abs(weights.sum() - 1.0) < 1e-6):
            raise ValueError("the latent mixture's weights must be finite, >= 0 and sum to 1")
        object.__setattr__(self, "weights", weights / weights.sum())
        object.__setattr__(self, "means", means)
        object.__setattr__(self, "covariances", covariances)
        # Raises numpy.linalg.LinAlgError for a covariance that is not positive definite.
        object.__setattr__(self, "_factors", np.linalg.cholesky(covariances))

    @property
    def n_components(self) -> int:
        """K, the number of mixture components."""
        return int(self.weights.shape[0])

    @classmethod
    def fit(cls, codes: np.ndarray, n_components: int | None = None, seed: int = 0) -> LatentMixture:
        """Fit a mixture to latent codes.

        Args:
            codes: Encoder means of the training data, shape (N, m), N >= 2.
            n_components: K; ``None`` tries ``COMPONENT_CANDIDATES`` (those with at least 5
                codes per component) on 85 % of the codes and keeps the one that gives the other
                15 % the highest mean log-likelihood.
            seed: Seeds the held-out split and the k-means initialisation.

        Returns:
            The fitted mixture.

        Raises:
            InvalidOption: ``n_components`` is not an integer >= 1 or exceeds N.
        """
        from sklearn.mixture import GaussianMixture

        codes = np.asarray(codes, dtype=np.float64)
        check_component_count(n_components, len(codes))
        if n_components is not None:
            candidates: Sequence[int] = (int(n_components),)
            train, held_out = codes, None
        else:
            order = np.random.default_rng(seed).permutation(len(codes))
            n_held_out = max(1, int(round(HELD_OUT_FRACTION * len(codes))))
            train, held_out = codes[order[n_held_out:]], codes[order[:n_held_out]]
            candidates = [k for k in COMPONENT_CANDIDATES if k * MIN_CODES_PER_COMPONENT <= len(train)] or [1]
        best, best_score = None, -np.inf
        for k in candidates:
            mixture = GaussianMixture(k, covariance_type="full", reg_covar=COVARIANCE_FLOOR, random_state=seed).fit(
                train
            )
            score = mixture.score(held_out) if held_out is not None else 0.0
            if best is None or score > best_score:
                best, best_score = mixture, score
        return cls(best.weights_, best.means_, best.covariances_)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` draws, shape (n, m)."""
        component = rng.choice(self.n_components, size=n, p=self.weights)
        noise = rng.standard_normal((n, self.means.shape[1]))
        return self.means[component] + np.einsum("nij,nj->ni", self._factors[component], noise)

    def to_checkpoint(self) -> tuple[dict, dict[str, np.ndarray]]:
        """No metadata, and the parameters as the arrays ``weights``, ``means`` and ``covariances``."""
        return {}, {"weights": self.weights, "means": self.means, "covariances": self.covariances}

    @classmethod
    def from_checkpoint(cls, meta: dict, arrays: dict[str, np.ndarray]) -> LatentMixture:
        """Inverse of :meth:`to_checkpoint`.

        Raises:
            ValueError: An array is missing or malformed.
        """
        missing = sorted({"weights", "means", "covariances"} - set(arrays))
        if missing:
            raise ValueError(f"the latent mixture has no {', '.join(missing)}")
        return cls(arrays["weights"], arrays["means"], arrays["covariances"])
