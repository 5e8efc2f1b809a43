"""The fitted-model interface shared by every learned constraint (ECoMaNN, VAE).

A subclass supplies the constraint as a torch function ``_h_torch`` (N, d) -> (N, l); this class
derives the public numpy API from it: ``h``, ``jacobian`` (torch autograd), ``project`` (batched
Gauss-Newton) and ``save``. Models are scikit-learn estimators (``BaseEstimator``): the
constructor stores its arguments as given, ``get_params``/``set_params`` and ``sklearn.clone``
work, and what ``fit`` learns ends in ``_``.
"""

from __future__ import annotations

import os

import numpy as np
import numpy.typing as npt
import torch
from sklearn.base import BaseEstimator

from .checkpoints import save_checkpoint
from .exceptions import NotFitted
from .newton import project_with_options
from .validation import check_samples

EVALUATION_CHUNK = 65536
"""Points evaluated at once by the batched methods (bounds the memory of a large batch)."""
MIN_DOMAIN_WIDTH = 0.01
"""Narrowest side of the projection box ``domain_``, as a fraction of its widest side."""


class LearnedManifold(BaseEstimator):
    """Base class of fitted models: h(q) = 0 describes the learned manifold.

    Subclasses implement ``_h_torch``, ``_checkpoint_meta``, ``_checkpoint_arrays`` and the
    classmethod ``_from_checkpoint``, and set ``ambient_dim_`` and ``codim_`` when fitted.
    """

    checkpoint_kind = "abstract"

    # -- subclass hooks -------------------------------------------------------------------
    def _h_torch(self, Q: torch.Tensor) -> torch.Tensor:
        """Q: points, shape (N, d), float64 -> h, shape (N, l)."""
        raise NotImplementedError

    def _checkpoint_meta(self) -> dict:
        raise NotImplementedError

    def _checkpoint_arrays(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    # -- fitted attributes ----------------------------------------------------------------
    def _check_fitted(self) -> None:
        if not hasattr(self, "codim_"):
            raise NotFitted(f"This {type(self).__name__} is not fitted yet; call fit(X) first.")

    @property
    def ambient_dim(self) -> int:
        """d, the dimension of the configuration space."""
        self._check_fitted()
        return self.ambient_dim_

    @property
    def codim(self) -> int:
        """l, the number of constraints (co-dimension of the manifold)."""
        self._check_fitted()
        return self.codim_

    # -- evaluation -----------------------------------------------------------------------
    def _points(self, X: npt.ArrayLike) -> np.ndarray:
        self._check_fitted()
        return check_samples(X, ambient_dim=self.ambient_dim_)

    def h(self, X: npt.ArrayLike) -> np.ndarray:
        """The learned constraint. X: shape (N, d) -> shape (N, l)."""
        X = self._points(X)
        with torch.no_grad():
            return (
                np.concatenate(
                    [
                        self._h_torch(torch.from_numpy(X[i : i + EVALUATION_CHUNK])).numpy()
                        for i in range(0, len(X), EVALUATION_CHUNK)
                    ]
                )
                if len(X)
                else np.zeros((0, self.codim_))
            )

    def jacobian(self, X: npt.ArrayLike) -> np.ndarray:
        """dh/dq by torch autograd. X: shape (N, d) -> shape (N, l, d)."""
        return self.value_and_jacobian(X)[1]

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """h and its autograd Jacobian in one pass. X: (N, d) -> ((N, l), (N, l, d))."""
        X = self._points(X)
        values, jacobians = [], []
        for start in range(0, len(X), EVALUATION_CHUNK):
            Q = torch.from_numpy(X[start : start + EVALUATION_CHUNK]).clone().requires_grad_(True)
            H = self._h_torch(Q)
            rows = [
                torch.autograd.grad(H[:, k].sum(), Q, retain_graph=k + 1 < H.shape[1])[0] for k in range(H.shape[1])
            ]
            values.append(H.detach().numpy())
            jacobians.append(torch.stack(rows, dim=1).numpy())
        if not values:
            return np.zeros((0, self.codim_)), np.zeros((0, self.codim_, self.ambient_dim_))
        return np.concatenate(values), np.concatenate(jacobians)

    def project(
        self,
        X: npt.ArrayLike,
        tol: float = 1e-5,
        max_iter: int = 200,
        bounds: str | tuple[npt.ArrayLike, npt.ArrayLike] | None = "data",
    ) -> tuple[np.ndarray, np.ndarray]:
        """Project points onto the learned manifold by Gauss-Newton on the learned h and J.

        By default the projection stays inside the training data's bounding box (``domain_``):
        beyond the data h is an extrapolation, and a projection that leaves the box lands on it
        (``python -m benchmarks.ecomann_accuracy`` measures the success with and without the
        box). See :func:`.newton.batched.project_points` for how the box is kept.

        Args:
            X: Start points, shape (N, d); with bounds, points outside are first clipped into them.
            tol: Converged when ||h|| <= tol.
            max_iter: Iteration limit.
            bounds: ``"data"`` for the training data's box (no box for a model saved without
                one), ``None`` for none, or ``(lower, upper)``, each shape (d,), lower <= upper.

        Returns:
            ``(X_projected (N, d), converged (N,) bool)``.

        Raises:
            InvalidOption: ``tol`` not a finite number > 0, ``max_iter`` not an integer >= 0, or
                ``bounds`` not one of the above.
        """
        return project_with_options(self.value_and_jacobian, self._points(X), tol, max_iter, bounds, self.domain_)

    @property
    def domain_(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The training data's bounding box ``(lower (d,), upper (d,))``, no side narrower than
        :data:`MIN_DOMAIN_WIDTH` of the widest; ``None`` for a model saved before checkpoints
        stored it."""
        self._check_fitted()
        return getattr(self, "_domain", None)

    def _set_domain(self, X: np.ndarray) -> None:
        """Record the bounding box of the training data X (N, d), each side at least
        :data:`MIN_DOMAIN_WIDTH` of the widest: data with no spread in a coordinate (a curve in
        z = 0) would otherwise pin projections to a slab thinner than the model's error."""
        lower, upper = X.min(axis=0), X.max(axis=0)
        widths = upper - lower
        grow = np.maximum(MIN_DOMAIN_WIDTH * widths.max() - widths, 0.0) / 2
        self._domain = (lower - grow, upper + grow)

    def _domain_meta(self) -> dict:
        if self.domain_ is None:
            return {}
        lower, upper = self.domain_
        return {"domain": {"lower": lower.tolist(), "upper": upper.tolist()}}

    def _read_domain(self, meta: dict) -> None:
        """Set the domain from a checkpoint's metadata (absent in older checkpoints)."""
        if "domain" not in meta:
            return
        lower = np.asarray(meta["domain"]["lower"], dtype=np.float64)
        upper = np.asarray(meta["domain"]["upper"], dtype=np.float64)
        if lower.shape != (self.ambient_dim_,) or upper.shape != lower.shape or not (lower <= upper).all():
            raise ValueError(f"domain bounds of shapes {lower.shape}, {upper.shape} do not fit d = {self.ambient_dim_}")
        self._domain = (lower, upper)

    def save(self, path: str | os.PathLike) -> None:
        """Write the model to ``path`` atomically; ``lc.load(path)`` reads it back."""
        self._check_fitted()
        meta = {
            "kind": self.checkpoint_kind,
            "ambient_dim": int(self.ambient_dim_),
            "codim": int(self.codim_),
            **self._domain_meta(),
            **self._checkpoint_meta(),
        }
        save_checkpoint(path, meta, self._checkpoint_arrays())
