"""Affine subspaces: hyperplanes n.q = c and, with several rows, lines and flats (1 <= l < d)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from learned_constraints.exceptions import InvalidOption

from .base import AnalyticManifold


class AffineSubspace(AnalyticManifold):
    """h(q) = A q - b with A of full row rank l; rows are normalised so ||h|| is a distance.

    Args:
        normals: A, shape (l, d).
        offsets: b, shape (l,).
        name: Report name.
    """

    def __init__(self, normals: npt.ArrayLike, offsets: npt.ArrayLike, name: str = "plane") -> None:
        A = np.atleast_2d(np.asarray(normals, dtype=np.float64))
        b = np.atleast_1d(np.asarray(offsets, dtype=np.float64))
        if b.shape != (A.shape[0],):
            raise InvalidOption(f"offsets must have shape ({A.shape[0]},), got {b.shape}.")
        if np.linalg.matrix_rank(A) < A.shape[0]:
            raise InvalidOption("The normals of an affine subspace must be linearly independent.")
        # Orthonormalise the rows so that ||h|| is the Euclidean distance to the subspace.
        Q, R = np.linalg.qr(A.T)
        signs = np.sign(np.diag(R))  # keep each normal's orientation: R with a positive diagonal
        Q, R = Q * signs, R * signs[:, None]
        super().__init__(A.shape[1], A.shape[0], name)
        self.normals = Q.T  # (l, d)
        self.offsets = np.linalg.solve(R.T, b)

    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        out[:] = self.normals @ x - self.offsets

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        out[:, :] = self.normals

    def project(self, x: np.ndarray) -> bool:
        """OMPL's projection in one callback: the orthogonal projection (the rows are orthonormal),
        where OMPL's Newton iteration on this h lands in one step."""
        x -= self.normals.T @ (self.normals @ x - self.offsets)
        return True

    def h(self, X: np.ndarray) -> np.ndarray:
        return X @ self.normals.T - self.offsets

    def jacobians(self, X: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.normals, (len(X), *self.normals.shape)).copy()


def Plane(normal: npt.ArrayLike = (0.0, 0.0, 1.0), offset: float = 0.0) -> AffineSubspace:
    """The hyperplane normal . q = offset."""
    return AffineSubspace(np.asarray(normal, dtype=np.float64)[None, :], [offset], name="plane")
