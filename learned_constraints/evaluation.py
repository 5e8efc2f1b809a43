"""Projection success of a learned constraint: the authors' protocol, with more probes.

Probe points are drawn uniformly in the axis-aligned bounding box of the data (seeded), each is
projected with the learned model (Gauss-Newton on the learned h and J), and a probe succeeds when
its projection converged and the ground-truth violation ||h_true|| at the result is below a
threshold (0.1, as the authors use). Also reported: the median ground-truth error of the
successes and the paper's Table I statistic, the mean and standard deviation of ||learned h||
over the data (which is 0 for a perfect model).

When the ground truth can project too (it has ``value_and_jacobian``), every probe is also
projected with the *true* h, and the report splits the success by where that projection ends:
inside the data's box or outside it. Data that cover only part of a manifold (a robot's joint
limits and collisions cut it) leave the nearest manifold point of many probes where no sample
was: there a learned model can only extrapolate, and the split shows how much of the failure
comes from that.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .exceptions import InvalidOption
from .learned_manifold import LearnedManifold
from .newton import project_points
from .validation import check_samples


class GroundTruth(Protocol):
    """Anything with a batched true constraint ``h(X)``: (N, d) -> (N, l).

    Optionally also ``value_and_jacobian(X) -> (h (N, l), J (N, l, d))``, which lets the
    evaluation project the probes with the true constraint (see the module docstring).
    """

    def h(self, X: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class ProjectionReport:
    """Result of :func:`evaluate_projection`.

    Attributes:
        n_probes: Number of probe points.
        converged_fraction: Share of probes whose learned projection converged.
        success_fraction: Share that converged with ||h_true|| < threshold; ``None`` without
            ground truth.
        median_true_error: Median ||h_true|| over the successes; ``None`` without ground truth
            or without successes.
        learned_h_mean: Mean ||learned h|| over the data (Table I).
        learned_h_std: Its standard deviation.
        threshold: Success threshold on ||h_true||.
        seed: Seed of the probes.
        true_in_box_fraction: Share of probes whose projection with the true h converged inside
            the data's bounding box; ``None`` when the ground truth cannot project.
        success_fraction_in_box: Success among those probes (``None`` if there are none).
        success_fraction_outside_box: Success among the others (``None`` if there are none).
    """

    n_probes: int
    converged_fraction: float
    success_fraction: float | None
    median_true_error: float | None
    learned_h_mean: float
    learned_h_std: float
    threshold: float
    seed: int
    true_in_box_fraction: float | None = None
    success_fraction_in_box: float | None = None
    success_fraction_outside_box: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-friendly dict."""
        return asdict(self)

    def split_summary(self) -> str | None:
        """The success split by true projection as one line of text; ``None`` without the split."""
        if self.true_in_box_fraction is None:
            return None

        def percent(fraction: float | None) -> str:
            return "n/a" if fraction is None else f"{100 * fraction:.1f} %"

        return (
            f"true projection inside the data's box for {percent(self.true_in_box_fraction)} of the probes; "
            f"success there {percent(self.success_fraction_in_box)}, "
            f"elsewhere {percent(self.success_fraction_outside_box)}"
        )


def sample_bounding_box(X: np.ndarray, n_probes: int, seed: int) -> np.ndarray:
    """Points uniformly distributed in the axis-aligned bounding box of X.

    Args:
        X: Data, shape (N, d).
        n_probes: How many points.
        seed: Random seed.

    Returns:
        Shape (n_probes, d).
    """
    rng = np.random.default_rng(seed)
    return rng.uniform(X.min(axis=0), X.max(axis=0), size=(n_probes, X.shape[1]))


def evaluate_projection(
    model: LearnedManifold,
    X: npt.ArrayLike,
    ground_truth: GroundTruth | None = None,
    n_probes: int = 1000,
    seed: int = 0,
    threshold: float = 0.1,
    tol: float = 1e-5,
    max_iter: int = 200,
    bounds: str | tuple | None = "data",
) -> ProjectionReport:
    """Project random box points with the learned model and score them with the ground truth.

    Args:
        model: A fitted learned constraint.
        X: The on-manifold data, shape (N, d): defines the box and the Table I statistic.
        ground_truth: True constraint with ``h(X)``; ``None`` reports the learned statistics only.
        n_probes: Probe points (>= 1).
        seed: Seed of the probes.
        threshold: Success when ||h_true|| < threshold at the projection.
        tol: Projection tolerance on ||learned h||.
        max_iter: Projection iteration limit.
        bounds: The box the projection keeps to, as in :meth:`.LearnedManifold.project`
            (default: the training data's).

    Returns:
        The :class:`ProjectionReport`.

    Raises:
        InvalidData: X malformed or of another dimension than the model.
        InvalidOption: ``n_probes`` < 1 or ``threshold`` <= 0.
    """
    if not (isinstance(n_probes, (int, np.integer)) and n_probes >= 1):
        raise InvalidOption(f"n_probes must be an integer >= 1, got {n_probes!r}.")
    if not threshold > 0:
        raise InvalidOption(f"threshold must be > 0, got {threshold!r}.")
    X = check_samples(X, ambient_dim=model.ambient_dim)
    learned_norms = np.linalg.norm(model.h(X), axis=1)
    probes = sample_bounding_box(X, int(n_probes), seed)
    projected, converged = model.project(probes, tol=tol, max_iter=max_iter, bounds=bounds)
    success_fraction = median_error = None
    split: dict[str, float | None] = {}
    if ground_truth is not None:
        true_errors = np.linalg.norm(
            np.asarray(ground_truth.h(projected), dtype=np.float64).reshape(len(probes), -1), axis=1
        )
        success = converged & (true_errors < threshold)
        success_fraction = float(success.mean())
        median_error = float(np.median(true_errors[success])) if success.any() else None
        if hasattr(ground_truth, "value_and_jacobian"):
            split = _split_by_true_projection(ground_truth, X, probes, success)
    return ProjectionReport(
        n_probes=int(n_probes),
        converged_fraction=float(converged.mean()),
        success_fraction=success_fraction,
        median_true_error=median_error,
        learned_h_mean=float(learned_norms.mean()),
        learned_h_std=float(learned_norms.std()),
        threshold=float(threshold),
        seed=int(seed),
        **split,
    )


def _split_by_true_projection(
    ground_truth: GroundTruth, X: np.ndarray, probes: np.ndarray, success: np.ndarray
) -> dict[str, float | None]:
    """Success split by whether the true projection of each probe ends in the data's box.

    Args:
        ground_truth: With ``value_and_jacobian``.
        X: The data, shape (N, d).
        probes: Shape (M, d).
        success: Per-probe success of the learned projection, shape (M,) bool.

    Returns:
        The three ``ProjectionReport`` fields ``true_in_box_fraction``,
        ``success_fraction_in_box`` and ``success_fraction_outside_box``.
    """
    truly_projected, truly_converged = project_points(ground_truth.value_and_jacobian, probes)
    in_box = truly_converged & np.all((truly_projected >= X.min(axis=0)) & (truly_projected <= X.max(axis=0)), axis=1)

    def share(mask: np.ndarray) -> float | None:
        return float(success[mask].mean()) if mask.any() else None

    return {
        "true_in_box_fraction": float(in_box.mean()),
        "success_fraction_in_box": share(in_box),
        "success_fraction_outside_box": share(~in_box),
    }
