"""Input checks shared by every entry point: arrays of samples and single states."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .exceptions import DimensionMismatch, InvalidData


def check_samples(
    X: npt.ArrayLike,
    *,
    min_samples: int = 1,
    ambient_dim: int | None = None,
    name: str = "X",
) -> np.ndarray:
    """Validate a set of points and return it as a C-contiguous float64 array.

    Args:
        X: Points, one per row, shape (N, d).
        min_samples: Smallest acceptable N.
        ambient_dim: If given, the required d.
        name: How the message refers to the array.

    Returns:
        The points, shape (N, d), float64.

    Raises:
        InvalidData: Not 2-D, non-numeric or complex, NaN or inf, fewer than ``min_samples`` rows.
        DimensionMismatch: d differs from ``ambient_dim``.
    """
    try:
        X = np.asarray(X)
        if not np.iscomplexobj(X):
            X = X.astype(np.float64, copy=False)
    except (TypeError, ValueError) as error:
        raise InvalidData(f"{name} must be a numeric array of shape (N, d): {error}.") from None
    if np.iscomplexobj(X):
        raise InvalidData(f"{name} is complex; configurations must be real numbers, shape (N, d).")
    if X.ndim == 1 and ambient_dim is not None and X.shape[0] == ambient_dim:
        raise InvalidData(
            f"{name} has shape {X.shape}; expected (N, {ambient_dim}). For a single point use X.reshape(1, -1)."
        )
    if X.ndim != 2:
        raise InvalidData(
            f"{name} must be 2-D with shape (N, d), one point per row; got shape {X.shape}. "
            "Reshape it, e.g. X.reshape(-1, d)."
        )
    if ambient_dim is not None and X.shape[1] != ambient_dim:
        raise DimensionMismatch(
            f"{name} has d={X.shape[1]} columns, but the model or problem has d={ambient_dim}. "
            "Use data of the matching dimension, or a model trained on it."
        )
    if X.shape[0] < min_samples:
        raise InvalidData(f"{name} has {X.shape[0]} points; at least {min_samples} are needed. Provide more samples.")
    finite = np.isfinite(X)
    if not finite.all():
        bad_rows = np.flatnonzero(~finite.all(axis=1))
        raise InvalidData(
            f"{name} contains NaN or inf in {bad_rows.size} row(s) (first: row {bad_rows[0]}). "
            "Remove or repair those rows."
        )
    return np.ascontiguousarray(X)


def check_state(x: npt.ArrayLike, ambient_dim: int, name: str = "x") -> np.ndarray:
    """Validate one configuration.

    Args:
        x: A configuration, shape (d,).
        ambient_dim: The required d.

    Returns:
        The configuration, shape (d,), float64 (a copy).

    Raises:
        InvalidData: Wrong shape, NaN or inf.
    """
    x = np.array(x, dtype=np.float64)
    if x.shape != (ambient_dim,):
        raise InvalidData(f"{name} must have shape ({ambient_dim},); got {x.shape}.")
    if not np.isfinite(x).all():
        raise InvalidData(f"{name} contains NaN or inf: {x.tolist()}.")
    return x


def check_demonstration_labels(labels: npt.ArrayLike | None, n_points: int) -> tuple[np.ndarray, tuple[str, ...]]:
    """Validate which demonstration each sample came from.

    Args:
        labels: One label per sample (str or int), shape (N,), or ``None``: all samples are one
            demonstration.
        n_points: N, the number of points.

    Returns:
        ``(groups (N,) int, names)``: each sample's demonstration as an index into ``names``, the
        demonstrations' names in the order they first appear.

    Raises:
        InvalidData: ``labels`` not of shape (N,), or a demonstration of a single sample.
    """
    if labels is None:
        return np.zeros(n_points, dtype=np.int64), ("all",)
    labels = np.asarray(labels)
    if labels.shape != (n_points,):
        raise InvalidData(
            f"demonstrations must give one label per sample, shape ({n_points},); got shape {labels.shape}."
        )
    text = labels.astype(str)
    unique, first, groups = np.unique(text, return_index=True, return_inverse=True)
    order = np.argsort(first)  # names in order of first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    groups = rank[groups]
    counts = np.bincount(groups, minlength=len(unique))
    if (counts < 2).any():
        single = unique[order][counts < 2][0]
        raise InvalidData(
            f"Demonstration '{single}' has a single sample; a demonstration needs at least 2. "
            "Remove it or merge it with another."
        )
    return groups.astype(np.int64), tuple(str(name) for name in unique[order])
