"""Off-manifold training points along the aligned normals, with their labels and siamese partners.

Every on-manifold sample q (with aligned normal basis A, shape (d, l)) gets augmented copies

    q_(i, k) = q + i * epsilon * A c_k,    i = 1 .. n_levels,   k = 1 .. n_directions,

where the unit coefficient vectors c_k are shared by all samples: the 2 l signed axes +-e_j and,
for l > 1, random unit combinations with both signs (the authors' "randomized" offsets; they use
4^l of them, we use 2 l, which keeps the count linear in l). Because the frames are aligned, the
same (i, k) means "the same side, the same distance" everywhere, which is what the siamese
same-level term relies on. Labels: ||h(q_(i, k))|| = i * epsilon, and 0 on the manifold.

Cleaning rule: a copy is kept only if the source sample is (within 10 %) the nearest sample to
it, i.e. ``distance to the nearest sample >= 0.9 * i * epsilon``. A copy that came closer to
another part of the manifold (inside a sphere past its centre, between two folds) would carry
a wrong label. This is the intent of the authors' rule (their test compares with the nearest
sample's own copy) in a form that does not depend on the frames.

Far field: off-manifold copies only label a thin shell around the data (n_levels * epsilon),
and a network is free to have further zeros elsewhere, where a projection then ends. In high
dimensions (Handover: d = 8, 2002 samples) most of the bounding box is outside the shell. So
each sample also carries a few points drawn uniformly in the (slightly widened) bounding box,
labelled with their offset from the nearest sample: its norm over-estimates the distance to the
manifold by at most the sampling gap (see the ``far_field`` and ``far_landing``
terms of :mod:`~learned_constraints.ecomann.losses`). The authors have no such term.

The arrays are laid out source-major, shape (N, P, ...) with P = 1 + n_levels * n_directions
slots per sample (slot 0 is the sample itself), so a mini-batch of sources carries every siamese
partner it needs: the mirror copy q - i epsilon A c_k (slot ``mirror_slots[p]``), the other
sources' copies at the same slot (same level, same direction), and the copies at other levels
of the same ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..exceptions import InvalidOption

FAR_FIELD_MARGIN = 0.1
"""Far-field points fill the data's bounding box widened by this fraction of its extent per side."""
CLEANING_TOLERANCE = 0.1
"""A copy at distance i*epsilon from its source is kept if no sample is closer than (1 - this) i*epsilon."""


@dataclass(frozen=True)
class AugmentedData:
    """On-manifold samples and their augmented copies, source-major.

    Attributes:
        points: Slot p of sample n, shape (N, P, d). Slot 0 is the sample.
        valid: Whether the slot survived cleaning, shape (N, P) (slot 0 always True).
        levels: Level i of each slot (0 for slot 0), shape (P,).
        directions: Direction index k of each slot (-1 for slot 0), shape (P,).
        targets: Label ||h|| = i * epsilon of each slot, shape (P,).
        mirror_slots: The slot of the mirror copy (-c_k, same level), shape (P,); 0 for slot 0.
        coefficients: The unit vectors c_k in the aligned normal frame, shape (n_directions, l).
        epsilon: Step between levels [data units].
    """

    points: np.ndarray
    valid: np.ndarray
    levels: np.ndarray
    directions: np.ndarray
    targets: np.ndarray
    mirror_slots: np.ndarray
    coefficients: np.ndarray
    epsilon: float

    @property
    def n_slots(self) -> int:
        """P, slots per sample."""
        return self.points.shape[1]

    @property
    def kept_fraction(self) -> float:
        """Fraction of the off-manifold copies that survived cleaning."""
        return float(self.valid[:, 1:].mean()) if self.n_slots > 1 else 1.0


def offset_coefficients(codim: int, rng: np.random.Generator) -> np.ndarray:
    """Unit coefficient vectors c_k in the normal frame: +-e_j, and for l > 1 also +-l random ones.

    Args:
        codim: l, the number of constraints.
        rng: Random source for the combinations.

    Returns:
        Shape (n_directions, l), n_directions = 2 l (l = 1) or 4 l (l > 1). The second half of
        the rows is the negation of the first half.
    """
    axes = np.eye(codim)
    if codim > 1:
        combinations = rng.standard_normal((codim, codim))
        combinations /= np.linalg.norm(combinations, axis=1, keepdims=True)
        axes = np.concatenate([axes, combinations])
    return np.concatenate([axes, -axes])


def augment(
    X: np.ndarray,
    normal_bases: np.ndarray,
    epsilon: float,
    n_levels: int,
    rng: np.random.Generator,
) -> AugmentedData:
    """Build the augmented copies, labels, cleaning masks and partner slots.

    Args:
        X: On-manifold samples, shape (N, d).
        normal_bases: Aligned normal bases, shape (N, d, l).
        epsilon: Step between levels (> 0) [units of X].
        n_levels: Number of levels (>= 1).
        rng: Random source for the random direction combinations.

    Returns:
        The :class:`AugmentedData`.

    Raises:
        InvalidOption: ``epsilon`` <= 0 or ``n_levels`` < 1.
    """
    if not epsilon > 0:
        raise InvalidOption(f"epsilon must be > 0, got {epsilon}.")
    if not isinstance(n_levels, (int, np.integer)) or n_levels < 1:
        raise InvalidOption(f"n_levels must be an integer >= 1, got {n_levels!r}.")
    n_points, ambient_dim = X.shape
    coefficients = offset_coefficients(normal_bases.shape[2], rng)
    n_directions = coefficients.shape[0]
    unit_offsets = np.einsum("ndl,kl->nkd", normal_bases, coefficients)  # (N, n_directions, d)
    level_values = np.arange(1, n_levels + 1)
    offsets = epsilon * level_values[None, :, None, None] * unit_offsets[:, None]  # (N, L, K, d)
    offsets = offsets.reshape(n_points, n_levels * n_directions, ambient_dim)
    points = np.concatenate([X[:, None, :], X[:, None, :] + offsets], axis=1)

    levels = np.concatenate([[0], np.repeat(level_values, n_directions)])
    directions = np.concatenate([[-1], np.tile(np.arange(n_directions), n_levels)])
    targets = epsilon * levels.astype(np.float64)
    half = n_directions // 2
    mirror_directions = (directions + half) % n_directions
    mirror_slots = np.where(levels > 0, 1 + (levels - 1) * n_directions + mirror_directions, 0)

    nearest, _ = cKDTree(X).query(points[:, 1:].reshape(-1, ambient_dim), k=1)
    nearest = nearest.reshape(n_points, -1)
    valid = np.ones(points.shape[:2], dtype=bool)
    valid[:, 1:] = nearest >= (1.0 - CLEANING_TOLERANCE) * targets[None, 1:]
    return AugmentedData(
        points=points,
        valid=valid,
        levels=levels,
        directions=directions,
        targets=targets,
        mirror_slots=mirror_slots.astype(np.int64),
        coefficients=coefficients,
        epsilon=float(epsilon),
    )


def far_field_points(X: np.ndarray, n_per_sample: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Uniform points in the widened bounding box of X, with their offsets from the nearest sample.

    Args:
        X: On-manifold samples, shape (N, d).
        n_per_sample: Points per sample (>= 0).
        rng: Random source.

    Returns:
        ``(points (N, n_per_sample, d), offsets (N, n_per_sample, d))``: offset = point minus its
        nearest sample, so the distance to the data is the offset's norm.
    """
    n_points, ambient_dim = X.shape
    lower, upper = X.min(axis=0), X.max(axis=0)
    margin = FAR_FIELD_MARGIN * (upper - lower)
    points = rng.uniform(lower - margin, upper + margin, size=(n_points, n_per_sample, ambient_dim))
    if not n_per_sample:
        return points, points.copy()
    offsets = nearest_sample_offsets(cKDTree(X), X, points.reshape(-1, ambient_dim))
    return points, offsets.reshape(points.shape)


def nearest_sample_offsets(tree: cKDTree, X: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``points - X[nearest sample]``: (M, d) points, ``tree`` built on X (N, d) -> (M, d)."""
    _, nearest = tree.query(points, k=1)
    return points - X[nearest]
