"""The paper's VAE statistics (Experiments A and B) and a coverage check against collapse.

Experiment A scores the VAE's deterministic reconstructions D(E(q)) of the data with the ground
truth, Experiment B scores configurations generated from the prior (100 000 by default); both
report the mean and standard deviation of ||h_true||. For inequality datasets (whose ground truth
``h`` is the violation, zero inside) the share inside the constraint is reported as well.
Low ||h_true|| alone can be had by collapsing onto a small part of the manifold, so the coverage
of the data by the generated samples is measured too.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from ..evaluation import GroundTruth
from ..exceptions import InvalidOption
from ..validation import check_samples
from .estimator import VAE


@dataclass(frozen=True)
class VAEEvaluation:
    """Result of :func:`evaluate_vae`.

    Attributes:
        kind: ``"equality"`` or ``"inequality"``.
        n_data: N, the number of data points reconstructed.
        n_generated: Number of generated configurations.
        reconstruction_mean: Mean ||h_true|| of the reconstructions (Experiment A).
        reconstruction_std: Its standard deviation.
        generated_mean: Mean ||h_true|| of the generated configurations (Experiment B).
        generated_std: Its standard deviation.
        reconstruction_inside: Share of reconstructions inside the constraint (||h_true|| <=
            ``inside_tolerance``); ``None`` for equality datasets.
        generated_inside: The same for the generated configurations.
        range_ratio: Per dimension, the 1st-99th percentile range of the generated samples over
            that of the data, shape (d,) as a tuple; about 1 when the extent is covered.
        coverage: Share of data points whose reconstruction has a generated sample closer than
            ``coverage_radius`` (holes in what the prior reaches; see :func:`coverage_of`).
        coverage_radius: The data's own median nearest-neighbour distance.
        seed: Seed of the prior draws.
    """

    kind: str
    n_data: int
    n_generated: int
    reconstruction_mean: float
    reconstruction_std: float
    generated_mean: float
    generated_std: float
    reconstruction_inside: float | None
    generated_inside: float | None
    range_ratio: tuple[float, ...]
    coverage: float
    coverage_radius: float
    seed: int

    @property
    def collapsed(self) -> bool:
        """True when the samples miss much of the data: a range ratio below 0.8 or coverage below 0.9."""
        return min(self.range_ratio) < 0.8 or self.coverage < 0.9

    def to_dict(self) -> dict[str, Any]:
        """The fields (and ``collapsed``) as a JSON-friendly dict."""
        return {**asdict(self), "range_ratio": list(self.range_ratio), "collapsed": self.collapsed}


def coverage_of(data: np.ndarray, anchors: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, float, float]:
    """How well ``samples`` cover ``data``.

    Args:
        data: Reference points, shape (N, d), N >= 2.
        anchors: One point per data point on the samples' manifold (the VAE's reconstructions),
            shape (N, d): distances are taken from these, so that an offset of the decoded
            manifold from the data (measured by Experiment A) does not count as a hole.
        samples: Generated points, shape (M, d).

    Returns:
        ``(range_ratio (d,), coverage, radius)``: the samples' 1st-99th percentile range over the
        data's per dimension, the share of anchors with a sample within ``radius``, and
        ``radius`` (the data's median nearest-neighbour distance).
    """
    low, high = np.percentile(data, [1, 99], axis=0)
    sample_low, sample_high = np.percentile(samples, [1, 99], axis=0)
    range_ratio = (sample_high - sample_low) / np.maximum(high - low, 1e-12)
    spacing, _ = cKDTree(data).query(data, k=2)
    radius = float(np.median(spacing[:, 1]))
    distance, _ = cKDTree(samples).query(anchors, k=1)
    return range_ratio, float(np.mean(distance <= radius)), radius


def evaluate_vae(
    model: VAE,
    X: npt.ArrayLike,
    ground_truth: GroundTruth,
    kind: str = "equality",
    n_generated: int = 100_000,
    inside_tolerance: float = 1e-9,
    seed: int = 0,
) -> VAEEvaluation:
    """The paper's Experiments A and B for a fitted VAE, plus coverage.

    Args:
        model: A fitted :class:`~learned_constraints.vae.estimator.VAE`.
        X: The dataset, shape (N, d), N >= 2.
        ground_truth: The true constraint (``h(X)`` (N, d) -> (N, l)), e.g. from
            ``problems.datasets.ground_truth_for(meta)``.
        kind: ``"equality"`` or ``"inequality"`` (the dataset's ``meta['kind']``).
        n_generated: Prior draws to decode (Experiment B).
        inside_tolerance: Largest ||h_true|| that counts as inside (inequality datasets).
        seed: Seed of the prior draws.

    Returns:
        The :class:`VAEEvaluation`.

    Raises:
        InvalidOption: Unknown kind, n_generated < 1, or a model that is not a VAE.
        InvalidData, DimensionMismatch: Bad data.
    """
    if not isinstance(model, VAE):
        raise InvalidOption(f"evaluate_vae needs a VAE model, got {type(model).__name__}.")
    if kind not in ("equality", "inequality"):
        raise InvalidOption(f"kind must be 'equality' or 'inequality', got {kind!r}.")
    if isinstance(n_generated, bool) or not isinstance(n_generated, (int, np.integer)) or n_generated < 1:
        raise InvalidOption(f"n_generated must be an integer >= 1, got {n_generated!r}.")
    X = check_samples(X, min_samples=2, ambient_dim=model.ambient_dim)
    reconstructions = model.reconstruct(X)
    reconstruction_error = np.linalg.norm(ground_truth.h(reconstructions), axis=1)
    generated = model.sample(int(n_generated), seed=seed)
    generated_error = np.linalg.norm(ground_truth.h(generated), axis=1)
    range_ratio, coverage, radius = coverage_of(X, reconstructions, generated)
    inequality = kind == "inequality"
    return VAEEvaluation(
        kind=kind,
        n_data=len(X),
        n_generated=int(n_generated),
        reconstruction_mean=float(reconstruction_error.mean()),
        reconstruction_std=float(reconstruction_error.std()),
        generated_mean=float(generated_error.mean()),
        generated_std=float(generated_error.std()),
        reconstruction_inside=float(np.mean(reconstruction_error <= inside_tolerance)) if inequality else None,
        generated_inside=float(np.mean(generated_error <= inside_tolerance)) if inequality else None,
        range_ratio=tuple(float(value) for value in range_ratio),
        coverage=coverage,
        coverage_radius=radius,
        seed=int(seed),
    )
