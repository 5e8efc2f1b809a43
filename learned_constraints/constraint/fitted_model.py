"""What ``lc.LearnedConstraint`` reads of a fitted model: one required protocol and three optional ones.

Every model gives d, l and h with its Jacobian on batches (:class:`FittedModel`). How the
constraint evaluates it depends on what else the model offers: a tanh network's layers
(:class:`TanhMLPModel`: ECoMaNN, compiled from its weights) or a ready numba evaluator
(:class:`EvaluatorModel`: the VAE); with neither, torch per call. A model that knows its training
data (:class:`TrainingDataModel`: ECoMaNN) lets the constraint keep planning near that data.
``lc.ECoMaNN``, ``lc.VAE`` and the planning views of ``lc.load_for_planning`` meet these structurally;
the constraint asks which, once, when it is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from ..data_coverage import DataCoverage
    from ..kinematic_features import KinematicFeatures


@runtime_checkable
class FittedModel(Protocol):
    """A fitted constraint model h: R^d -> R^l."""

    @property
    def ambient_dim(self) -> int:
        """d, the dimension of the configuration space."""
        ...

    @property
    def codim(self) -> int:
        """l, the number of constraints (the co-dimension of the manifold)."""
        ...

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """X: shape (N, d) -> (h (N, l), dh/dq (N, l, d))."""
        ...


@runtime_checkable
class TanhMLPModel(Protocol):
    """A model whose h is one tanh MLP, of q, or of kinematic features of q if it has the optional
    attribute ``features_`` (read by :func:`mlp_features`)."""

    def mlp_layers(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The network with its normalisation folded in: ``[(W (out, in), b (out,)), ...]``, float64."""
        ...


def mlp_features(model: TanhMLPModel) -> KinematicFeatures | None:
    """The :class:`~learned_constraints.kinematic_features.KinematicFeatures` a
    :class:`TanhMLPModel`'s network reads (its ``features_``), or ``None`` when it reads q itself
    (``features_`` is ``None`` or absent)."""
    return getattr(model, "features_", None)


@runtime_checkable
class EvaluatorModel(Protocol):
    """A model that compiles its own h."""

    def compiled_evaluator(self) -> Any:
        """A :class:`~learned_constraints.constraint.compiled_mlp.CompiledEvaluator`: a jitted
        ``evaluate(x (d,), h_out (l,), J_out (l, d), floats, ints)`` defined at the top level of
        a module, and the model's arrays it reads."""
        ...


@runtime_checkable
class TrainingDataModel(Protocol):
    """A model that knows where its training data lie (far from them h is an extrapolation)."""

    @property
    def coverage(self) -> DataCoverage | None:
        """Distances to the training samples, or ``None`` for a model saved without them."""
        ...

    def near_data(self, X: npt.ArrayLike) -> np.ndarray:
        """Whether each point of X, shape (N, d), lies where the model was taught, shape (N,) bool."""
        ...

    def retry_starts(self, X: npt.ArrayLike) -> np.ndarray:
        """Starts X, shape (N, d), pulled towards the training data, from which a failed or far
        projection starts again, shape (N, d)."""
        ...

    def retry_start(self, x: np.ndarray) -> np.ndarray:
        """:meth:`retry_starts` of one start, a float64 array of shape (d,), unchecked (for OMPL's
        per-state callbacks), shape (d,)."""
        ...
