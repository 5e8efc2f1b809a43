"""A saved model read for planning: its weights, evaluated with numpy and numba, without torch.

``lc.load(path)`` rebuilds the estimator (an ``lc.ECoMaNN`` or ``lc.VAE``, torch and scikit-learn
included: seconds of imports) for training, evaluating or inspecting it. Planning needs none of
that: :func:`load_for_planning` reads the same checkpoint into a frozen :class:`PlanningECoMaNN` or
:class:`PlanningVAE`, which ``lc.LearnedConstraint`` accepts as it accepts the estimator and which
gives the same numbers (``h``, ``jacobian``, ``value_and_jacobian``, ``project``, ``near_data``,
``retry_starts``, ``mlp_layers``; see ``tests/learned_constraints/test_planning_model.py``)::

    model = lc.load_for_planning("upright.npz")      # numpy + numba only
    constraint = lc.LearnedConstraint(model)          # the same compiled kernels as lc.load's

Both read the entries of the model's declared fitted state that are marked ``planning``
(:data:`~learned_constraints.model_states.ECOMANN_STATE`, :data:`~learned_constraints.model_states.VAE_STATE`),
from the file or from a fitted estimator, and hold them as attributes of the same names
(``input_offset_``, ``network_``, ...). The VAE's view mirrors the constants of its evaluator; a test
holds them to the estimator's own.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from ..checkpoints import checked_kind, corrupt_model_error, read_checkpoint
from ..data_coverage import DataCoverage
from ..exceptions import InvalidOption
from ..fitted_state import FittedState, Layers
from ..model_states import ECOMANN_STATE, VAE_STATE
from ..newton import project_with_options
from ..validation import check_samples
from .compiled_mlp import ConstraintKernels, evaluator_kernels, mlp_kernels

RETRY_REACH_SHARE = 0.5
"""A projection that lands farther than this share of ECoMaNN's augmentation reach (its
``output_scale_``) from every sample is projected again from its start pulled to that distance of
its nearest sample, and the landing nearer the data is kept (see :meth:`PlanningECoMaNN.project`,
which ``lc.ECoMaNN.project`` runs). ``python -m benchmarks.ecomann_accuracy`` measures the projection
success of box probes with it."""
NEAR_DATA_SPACINGS = 2.0
""":meth:`PlanningECoMaNN.near_data`'s radius, in median nearest-neighbour spacings of the samples.
The planners draw the transition points of a free stage within it: elsewhere on the learned
constraint h may be an extrapolation, and its zeros there spurious."""
# Mirrors of the VAE's constants (tests/learned_constraints/test_planning_model.py holds them equal).
VAE_EVALUATOR_CONSTANTS = {
    "damping": 1e-10,  # vae.GRAM_DAMPING
    "max_step": 1.0,  # vae.MAX_LATENT_STEP
}
"""The constants ``VAE.compiled_evaluator`` passes to ``build_vae_evaluator``."""
VAE_DEFAULT_FOOT_STEPS = 1
"""``vae.DEFAULT_FOOT_STEPS``: the ``foot_steps`` of a VAE saved before it had them (its
``refinement_steps`` bounded the iterations of an exact foot-point search, which the VAE no longer runs)."""


def load_for_planning(path: str | os.PathLike) -> PlanningECoMaNN | PlanningVAE:
    """The model saved at ``path``, read for planning: numpy and numba only, never torch.

    Never executes code from the file (see :func:`~learned_constraints.checkpoints.read_checkpoint`).

    Raises:
        CheckpointError: The file is missing, corrupt, not ours, or of a kind this version cannot read.
    """
    meta, arrays = read_checkpoint(path)
    view = {"ecomann": PlanningECoMaNN, "vae": PlanningVAE}[checked_kind(path, meta)]
    try:
        return view.from_checkpoint(meta, arrays, Path(path))
    except (KeyError, ValueError, TypeError, IndexError) as error:
        raise corrupt_model_error(path, error) from None


@dataclass(frozen=True, eq=False, repr=False)
class _PlanningModel:
    """What every model read for planning has: its fitted values, parameters, source file and projection.

    Attributes:
        fitted: The planning entries of the model's declared fitted state; each is also an attribute
            of this view (``view.domain_``, ``view.ambient_dim_``, ...). Not to be changed.
        params: The model's constructor arguments.
        path: The model file, or ``None`` for the view of an estimator in memory.
        coverage: Distances to ``samples_`` (:class:`~learned_constraints.data_coverage.DataCoverage`),
            or ``None`` for a model saved without them.
    """

    fitted: Mapping[str, Any]
    params: Mapping[str, Any]
    path: Path | None = None
    coverage: DataCoverage | None = field(init=False, default=None)

    state: ClassVar[FittedState]
    """The declaration this view reads its part of: its model's."""

    def __post_init__(self) -> None:
        if self.samples_ is not None:
            object.__setattr__(self, "coverage", DataCoverage(self.samples_))

    @classmethod
    def from_checkpoint(cls, meta: dict, arrays: dict[str, np.ndarray], path: Path | None = None) -> _PlanningModel:
        """The view of a checkpoint's ``meta`` and ``arrays`` (as ``read_checkpoint`` gives them).

        Raises:
            ValueError, KeyError, TypeError: A missing or inconsistent entry.
        """
        params, fitted = cls.state.read(meta, arrays, planning=True)
        return cls(fitted, params, path)

    @classmethod
    def from_estimator(cls, model) -> _PlanningModel:
        """The view of a fitted estimator (its values as they are now)."""
        return cls(cls.state.planning_values(model), model.get_params())

    def __getattr__(self, name: str) -> Any:
        fitted = self.__dict__.get("fitted")  # absent while unpickling
        if fitted is not None and name in fitted:
            return fitted[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def ambient_dim(self) -> int:
        """d, the ambient dimension."""
        return self.ambient_dim_

    @property
    def codim(self) -> int:
        """l, the number of constraints."""
        return self.codim_

    def _points(self, X: npt.ArrayLike) -> np.ndarray:
        return check_samples(X, ambient_dim=self.ambient_dim)

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """h and dh/dq. X: (N, d) -> ((N, l), (N, l, d))."""
        raise NotImplementedError

    def h(self, X: npt.ArrayLike) -> np.ndarray:
        """The learned constraint. X: shape (N, d) -> shape (N, l)."""
        return self.value_and_jacobian(X)[0]

    def jacobian(self, X: npt.ArrayLike) -> np.ndarray:
        """dh/dq. X: shape (N, d) -> shape (N, l, d)."""
        return self.value_and_jacobian(X)[1]

    def project(
        self,
        X: npt.ArrayLike,
        tol: float = 1e-5,
        max_iter: int = 200,
        bounds: str | tuple[npt.ArrayLike, npt.ArrayLike] | None = "data",
    ) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Newton onto h = 0, as the estimator's ``project`` (same arguments, same box).

        Returns:
            ``(X_projected (N, d), converged (N,) bool)``.
        """
        return project_with_options(self.value_and_jacobian, self._points(X), tol, max_iter, bounds, self.domain_)

    def near_data(self, X: npt.ArrayLike) -> np.ndarray:
        """Whether each point of X (N, d) lies within :data:`NEAR_DATA_SPACINGS` median sample spacings
        of a training sample, shape (N,) bool; all ``True`` for a model saved without its samples."""
        points = self._points(X)
        if self.coverage is None:
            return np.ones(len(points), dtype=bool)
        return self.coverage.distance(points) <= NEAR_DATA_SPACINGS * self.coverage.median_spacing

    def __repr__(self) -> str:
        return f"{type(self).__name__}(d={self.ambient_dim}, l={self.codim}, path={str(self.path)!r})"


@dataclass(frozen=True, eq=False, repr=False)
class PlanningECoMaNN(_PlanningModel):
    """A saved ECoMaNN for planning: h(q) = output_scale * MLP((q - offset) / scale), or of the
    normalised site-pose features phi(q) (``features_``), as ``lc.ECoMaNN`` evaluates it.

    Attributes:
        ambient_dim, codim: d and l.
        path: The model file.
        fitted: The planning entries of :data:`~learned_constraints.model_states.ECOMANN_STATE`, each also
            an attribute: ``network_`` (the layers as saved, ``[(W (out, in), b (out,)), ...]``, in
            normalised units), ``input_offset_``, ``samples_``, ``affine_fit_``, ... (see ``lc.ECoMaNN``).
        coverage: Distances to ``samples_`` (:class:`~learned_constraints.data_coverage.DataCoverage`),
            or ``None`` for a model saved without them.
    """

    state = ECOMANN_STATE
    _kernels: ConstraintKernels | None = field(init=False, default=None)
    """The compiled kernels of the network's kind, for the per-state retry (built on first use)."""

    def mlp_layers(self) -> Layers:
        """The network with the normalisation folded in, as ``ECoMaNN.mlp_layers`` (float64 copies)."""
        layers = [(weight.copy(), bias.copy()) for weight, bias in self.network_]
        offset, scale = self.input_offset_, self.input_scale_
        if self.features_ is not None:
            offset, scale = self.feature_offset_, self.feature_scale_
        first_weight, first_bias = layers[0]
        layers[0] = (first_weight / scale, first_bias - first_weight @ offset / scale)
        last_weight, last_bias = layers[-1]
        layers[-1] = (last_weight * self.output_scale_, last_bias * self.output_scale_)
        return layers

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """h and dh/dq, forward mode as ``ECoMaNN.value_and_jacobian``. X: (N, d) -> ((N, l), (N, l, d))."""
        X = self._points(X)
        points = (X - self.input_offset_) / self.input_scale_
        if self.features_ is None:
            inputs, tangents = (
                points,
                np.broadcast_to(np.eye(self.ambient_dim), (len(X), self.ambient_dim, self.ambient_dim)),
            )
        else:
            q = self.input_offset_ + self.input_scale_ * points
            features, feature_jacobians = self.features_.value_and_jacobian(q)
            inputs = (features - self.feature_offset_) / self.feature_scale_
            tangents = feature_jacobians * (self.input_scale_ / self.feature_scale_)
        # tangents: d(layer input)/dx, (N, width, d), carried through the layers.
        hidden = inputs
        for weight, bias in self.network_[:-1]:
            hidden = np.tanh(hidden @ weight.T + bias)
            tangents = (weight @ tangents) * (1.0 - hidden**2)[:, :, None]
        weight, bias = self.network_[-1]
        values, jacobians = hidden @ weight.T + bias, weight @ tangents
        return self.output_scale_ * values, (self.output_scale_ / self.input_scale_) * jacobians

    def project(
        self,
        X: npt.ArrayLike,
        tol: float = 1e-5,
        max_iter: int = 200,
        bounds: str | tuple[npt.ArrayLike, npt.ArrayLike] | None = "data",
    ) -> tuple[np.ndarray, np.ndarray]:
        """Project points onto the learned manifold, keeping to where the data taught h.

        First Gauss-Newton (``_PlanningModel.project``, same arguments, same box). A landing
        farther than :data:`RETRY_REACH_SHARE` of the augmentation reach (``output_scale_``) from
        every training sample, a landing that leaves a direction the demonstrations keep constant
        (:meth:`leaves_constants`), or a projection that did not converge, lies where h is an
        extrapolation: it is projected again from :meth:`retry_starts`, and the landing nearer the
        data is kept; one that still leaves the constants counts as not converged. A model saved
        without its samples projects without the retry.

        Returns:
            ``(X_projected (N, d), converged (N,) bool)``.
        """
        projected, converged = super().project(X, tol=tol, max_iter=max_iter, bounds=bounds)
        if self.coverage is None or not len(projected):
            return projected, converged
        starts = self._points(X)
        landed_distance = self.coverage.distance(projected)
        leaving = self.leaves_constants(projected)
        retry = np.flatnonzero(~converged | leaving | (landed_distance > RETRY_REACH_SHARE * self.output_scale_))
        if not retry.size:
            return projected, converged
        again, again_converged = super().project(
            self.retry_starts(starts[retry]), tol=tol, max_iter=max_iter, bounds=bounds
        )
        nearer = again_converged & (~converged[retry] | (self.coverage.distance(again) < landed_distance[retry]))
        nearer &= ~self.leaves_constants(again)
        converged[retry[leaving[retry] & ~nearer]] = False
        projected[retry[nearer]] = again[nearer]
        converged[retry[nearer]] = True
        return projected, converged

    def retry_start(self, x: np.ndarray) -> np.ndarray:
        """:meth:`retry_starts` of one start x, a float64 array of shape (d,), unchecked (for OMPL's
        per-state callbacks), by one scan of the samples in the compiled kernels, shape (d,)."""
        if self.coverage is None:
            return x.copy()
        if self._kernels is None:
            object.__setattr__(self, "_kernels", mlp_kernels(self.mlp_layers(), self.features_)[1])
        out = np.empty_like(x)
        self._kernels.pull_toward_nearest_sample(x, self.samples_, RETRY_REACH_SHARE * self.output_scale_, out)
        return out

    def retry_starts(self, X: npt.ArrayLike) -> np.ndarray:
        """Where to project again from when a projection from X (N, d) failed or landed far from the data:
        each start pulled along the line to its nearest training sample until it is no farther from it
        than :data:`RETRY_REACH_SHARE` of the augmentation reach (starts that near stay), shape (N, d).
        X itself for a model saved without its samples."""
        starts = self._points(X)
        if self.coverage is None:
            return starts
        distance, nearest = self.coverage.nearest(starts)
        anchors = self.samples_[nearest]
        shrink = np.minimum(1.0, RETRY_REACH_SHARE * self.output_scale_ / np.maximum(distance, np.finfo(float).tiny))
        return anchors + shrink[:, None] * (starts - anchors)

    def near_data(self, X: npt.ArrayLike) -> np.ndarray:
        """Whether each point of X (N, d) lies where the model was taught: within :data:`NEAR_DATA_SPACINGS`
        median sample spacings of a training sample, and not :meth:`leaves_constants`, shape (N,) bool;
        all ``True`` for a model saved without its samples.

        Far from the data h is an extrapolation and may have spurious zeros, so a planner should not
        pick goals there (SMP's transition points keep to this)."""
        near = super().near_data(X)
        return near if self.coverage is None else near & ~self.leaves_constants(X)

    def leaves_constants(self, X: npt.ArrayLike) -> np.ndarray:
        """Whether each point of X (N, d) leaves a direction the demonstrations keep constant, where an
        affine h vanishes away from the manifold (see
        :meth:`~learned_constraints.constraint.affine.AffineFit.off_constraint`), shape (N,) bool; all
        ``False`` for a network."""
        points = self._points(X)
        if len(self.network_) != 1 or self.affine_fit_ is None:
            return np.zeros(len(points), dtype=bool)
        inputs = points if self.features_ is None else self.features_.value_and_jacobian(points)[0]
        return self.affine_fit_.off_constraint(inputs)


@dataclass(frozen=True, eq=False, repr=False)
class PlanningVAE(_PlanningModel):
    """A saved VAE for planning: its constraint (normal-space residual to the decoded foot point) by
    the numba evaluator ``VAE.compiled_evaluator`` builds, from the same weights.

    Attributes:
        ambient_dim, codim, path: As :class:`PlanningECoMaNN`'s.
        fitted: The planning entries of :data:`~learned_constraints.model_states.VAE_STATE` (``encoder_``,
            ``decoder_`` as layers, ``mean_``, ``scale_``, ``samples_``, ...), each also an attribute.
        coverage: As :class:`PlanningECoMaNN`'s. ``near_data(X)`` says which points of X (N, d) lie
            within :data:`NEAR_DATA_SPACINGS` median sample spacings of a sample (all, for a model
            saved without its samples): farther, the encoder's guess, and with it h, is an
            extrapolation that may vanish off the decoded manifold.
    """

    state = VAE_STATE

    def __post_init__(self) -> None:
        if self.codim == 0:
            raise InvalidOption(
                f"This VAE has latent_dim = d = {self.ambient_dim}: it generates a full-dimensional region, not a "
                "manifold, so it has no equality constraint to plan on. Refit with latent_dim < d."
            )
        object.__setattr__(self, "_evaluator", None)
        super().__post_init__()

    @property
    def evaluator_arguments(self) -> dict:
        """The keyword arguments of :func:`~learned_constraints.constraint.compiled_vae.build_vae_evaluator`."""
        return {
            "encoder": self.encoder_,
            "decoder": self.decoder_,
            "mean": self.mean_,
            "scale": self.scale_,
            "latent_dim": int(self.params["latent_dim"]),
            "foot_steps": int(self.params.get("foot_steps", VAE_DEFAULT_FOOT_STEPS)),
            "reference_normals": self.reference_normals_,
            **VAE_EVALUATOR_CONSTANTS,
        }

    def compiled_evaluator(self):
        """The :class:`~learned_constraints.constraint.compiled_mlp.CompiledEvaluator` of
        ``VAE.compiled_evaluator``, built once."""
        if self._evaluator is None:
            from .compiled_vae import build_vae_evaluator

            object.__setattr__(self, "_evaluator", build_vae_evaluator(**self.evaluator_arguments))
        return self._evaluator

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """h and dh/dq by the compiled kernels of the evaluator (NaN from a row where h is not
        finite on). X: (N, d) -> ((N, l), (N, l, d))."""
        X = np.ascontiguousarray(self._points(X))
        evaluator = self.compiled_evaluator()
        values = np.full((len(X), self.codim), np.nan)
        jacobians = np.full((len(X), self.codim, self.ambient_dim), np.nan)
        evaluator_kernels(evaluator).evaluate_many(X, values, jacobians, evaluator.floats, evaluator.ints)
        return values, jacobians

    def retry_start(self, x: np.ndarray) -> np.ndarray:
        """:meth:`retry_starts` of one start x, a float64 array of shape (d,), unchecked (for OMPL's
        per-state callbacks), shape (d,)."""
        from .compiled_vae import vae_reconstruct

        evaluator = self.compiled_evaluator()
        out = np.empty_like(x)
        vae_reconstruct(np.ascontiguousarray(x, dtype=np.float64), out, evaluator.floats, evaluator.ints)
        return out

    def retry_starts(self, X: npt.ArrayLike) -> np.ndarray:
        """Where to project again from when a projection from X (N, d) failed or left the box: the
        reconstructions D(E(q)), points of the decoded manifold where the encoder puts each q, shape (N, d)."""
        X = np.ascontiguousarray(self._points(X))
        return np.array([self.retry_start(x) for x in X]).reshape(X.shape)


__all__ = ["PlanningECoMaNN", "PlanningVAE", "load_for_planning"]
