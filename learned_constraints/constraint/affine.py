"""An affine constraint h(q) = A (phi(q) - mu) in a model's input features, as ECoMaNN fits and saves it.

phi(q) are the site-pose features (or q itself); A (l, n) holds the l whitened combinations of the
feature directions that the demonstrations leave constant, mu (n,) their mean features. Besides h, the
fit keeps every constant direction with a tolerance, so that a zero of h away from the demonstrated
manifold is recognised (:meth:`AffineFit.off_constraint`). numpy only: planning reads it without torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class AffineFit:
    """An affine h(q) = A (phi(q) - mu), with the check of its constant directions and how it was found
    (by :func:`~learned_constraints.ecomann.affine_fit.fit_affine_constraint`).

    Attributes:
        matrix: A, shape (l, n): h(q) = A (phi(q) - offset).
        offset: mu, shape (n,): the inliers' mean features.
        codim: l, the number of constraints.
        set_aside: The points set aside as off the constraint, shape (N,) bool.
        feature_spreads: How far the inliers spread along the principal feature directions, in
            joint-space units (the standard deviation over the root-mean-square rate of change with
            q), increasing, shape (n,).
        n_constant: How many of those directions the demonstrations leave constant (0: no gap).
        rank_values: Median singular values of the constant directions' Jacobian, decreasing.
        heldout_ratio: RMS residual of held-out demonstrations over that of the fitted ones
            (``nan`` with a single group of fewer than :data:`~learned_constraints.ecomann.affine_fit.N_FOLDS` points).
        accepted: Whether the affine h explains the data (see the module docstring).
        reason: Why it was not accepted (empty if it was).
    """

    matrix: np.ndarray
    offset: np.ndarray
    codim: int
    set_aside: np.ndarray
    feature_spreads: np.ndarray
    n_constant: int
    rank_values: np.ndarray
    heldout_ratio: float
    accepted: bool
    reason: str
    check_matrix: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    check_tolerance: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def off_constraint(self, features: np.ndarray) -> np.ndarray:
        """Whether each point leaves one of the constant directions (``check_matrix``, (m, n), unit
        rows) by more than its ``check_tolerance`` (m,), even where h vanishes: a zero of the l
        combinations in h away from the manifold, or the other solution of a constant that is so to
        second order (an upright cup upside down). Features phi (N, n) -> (N,) bool."""
        if not self.check_matrix.size:
            return np.zeros(len(features), dtype=bool)
        deviations = np.abs((features - self.offset) @ self.check_matrix.T)
        return (deviations > self.check_tolerance).any(axis=1)

    def to_json(self) -> dict:
        """This fit as JSON types, for a checkpoint (``set_aside`` as its count)."""
        return {
            "matrix": self.matrix.tolist(),
            "offset": self.offset.tolist(),
            "codim": self.codim,
            "n_set_aside": int(self.set_aside.sum()),
            "feature_spreads": self.feature_spreads.tolist(),
            "n_constant": self.n_constant,
            "rank_values": self.rank_values.tolist(),
            "heldout_ratio": None if not np.isfinite(self.heldout_ratio) else self.heldout_ratio,
            "accepted": self.accepted,
            "reason": self.reason,
            "check_matrix": self.check_matrix.tolist(),
            "check_tolerance": np.asarray(self.check_tolerance).tolist(),
        }

    @classmethod
    def from_json(cls, data: dict) -> AffineFit:
        """The fit of :meth:`to_json` (``set_aside`` all ``True``, of the stored count)."""
        n_features = len(data["offset"])
        ratio = data["heldout_ratio"]
        return cls(
            matrix=np.asarray(data["matrix"], dtype=np.float64).reshape(-1, n_features),
            offset=np.asarray(data["offset"], dtype=np.float64),
            codim=int(data["codim"]),
            set_aside=np.ones(int(data["n_set_aside"]), dtype=bool),
            feature_spreads=np.asarray(data["feature_spreads"], dtype=np.float64),
            n_constant=int(data["n_constant"]),
            rank_values=np.asarray(data["rank_values"], dtype=np.float64),
            heldout_ratio=float("nan") if ratio is None else float(ratio),
            accepted=bool(data["accepted"]),
            reason=str(data["reason"]),
            check_matrix=np.asarray(data.get("check_matrix", []), dtype=np.float64).reshape(-1, n_features),
            check_tolerance=np.atleast_1d(np.asarray(data.get("check_tolerance", []), dtype=np.float64)),
        )

    def residuals(self, features: np.ndarray) -> np.ndarray:
        """||h|| at features phi, shape (N, n) -> (N,)."""
        return np.linalg.norm((features - self.offset) @ self.matrix.T, axis=1)
