"""A saved model read for planning: its weights, evaluated with numpy and numba, without torch.

``lc.load(path)`` rebuilds the estimator (an ``lc.ECoMaNN`` or ``lc.VAE``, torch and scikit-learn
included: seconds of imports) for training, evaluating or inspecting it. Planning needs none of
that: :func:`load_for_planning` reads the same checkpoint into a frozen :class:`PlanningECoMaNN` or
:class:`PlanningVAE`, which ``lc.LearnedConstraint`` accepts as it accepts the estimator and which
gives the same numbers (``h``, ``jacobian``, ``value_and_jacobian``, ``project``, ``near_data``,
``retry_starts``, ``mlp_layers``; see ``tests/learned_constraints/test_planning_model.py``)::

    model = lc.load_for_planning("upright.npz")      # numpy + numba only
    constraint = lc.LearnedConstraint(model)          # the same compiled kernels as lc.load's

The reader mirrors each estimator's ``_checkpoint_arrays``/``_from_checkpoint`` and the constants
its planning methods use; a test holds them to the estimators' own.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from ..checkpoints import MODEL_KINDS, read_checkpoint
from ..data_coverage import DataCoverage
from ..data_files import data_hash
from ..exceptions import CheckpointError, InvalidOption
from ..newton import project_with_options
from ..validation import check_samples

Layers = list[tuple[np.ndarray, np.ndarray]]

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
FEATURE_ARRAY_PREFIX = "features_"
"""Checkpoint arrays of ECoMaNN's kinematic features carry this prefix."""
# Mirrors of the VAE's constants (tests/learned_constraints/test_planning_model.py holds them equal).
VAE_EVALUATOR_CONSTANTS = {
    "damping": 1e-10,  # vae.GRAM_DAMPING
    "max_step": 1.0,  # vae.MAX_LATENT_STEP
    "tolerance": 1e-11,  # vae.FOOT_TOLERANCE
    "halvings": 8,  # vae.FOOT_HALVINGS
    "small_step": 1e-6,  # vae.FOOT_SMALL_STEP
}
"""The constants ``VAE.compiled_evaluator`` passes to ``build_vae_evaluator`` (besides the radius,
``vae.latent_radius(m) = sqrt(m) + 4``)."""


def load_for_planning(path: str | os.PathLike) -> PlanningECoMaNN | PlanningVAE:
    """The model saved at ``path``, read for planning: numpy and numba only, never torch.

    Never executes code from the file (see :func:`~learned_constraints.checkpoints.read_checkpoint`).

    Raises:
        CheckpointError: The file is missing, corrupt, not ours, or of a kind this version cannot read.
    """
    meta, arrays = read_checkpoint(path)
    kind = meta.get("kind")
    readers = {"ecomann": PlanningECoMaNN, "vae": PlanningVAE}
    if kind not in readers:
        raise CheckpointError(
            f"'{path}' holds a model of kind {kind!r}, which this version cannot load "
            f"(known: {', '.join(sorted(MODEL_KINDS))})."
        )
    try:
        return readers[kind].from_checkpoint(meta, arrays, Path(path))
    except (KeyError, ValueError, TypeError, IndexError) as error:
        detail = " ".join(str(error).split())
        raise CheckpointError(f"Model file '{path}' is incomplete or corrupt: {detail}.") from None


def _domain(meta: dict, ambient_dim: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The projection box of ``LearnedManifold._read_domain``; ``None`` for a checkpoint without one."""
    if "domain" not in meta:
        return None
    lower = np.asarray(meta["domain"]["lower"], dtype=np.float64)
    upper = np.asarray(meta["domain"]["upper"], dtype=np.float64)
    if lower.shape != (ambient_dim,) or upper.shape != lower.shape or not (lower <= upper).all():
        raise ValueError(f"domain bounds of shapes {lower.shape}, {upper.shape} do not fit d = {ambient_dim}")
    return lower, upper


def _numbered_layers(arrays: dict[str, np.ndarray], name: str) -> Layers:
    """``[(arrays[name(0, "weight")], arrays[name(0, "bias")]), ...]`` for as many layers as there are."""
    layers, index = [], 0
    while name.format(index=index, part="weight") in arrays:
        weight = np.asarray(arrays[name.format(index=index, part="weight")], dtype=np.float64)
        bias = np.asarray(arrays[name.format(index=index, part="bias")], dtype=np.float64)
        if (
            weight.ndim != 2
            or bias.shape != (weight.shape[0],)
            or (layers and layers[-1][0].shape[0] != weight.shape[1])
        ):
            raise ValueError(f"layer {index} has a weight of shape {weight.shape} and a bias of shape {bias.shape}")
        layers.append((weight, bias))
        index += 1
    if not layers:
        raise ValueError(f"no network layers ({name.format(index=0, part='weight')})")
    return layers


@dataclass(frozen=True, eq=False)
class _PlanningModel:
    """What every model read for planning has: d, l, the source file, the box and the projection."""

    ambient_dim: int
    codim: int
    path: Path | None
    domain_: tuple[np.ndarray, np.ndarray] | None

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

    def __repr__(self) -> str:
        return f"{type(self).__name__}(d={self.ambient_dim}, l={self.codim}, path={str(self.path)!r})"


@dataclass(frozen=True, eq=False)
class PlanningECoMaNN(_PlanningModel):
    """A saved ECoMaNN for planning: h(q) = output_scale * MLP((q - offset) / scale), or of the
    normalised site-pose features phi(q) (``features_``), as ``lc.ECoMaNN`` evaluates it.

    Attributes:
        ambient_dim, codim: d and l.
        path: The model file.
        domain_: The training data's box ``(lower (d,), upper (d,))``, or ``None``.
        layers: The network as saved, ``[(W (out, in), b (out,)), ...]`` (normalised units).
        input_offset_, input_scale_, output_scale_: The normalisation (see ``lc.ECoMaNN``).
        features_: The :class:`~learned_constraints.kinematic_features.KinematicFeatures`, or ``None``.
        feature_offset_, feature_scale_: Their normalisation (``None`` without features).
        samples_: The training samples, shape (N, d), or ``None`` for a model saved without them.
        coverage: Distances to ``samples_`` (:class:`~learned_constraints.data_coverage.DataCoverage`),
            or ``None``.
        affine_fit_: The :class:`~learned_constraints.constraint.affine.AffineFit` ECoMaNN tried,
            or ``None``.
    """

    layers: Layers = ()
    input_offset_: np.ndarray | None = None
    input_scale_: float = 1.0
    output_scale_: float = 1.0
    features_: Any = None
    feature_offset_: np.ndarray | None = None
    feature_scale_: float | None = None
    samples_: np.ndarray | None = None
    coverage: DataCoverage | None = None
    affine_fit_: Any = None

    @classmethod
    def from_checkpoint(cls, meta: dict, arrays: dict[str, np.ndarray], path: Path | None = None) -> PlanningECoMaNN:
        """Mirror of ``ECoMaNN._from_checkpoint`` for what planning uses."""
        ambient_dim, codim = int(meta["ambient_dim"]), int(meta["codim"])
        layers = _numbered_layers(arrays, "layer{index}_{part}")
        features = feature_offset = feature_scale = None
        if meta.get("features") is not None:
            from ..kinematic_features import KinematicFeatures  # mujoco: only for models on site poses

            prefix = FEATURE_ARRAY_PREFIX
            feature_arrays = {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
            features = KinematicFeatures.from_checkpoint(meta["features"], feature_arrays)
            feature_offset = np.asarray(arrays["feature_offset"], dtype=np.float64)
            feature_scale = float(meta["feature_scale"])
            if feature_offset.shape != (features.n_features,):
                raise ValueError(f"feature_offset has shape {feature_offset.shape}, expected ({features.n_features},)")
        n_inputs = ambient_dim if features is None else features.n_features
        if layers[0][0].shape[1] != n_inputs or layers[-1][0].shape[0] != codim:
            raise ValueError(f"the network maps {layers[0][0].shape[1]} inputs to {layers[-1][0].shape[0]} outputs")
        offset = np.asarray(arrays["input_offset"], dtype=np.float64)
        if offset.shape != (ambient_dim,):
            raise ValueError(f"input_offset has shape {offset.shape}, expected ({ambient_dim},)")
        samples = None
        if "samples" in arrays:
            samples = np.asarray(arrays["samples"], dtype=np.float64)
            if data_hash(samples) != str(meta["data_hash"]):
                raise ValueError("the stored training samples do not match the data hash")
        affine_fit = None
        if meta.get("affine_fit") is not None:
            from .affine import AffineFit

            affine_fit = AffineFit.from_json(meta["affine_fit"])
        return cls(
            affine_fit_=affine_fit,
            ambient_dim=ambient_dim,
            codim=codim,
            path=path,
            domain_=_domain(meta, ambient_dim),
            layers=layers,
            input_offset_=offset,
            input_scale_=float(meta["normalisation"]["scale"]),
            output_scale_=float(meta["normalisation"]["output_scale"]),
            features_=features,
            feature_offset_=feature_offset,
            feature_scale_=feature_scale,
            samples_=samples,
            coverage=None if samples is None else DataCoverage(samples),
        )

    @classmethod
    def from_estimator(cls, model) -> PlanningECoMaNN:
        """The planning view of a fitted ``lc.ECoMaNN`` (its weights as they are now)."""
        samples = model.samples_
        return cls(
            affine_fit_=model.affine_fit_,
            ambient_dim=model.ambient_dim_,
            codim=model.codim_,
            path=None,
            domain_=model.domain_,
            layers=model.network_.numpy_weights(),
            input_offset_=model.input_offset_,
            input_scale_=model.input_scale_,
            output_scale_=model.output_scale_,
            features_=model.features_,
            feature_offset_=model.feature_offset_,
            feature_scale_=model.feature_scale_,
            samples_=samples,
            coverage=None if samples is None else DataCoverage(samples),
        )

    def mlp_layers(self) -> Layers:
        """The network with the normalisation folded in, as ``ECoMaNN.mlp_layers`` (float64 copies)."""
        layers = [(weight.copy(), bias.copy()) for weight, bias in self.layers]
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
        for weight, bias in self.layers[:-1]:
            hidden = np.tanh(hidden @ weight.T + bias)
            tangents = (weight @ tangents) * (1.0 - hidden**2)[:, :, None]
        weight, bias = self.layers[-1]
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
        per-state callbacks), shape (d,)."""
        if self.coverage is None:
            return x.copy()
        out = np.empty_like(x)
        _pull_toward_nearest_sample(x, self.samples_, RETRY_REACH_SHARE * self.output_scale_, out)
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
        points = self._points(X)
        if self.coverage is None:
            return np.ones(len(points), dtype=bool)
        near = self.coverage.distance(points) <= NEAR_DATA_SPACINGS * self.coverage.median_spacing
        return near & ~self.leaves_constants(points)

    def leaves_constants(self, X: npt.ArrayLike) -> np.ndarray:
        """Whether each point of X (N, d) leaves a direction the demonstrations keep constant, where an
        affine h vanishes away from the manifold (see
        :meth:`~learned_constraints.constraint.affine.AffineFit.off_constraint`), shape (N,) bool; all
        ``False`` for a network."""
        points = self._points(X)
        if len(self.layers) != 1 or self.affine_fit_ is None:
            return np.zeros(len(points), dtype=bool)
        inputs = points if self.features_ is None else self.features_.value_and_jacobian(points)[0]
        return self.affine_fit_.off_constraint(inputs)


@numba.njit(cache=True, nogil=True)
def _pull_toward_nearest_sample(x: np.ndarray, samples: np.ndarray, reach: float, out: np.ndarray) -> None:
    """out (d,) = s + min(1, reach / |x - s|) (x - s), s the row of samples (N, d) nearest x (d,)."""
    nearest, best = 0, np.inf
    for row in range(samples.shape[0]):
        squared = 0.0
        for column in range(samples.shape[1]):
            offset = x[column] - samples[row, column]
            squared += offset * offset
        if squared < best:
            nearest, best = row, squared
    shrink = min(1.0, reach / max(np.sqrt(best), np.finfo(np.float64).tiny))
    for column in range(samples.shape[1]):
        out[column] = samples[nearest, column] + shrink * (x[column] - samples[nearest, column])


@dataclass(frozen=True, eq=False)
class PlanningVAE(_PlanningModel):
    """A saved VAE for planning: its constraint (normal-space residual to the decoded foot point) by
    the numba evaluator ``VAE.compiled_evaluator`` builds, from the same weights.

    Attributes:
        ambient_dim, codim, path, domain_: As :class:`PlanningECoMaNN`'s.
        evaluator_arguments: The keyword arguments of
            :func:`~learned_constraints.constraint.compiled_vae.build_vae_evaluator`.
    """

    evaluator_arguments: dict | None = None

    @classmethod
    def from_checkpoint(cls, meta: dict, arrays: dict[str, np.ndarray], path: Path | None = None) -> PlanningVAE:
        """Mirror of ``VAE._from_checkpoint`` and ``VAE.compiled_evaluator``."""
        d, m, codim = int(meta["ambient_dim"]), int(meta["latent_dim"]), int(meta["codim"])
        if codim != d - m:
            raise ValueError(f"codim {codim} != ambient_dim {d} - latent_dim {m}")
        if codim == 0:
            raise InvalidOption(
                f"This VAE has latent_dim = d = {d}: it generates a full-dimensional region, not a manifold, "
                "so it has no equality constraint to plan on. Refit with latent_dim < d."
            )
        arguments = {
            "encoder": _numbered_layers(arrays, "encoder/{index}/{part}"),
            "decoder": _numbered_layers(arrays, "decoder/{index}/{part}"),
            "mean": np.asarray(arrays["mean"], dtype=np.float64),
            "scale": np.asarray(arrays["scale"], dtype=np.float64),
            "latent_dim": m,
            "refinement_steps": int(meta["refinement_steps"]),
            "reference_normals": np.asarray(arrays["reference_normals"], dtype=np.float64),
            "radius": float(np.sqrt(m) + 4.0),
            **VAE_EVALUATOR_CONSTANTS,
        }
        model = cls(ambient_dim=d, codim=codim, path=path, domain_=_domain(meta, d), evaluator_arguments=arguments)
        object.__setattr__(model, "_evaluator", None)
        return model

    def compiled_evaluator(self):
        """The numba-jitted ``f(x (d,), h_out (l,), J_out (l, d))`` of ``VAE.compiled_evaluator``, built once."""
        if self._evaluator is None:
            from .compiled_vae import build_vae_evaluator

            object.__setattr__(self, "_evaluator", build_vae_evaluator(**self.evaluator_arguments))
        return self._evaluator

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """h and dh/dq by the compiled evaluator, point by point. X: (N, d) -> ((N, l), (N, l, d))."""
        X = np.ascontiguousarray(self._points(X))
        evaluate = self.compiled_evaluator()
        values = np.empty((len(X), self.codim))
        jacobians = np.empty((len(X), self.codim, self.ambient_dim))
        for row in range(len(X)):
            evaluate(X[row], values[row], jacobians[row])
        return values, jacobians


__all__ = ["PlanningECoMaNN", "PlanningVAE", "load_for_planning"]
