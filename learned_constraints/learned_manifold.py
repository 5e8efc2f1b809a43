"""The fitted-model interface shared by every learned constraint (ECoMaNN, VAE).

A subclass supplies the constraint as a torch function ``_h_torch`` (N, d) -> (N, l); this class
derives the public numpy API from it: ``h``, ``jacobian`` (torch autograd), ``project`` (batched
Gauss-Newton), ``save`` and loading. Models are scikit-learn estimators (``BaseEstimator``): the
constructor stores its arguments as given, ``get_params``/``set_params`` and ``sklearn.clone``
work, and what ``fit`` learns ends in ``_``, as the subclass's ``fitted_state`` declares it
(:mod:`.model_states`).
"""

from __future__ import annotations

import os

import numpy as np
import numpy.typing as npt
import torch
from sklearn.base import BaseEstimator

from .checkpoints import save_checkpoint
from .exceptions import NotFitted
from .fitted_state import JSON, Fitted, FittedState
from .networks import TanhMLP
from .newton import project_with_options
from .validation import check_samples

EVALUATION_CHUNK = 65536
"""Points evaluated at once by the batched methods (bounds the memory of a large batch)."""
MIN_DOMAIN_WIDTH = 0.01
"""Narrowest side of the projection box ``domain_``, as a fraction of its widest side."""


class LearnedManifold(BaseEstimator):
    """Base class of fitted models: h(q) = 0 describes the learned manifold.

    Subclasses implement ``_h_torch`` and declare what ``fit`` sets in ``fitted_state``; a model that
    is saved also names its ``checkpoint_kind``. The declaration drives :meth:`save`, loading and the
    fitted check; ``NETWORK`` entries are :class:`~learned_constraints.networks.TanhMLP` networks here.
    """

    checkpoint_kind = "abstract"
    fitted_state = FittedState(Fitted("ambient_dim_", JSON, int), Fitted("codim_", JSON, int))
    """The fitted attributes (see :mod:`.fitted_state`); a subclass declares its own."""
    domain_: tuple[np.ndarray, np.ndarray] | None = None
    """The training data's bounding box ``(lower (d,), upper (d,))``, no side narrower than
    :data:`MIN_DOMAIN_WIDTH` of the widest; ``None`` for a model without one (saved before checkpoints
    stored it)."""

    # -- subclass hooks -------------------------------------------------------------------
    def _h_torch(self, Q: torch.Tensor) -> torch.Tensor:
        """Q: points, shape (N, d), float64 -> h, shape (N, l)."""
        raise NotImplementedError

    def _json_params(self) -> dict:
        """:meth:`get_params` in JSON types, as the checkpoint stores them."""
        return self.get_params()

    @classmethod
    def _params_from_json(cls, params: dict, fitted: dict) -> dict:
        """The constructor arguments of a checkpoint's ``params`` (and its ``fitted`` values)."""
        return dict(params)

    # -- fitted attributes ----------------------------------------------------------------
    def _check_fitted(self) -> None:
        if self.fitted_state.missing(self):
            raise NotFitted(f"This {type(self).__name__} is not fitted yet; call fit(X) first.")

    @property
    def n_features_in_(self) -> int:
        """d, scikit-learn's name for the number of input features (set by ``fit``)."""
        return self.ambient_dim_

    @property
    def n_demonstrations_(self) -> int:
        """The number of demonstrations fitted on (1 without ``demonstrations``)."""
        return max(1, len(self.demonstration_names_))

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

    def _set_domain(self, X: np.ndarray) -> None:
        """Record the bounding box of the training data X (N, d), each side at least
        :data:`MIN_DOMAIN_WIDTH` of the widest: data with no spread in a coordinate (a curve in
        z = 0) would otherwise pin projections to a slab thinner than the model's error."""
        lower, upper = X.min(axis=0), X.max(axis=0)
        widths = upper - lower
        grow = np.maximum(MIN_DOMAIN_WIDTH * widths.max() - widths, 0.0) / 2
        self.domain_ = (lower - grow, upper + grow)

    def save(self, path: str | os.PathLike) -> None:
        """Write the model to ``path`` atomically; ``lc.load(path)`` reads it back."""
        self._check_fitted()
        fitted, arrays = self.fitted_state.write(self)
        save_checkpoint(path, {"kind": self.checkpoint_kind, "params": self._json_params(), "fitted": fitted}, arrays)

    @classmethod
    def _from_checkpoint(cls, meta: dict, arrays: dict[str, np.ndarray]) -> LearnedManifold:
        """The fitted model of a checkpoint's ``meta`` and ``arrays`` (what :func:`.checkpoints.read_checkpoint` gives).

        Raises:
            KeyError, ValueError, TypeError: A missing or inconsistent entry (the loader reports it as a
                :class:`CheckpointError`).
        """
        params, fitted = cls.fitted_state.read(meta, arrays)
        model = cls(**cls._params_from_json(params, fitted))
        networks = cls.fitted_state.networks()
        for name, value in fitted.items():
            setattr(model, name, TanhMLP.from_numpy_weights(value) if name in networks else value)
        return model
