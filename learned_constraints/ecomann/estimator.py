"""ECoMaNN: an equality-constraint manifold neural network learned from on-manifold samples.

``ECoMaNN(...).fit(X)`` normalises the samples, estimates local tangent and normal spaces (local
PCA), orients the normal frames consistently (spanning-tree Procrustes alignment), augments the
data with labelled off-manifold points along the normals (plus far-field points over the
bounding box), and trains a tanh MLP h with the norm-level, Jacobian-alignment and siamese losses
(see :mod:`~learned_constraints.ecomann.losses`), selecting the epoch by validation loss. Then it mines spurious
zeros: random box points are projected with the model, those that end far from the data become
far-field points, and training goes on (a few rounds, until hardly any are found). Last, float64
Gauss-Newton iterations move the zero set onto the samples (:mod:`.zero_set_refinement`). The result
behaves as a learned constraint: ``h``, ``jacobian``, ``project``, ``save`` (from
:class:`.LearnedManifold`) and ``mlp_layers`` for compiled evaluation.

h is trained in normalised coordinates and rescaled to data units, so ||h(q)|| approximates the
distance of q to the manifold [data units] near the data.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from functools import partial
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from scipy.spatial import cKDTree

from ..constraint.planning_model import NEAR_DATA_SPACINGS, PlanningECoMaNN
from ..data_coverage import DataCoverage
from ..data_files import data_hash
from ..exceptions import DimensionMismatch, InvalidData, InvalidOption
from ..kinematic_features import KinematicFeatures
from ..learned_manifold import EVALUATION_CHUNK, LearnedManifold
from ..model_states import ECOMANN_STATE
from ..networks import TanhMLP
from ..newton import project_points
from ..training import TrainingOptions, resolve_device, train_module
from ..validation import check_demonstration_labels, check_samples
from .affine_fit import AffineFit, fit_affine_constraint
from .augmentation import AugmentedData, augment, far_field_points, nearest_sample_offsets
from .local_pca import LocalPCA, check_codim, default_n_neighbors, feature_normal_bases
from .losses import ECoMaNNLossWeights, ecomann_loss, mlp_value_and_jacobian
from .normal_alignment import align_normal_bases, align_to_feature_directions
from .zero_set_refinement import refine_zero_set

AUGMENTATION_REACH = 1.0
"""Default reach of the off-manifold copies, n_levels * epsilon, in normalised units (the data's
RMS spread per axis is 1), before clipping n_levels to [MIN_LEVELS, MAX_LEVELS]."""
MIN_LEVELS, MAX_LEVELS = 2, 9
AUTHORS_HIDDEN_SIZES = (36, 24, 18, 10)
"""The authors' widths: the default on plain coordinates, and with ``features`` for d <= 3 (see
:func:`default_hidden_sizes`)."""
WIDE_HIDDEN_SIZES = (64, 64, 64)
"""The default with ``features`` (site poses) for d > 3 joints (see :func:`default_hidden_sizes`).
``python -m benchmarks.ecomann_accuracy`` measures the defaults' projection success."""
TRAINING_DTYPE = torch.float32
"""Training runs in float32 (the fitted network is float64): it is faster per step than float64 on
a CPU, and the losses need no more than float32's resolution (about 1e-7, relative)."""
MINING_PROBES = 2000
"""Box probes projected per mining round."""
MINING_STOP_SHARE = 0.01
"""Mining stops once fewer than this share of the probes converge far from the data."""
FEATURE_EPSILON_SHARE = 0.225
"""With ``features`` the default epsilon is this share of the tangent spread, so that the
:data:`FEATURE_LEVELS` levels reach 0.9 of it. Their normals are exact (see
:func:`~learned_constraints.ecomann.local_pca.feature_normal_bases`), so the labelled copies can hug the
manifold; local PCA's noisy normals need the wider reach. ``python -m benchmarks.feature_inputs``
trains with it and measures what the features gain (docs/results.md)."""
FEATURE_LEVELS = 4
"""With ``features`` the default n_levels: with :data:`FEATURE_EPSILON_SHARE` the copies reach 0.9
of the tangent spread. Each level adds copies per sample, and the time per training step grows with
them. ``python -m benchmarks.ecomann_accuracy`` and ``python -m benchmarks.planning`` measure the
models and plans at this default."""
MAX_VALIDATION_SAMPLES = 1000
"""At most this many samples (with their copies) are held out to pick the epoch: they are
evaluated after every epoch, so the cap bounds what validation costs on a large dataset."""
MIN_STEPS, MIN_EPOCHS = 1_000, 5
"""With ``epochs=None``: train for at least this many mini-batch steps and this many epochs."""


class ECoMaNN(LearnedManifold):
    """Learn an equality constraint h(q) = 0, h: R^d -> R^l, from samples of its zero set.

    Args:
        codim: l, the number of constraints; ``None`` estimates it from local PCA.
        hidden_sizes: Widths of the tanh hidden layers; ``()``: none, an affine h of the inputs
            (see :meth:`fit`); ``None``: the affine h where it explains the data, else (64, 64, 64)
            with ``features`` for d > 3, and the authors' (36, 24, 18, 10) otherwise (see
            :func:`default_hidden_sizes`).
        n_neighbors: K for local PCA; ``None``: ``max(10, 2 d)`` (see
            :func:`~learned_constraints.ecomann.local_pca.default_n_neighbors`).
        epsilon: Step between augmentation levels [data units]; ``None``: the RMS local tangent
            spread of the data (sqrt of the mean tangent eigenvalue), 0.225 of it with
            ``features`` (:data:`FEATURE_EPSILON_SHARE`).
        n_levels: Augmentation levels; ``None``: ``round(1.0 / epsilon)`` in normalised units,
            clipped to [2, 9], or :data:`FEATURE_LEVELS` with ``features``.
        epochs: Maximum training epochs; ``None``: enough for at least 1 000 mini-batch steps,
            and at least 5 epochs (small datasets get more epochs, each of fewer steps).
        max_points_per_epoch: An epoch visits a fresh random subset of the samples holding at
            most this many points (samples times their copies), which bounds the time per epoch
            on large datasets; ``None`` visits every sample.
        batch_size: Samples per mini-batch (each brings its augmented copies).
        learning_rate: Adam step size.
        validation_fraction: Share of the samples (with their copies) held out to pick the epoch,
            at most :data:`MAX_VALIDATION_SAMPLES` of them.
        patience: Early stopping after this many epochs without improvement; ``None`` never.
        loss_weights: Term weights; ``None``: all 1.
        mining_rounds: After training, at most this many rounds of: project 2000 random box
            points with the model, turn the zeros found far from the data into far-field points,
            train on (a third of the epochs more). Stops as soon as fewer than 1 % of the probes
            end far from the data, so a model without spurious zeros costs one batch of
            projections. 0 turns mining off; there is none with ``features``.
        refinement_iterations: At most this many float64 Gauss-Newton iterations after training,
            which move the zero set onto the samples while keeping the levels around it (see
            :mod:`~learned_constraints.ecomann.zero_set_refinement`); 0 leaves the trained network as it is.
        features: What the network sees of q: ``None``, q itself; or a robot's
            :class:`~learned_constraints.kinematic_features.KinematicFeatures`, the poses of named
            sites (forward kinematics, stored in the checkpoint). A constraint on a site's pose
            (keep the cup upright) is simple in those, however it twists the joint space. The
            local PCA, the off-manifold copies and h's units stay in joint space. With features
            there are no far-field points and no mining: the true constraint holds wherever the
            sites are posed so, in joint space far beyond the demonstrations (every other arm
            configuration that holds the cup upright), so a point far from every sample is not off
            it, and the far-field labels (its distance to the nearest sample) and the mined zeros
            would teach h wrong values there (``python -m benchmarks.ecomann_accuracy`` measures
            the site-pose datasets).
        progress: Show a progress bar on stderr.
        device: Where the mini-batch training runs: ``"cpu"``, ``"cuda"`` or ``"auto"`` (a GPU
            where torch sees one; see :func:`~learned_constraints.training.resolve_device`). The
            rest of ``fit`` (local PCA, mining, refinement) runs on the CPU, and the fitted model
            is a float64 CPU network either way: its checkpoint and its planning do not depend on it.
        seed: Seeds initialisation, augmentation, split and batch order.

    Attributes:
        network_: The trained :class:`.TanhMLP` on normalised inputs (normalised q, or normalised
            features with ``features``).
        features_: ``features`` (or ``None``).
        feature_offset_, feature_scale_: The features' normalisation, as ``input_offset_`` and
            ``input_scale_`` are q's (``None`` without features).
        input_offset_: Subtracted from q before the network, shape (d,).
        input_scale_: q is divided by it after the offset [data units].
        output_scale_: The network output is multiplied by it, n_levels * epsilon [data units].
        ambient_dim_: d, the ambient dimension.
        codim_: l, the number of constraints.
        n_neighbors_: K used (0 for the affine h).
        codim_scores_: Local PCA's log-gap score of each l (the affine fit's rank values for the affine
            h), ``None`` for a model saved before checkpoints stored them.
        augmentation_kept_fraction_: Share of the off-manifold copies kept (``None`` likewise).
        epsilon_: Level step used [data units].
        n_levels_: Levels used.
        hidden_sizes_: The hidden widths used (``hidden_sizes`` or the default for d).
        mined_points_: Spurious zeros found per mining round, list of ints.
        refinement_: What the zero-set refinement did (a
            :class:`~learned_constraints.ecomann.zero_set_refinement.RefinementReport`), ``None`` without one.
        history_: Per-epoch losses, list of dicts (``train_loss``, ``validation_loss``, terms).
        best_epoch_: The epoch kept (0-based).
        training_seconds_: Wall time of ``fit`` [s].
        interrupted_: Training was stopped by Ctrl-C (the best epoch so far is kept).
        data_hash_: SHA-256 of the training samples.
        demonstration_names_: The demonstrations fitted on, in order (empty without ``demonstrations``).
        n_demonstrations_: Their number (1 without ``demonstrations``).
        set_aside_: The samples set aside as off the constraint, shape (N,) bool (only the affine
            fit sets samples aside).
        affine_fit_: The affine fit tried (an :class:`~learned_constraints.constraint.affine.AffineFit`:
            whether it was accepted and why not), ``None`` if none was tried.
        n_features_in_: d (scikit-learn's name).
        samples_: The training samples, shape (N, d) [data units]; ``project`` retries landings
            far from them. ``None`` for a model saved before checkpoints stored them.
        domain_: The training data's box (see :class:`~learned_constraints.learned_manifold.LearnedManifold`).

    :data:`~learned_constraints.model_states.ECOMANN_STATE` declares these attributes: what a
    checkpoint holds, and what ``lc.load_for_planning`` reads of it.
    """

    checkpoint_kind = "ecomann"
    fitted_state = ECOMANN_STATE

    def __init__(
        self,
        codim: int | None = None,
        hidden_sizes: Sequence[int] | None = None,
        n_neighbors: int | None = None,
        epsilon: float | None = None,
        n_levels: int | None = None,
        epochs: int | None = None,
        max_points_per_epoch: int | None = 200_000,
        batch_size: int = 16,
        learning_rate: float = 3e-3,
        validation_fraction: float = 0.15,
        patience: int | None = 8,
        loss_weights: ECoMaNNLossWeights | None = None,
        mining_rounds: int = 8,
        refinement_iterations: int = 50,
        features: KinematicFeatures | None = None,
        progress: bool = True,
        device: str = "cpu",
        seed: int = 0,
    ) -> None:
        self.codim = codim
        self.hidden_sizes = hidden_sizes
        self.n_neighbors = n_neighbors
        self.epsilon = epsilon
        self.n_levels = n_levels
        self.epochs = epochs
        self.max_points_per_epoch = max_points_per_epoch
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.validation_fraction = validation_fraction
        self.patience = patience
        self.loss_weights = loss_weights
        self.mining_rounds = mining_rounds
        self.refinement_iterations = refinement_iterations
        self.features = features
        self.progress = progress
        self.device = device
        self.seed = seed

    @property
    def codim(self) -> int | None:
        """l: the fitted number of constraints once fitted; before that the requested ``codim``.

        The constructor argument and the fitted model's ``codim`` (the public interface: l) share a name; the
        argument stays available, unchanged, as ``get_params()["codim"]``.
        """
        return self.codim_ if hasattr(self, "codim_") else self._requested_codim

    @codim.setter
    def codim(self, value: int | None) -> None:
        self._requested_codim = value

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor arguments as given (scikit-learn's), with ``codim`` as requested, not fitted."""
        params = super().get_params(deep=deep)
        params["codim"] = self._requested_codim
        return params

    def _json_params(self) -> dict[str, Any]:
        """:meth:`get_params` in JSON types (loss weights as a dict, widths as a list)."""
        params = self.get_params()
        if params["hidden_sizes"] is not None:
            params["hidden_sizes"] = [int(size) for size in params["hidden_sizes"]]
        if params["loss_weights"] is not None:
            params["loss_weights"] = asdict(params["loss_weights"])
        params.pop("features")  # stored as the fitted features_
        return params

    @classmethod
    def _params_from_json(cls, params: dict, fitted: dict) -> dict:
        """The constructor arguments of :meth:`_json_params`'s output, ``features`` from the fitted ``features_``."""
        params = dict(params)
        if params.get("hidden_sizes") is not None:
            params["hidden_sizes"] = tuple(params["hidden_sizes"])
        if params.get("loss_weights") is not None:
            params["loss_weights"] = ECoMaNNLossWeights(**params["loss_weights"])
        return {**params, "features": fitted["features_"]}

    # -- fitting ----------------------------------------------------------------------------
    def _hidden_sizes_for(self, ambient_dim: int):
        """``hidden_sizes``, or the default widths for d = ``ambient_dim`` when it is ``None``."""
        if self.hidden_sizes is not None:
            return self.hidden_sizes
        return default_hidden_sizes(ambient_dim, self.features is not None)

    def _check_options(self, n_points: int, ambient_dim: int) -> TrainingOptions:
        check_codim(self._requested_codim, ambient_dim)
        try:
            sizes = list(self._hidden_sizes_for(ambient_dim))
        except TypeError:  # not a sequence, e.g. a bare int
            sizes = None
        if sizes is None or not all(isinstance(size, (int, np.integer)) and size >= 1 for size in sizes):
            raise InvalidOption(
                f"hidden_sizes must be a sequence of integers >= 1 (empty: an affine h), or None; "
                f"got {self.hidden_sizes!r}."
            )
        if self.epsilon is not None and not (
            isinstance(self.epsilon, (int, float)) and np.isfinite(self.epsilon) and self.epsilon > 0
        ):
            raise InvalidOption(f"epsilon must be > 0 and finite, or None; got {self.epsilon!r}.")
        if self.n_levels is not None and not (isinstance(self.n_levels, (int, np.integer)) and self.n_levels >= 1):
            raise InvalidOption(f"n_levels must be an integer >= 1 or None, got {self.n_levels!r}.")
        if self.loss_weights is not None and not isinstance(self.loss_weights, ECoMaNNLossWeights):
            raise InvalidOption(f"loss_weights must be an ECoMaNNLossWeights or None, got {self.loss_weights!r}.")
        if not (isinstance(self.mining_rounds, (int, np.integer)) and self.mining_rounds >= 0):
            raise InvalidOption(f"mining_rounds must be an integer >= 0, got {self.mining_rounds!r}.")
        iterations = self.refinement_iterations
        if not (isinstance(iterations, (int, np.integer)) and iterations >= 0):
            raise InvalidOption(f"refinement_iterations must be an integer >= 0, got {iterations!r}.")
        if not isinstance(self.seed, (int, np.integer)):
            raise InvalidOption(f"seed must be an integer, got {self.seed!r}.")
        n_neighbors = default_n_neighbors(ambient_dim) if self.n_neighbors is None else self.n_neighbors
        if isinstance(n_neighbors, (int, np.integer)) and n_points < n_neighbors + 1:
            raise InvalidData(
                f"X has {n_points} points, but ECoMaNN's local PCA with K={n_neighbors} neighbours needs at "
                f"least {n_neighbors + 1}. Provide more samples or lower n_neighbors."
            )
        limit = self.max_points_per_epoch
        if limit is not None and not (isinstance(limit, (int, np.integer)) and limit >= 1):
            raise InvalidOption(f"max_points_per_epoch must be an integer >= 1 or None, got {limit!r}.")
        return TrainingOptions(
            epochs=1 if self.epochs is None else self.epochs,
            batch_size=self.batch_size,
            learning_rate=self.learning_rate,
            validation_fraction=self.validation_fraction,
            max_validation_rows=MAX_VALIDATION_SAMPLES,
            patience=self.patience,
            lr_patience=3,
            seed=int(self.seed),
            progress=bool(self.progress),
            description="ECoMaNN",
        )

    def fit(self, X: npt.ArrayLike, y: None = None, demonstrations: npt.ArrayLike | None = None) -> ECoMaNN:
        """Learn h from samples of the manifold: recorded demonstrations, noisy or exact.

        With ``hidden_sizes=None`` (the default) the simplest h that explains the data is tried
        first: an affine function of the network's inputs (the site-pose features, or q), fitted by
        :func:`~learned_constraints.ecomann.affine_fit.fit_affine_constraint` with the points off the
        constraint set aside, and kept only if held-out whole demonstrations satisfy it as well as
        the fitted ones (``hidden_sizes=()`` asks for it alone). Otherwise the network is trained as
        described in the module docstring.

        Args:
            X: Samples on the manifold, shape (N, d), d >= 2.
            y: Ignored (scikit-learn's signature).
            demonstrations: The demonstration each sample came from, shape (N,) (str or int), or
                ``None`` (one demonstration). Held-out checks hold out whole demonstrations.

        Returns:
            self.

        Raises:
            InvalidData: X not 2-D, NaN/inf, d < 2, all points equal, fewer than K + 1 points, a
                demonstration of one sample, or l cannot be told from the data (pass ``codim``).
            InvalidOption: An option out of range (e.g. codim >= d or < 1).
        """
        started = time.perf_counter()
        X = check_samples(X)
        n_points, ambient_dim = X.shape
        if ambient_dim < 2:
            raise InvalidData(f"X has d={ambient_dim}; learning a constraint needs d >= 2.")
        groups, names = check_demonstration_labels(demonstrations, n_points)
        self.demonstration_names_ = names if demonstrations is not None else ()
        training_options = self._check_options(n_points, ambient_dim)
        device = resolve_device(self.device)
        offset, scale, normalised = _normalise(X)
        self.input_offset_, self.input_scale_ = offset, scale
        sample_features = self._set_features(X)
        self.set_aside_ = np.zeros(n_points, dtype=bool)
        self.affine_fit_ = None
        if self.hidden_sizes is None or tuple(self.hidden_sizes) == ():
            inputs, input_jacobians = _inputs_and_jacobians(X, sample_features)
            affine = fit_affine_constraint(inputs, input_jacobians, groups, self._requested_codim)
            if affine.accepted and self._requested_codim is None:
                affine = _check_affine_dimension(affine, normalised, groups, self.n_neighbors)
            self.affine_fit_ = affine
            if affine.accepted:
                return self._fit_affine(X, affine, sample_features, started)
            if self.hidden_sizes is not None:
                raise InvalidData(f"No affine constraint fits the data: {affine.reason}. Use hidden_sizes=None.")
        rng = np.random.default_rng(self.seed)
        training_set = self._training_set(normalised, scale, rng, sample_features, groups).to(device)
        training_options = self._epoch_options(training_options, n_points, training_set.augmented.n_slots)
        hidden_sizes = list(self._hidden_sizes_for(ambient_dim))
        generator = torch.Generator().manual_seed(int(self.seed))
        n_inputs = ambient_dim if self.features_ is None else self.features_.n_features
        network = TanhMLP(n_inputs, hidden_sizes, training_set.pca.codim_, generator=generator)
        _randomise_biases(network, generator)
        loss = self._loss_function(network, training_set, normalised)

        result = _train_in_training_dtype(network, loss, training_set.data, training_options, device, groups)
        self.network_ = network
        self.output_scale_ = float(scale * training_set.epsilon * training_set.n_levels)
        self.ambient_dim_ = ambient_dim
        self.codim_ = training_set.pca.codim_
        self._set_domain(X)
        history, best_epoch, mined, interrupted = self._mine_and_train_on(
            network, loss, training_set, training_options, result, X, normalised, rng, groups
        )
        self.refinement_ = None
        if self.refinement_iterations and not interrupted:
            inputs = normalised
            if sample_features is not None:
                inputs = (sample_features[0] - self.feature_offset_) / self.feature_scale_
            self.refinement_ = refine_zero_set(
                network, inputs, int(self.refinement_iterations), rng, progress=bool(self.progress)
            )
            interrupted = self.refinement_.interrupted
        self.hidden_sizes_ = tuple(int(size) for size in hidden_sizes)
        self.mined_points_ = mined
        self.n_neighbors_ = training_set.pca.n_neighbors_
        self.codim_scores_ = training_set.pca.gap_scores_
        self.epsilon_ = float(training_set.epsilon * scale)
        self.n_levels_ = training_set.n_levels
        self.augmentation_kept_fraction_ = training_set.augmented.kept_fraction
        self.history_ = history
        self.best_epoch_ = best_epoch
        self.interrupted_ = interrupted
        self.data_hash_ = data_hash(X)
        self.samples_ = X.copy()
        self._planning = None
        self.n_samples_ = n_points
        self.training_seconds_ = time.perf_counter() - started
        return self

    def _fit_affine(
        self, X: np.ndarray, affine: AffineFit, sample_features: tuple[np.ndarray, np.ndarray] | None, started: float
    ) -> ECoMaNN:
        """Finish ``fit`` with the affine h of ``affine``: a network without hidden layers.

        The samples set aside are not part of the model's data (``samples_``, the projection box)."""
        inliers = X[~affine.set_aside]
        n_inputs = X.shape[1] if sample_features is None else sample_features[0].shape[1]
        input_offset, input_scale = self.input_offset_, self.input_scale_
        if sample_features is not None:
            input_offset, input_scale = self.feature_offset_, self.feature_scale_
        # h = A (phi - mu) = output_scale * (W (phi - offset) / scale + b), with output_scale the data's spread.
        self.output_scale_ = float(self.input_scale_)
        network = TanhMLP(n_inputs, [], affine.codim)
        with torch.no_grad():
            layer = network.layers[0]
            layer.weight.copy_(torch.from_numpy(affine.matrix * input_scale / self.output_scale_))
            layer.bias.copy_(torch.from_numpy(affine.matrix @ (input_offset - affine.offset) / self.output_scale_))
        self.network_ = network
        self.ambient_dim_ = X.shape[1]
        self.codim_ = affine.codim
        self.set_aside_ = affine.set_aside.copy()
        self._set_domain(inliers)
        self.hidden_sizes_ = ()
        self.mined_points_ = []
        self.refinement_ = None
        self.n_neighbors_ = 0
        self.codim_scores_ = affine.rank_values
        self.epsilon_ = 0.0
        self.n_levels_ = 0
        self.augmentation_kept_fraction_ = 1.0
        self.history_ = []
        self.best_epoch_ = -1
        self.interrupted_ = False
        self.data_hash_ = data_hash(inliers)
        self.samples_ = inliers.copy()
        self._planning = None
        self.n_samples_ = len(inliers)
        self.training_seconds_ = time.perf_counter() - started
        return self

    def _set_features(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """``features_`` and the normalisation of the features over the samples X (N, d).

        Returns:
            The features at X (N, n) and their Jacobians (N, n, d), or ``None`` without features.
        """
        self.features_ = self.features
        self.feature_offset_ = self.feature_scale_ = None
        if self.features is None:
            return None
        if not isinstance(self.features, KinematicFeatures):
            raise InvalidOption(f"features must be KinematicFeatures or None, got {self.features!r}.")
        if self.features.ambient_dim != X.shape[1]:
            raise DimensionMismatch(
                f"The features take d={self.features.ambient_dim} joints ({', '.join(self.features.joint_names)}), "
                f"but X has d={X.shape[1]} columns. Give one column per planned joint, in that order."
            )
        features, jacobians = self.features.value_and_jacobian(X)
        self.feature_offset_, self.feature_scale_, _ = _normalise(features)
        return features, jacobians

    def _network_inputs(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The network's normalised features at normalised points x (M, d), and their x-Jacobians (M, n, d)."""
        dtype = points.dtype
        q = torch.as_tensor(self.input_offset_, dtype=dtype) + self.input_scale_ * points
        features, feature_jacobians = self.features_.torch_value_and_jacobian(q)
        inputs = (features - torch.as_tensor(self.feature_offset_, dtype=dtype)) / self.feature_scale_
        return inputs, feature_jacobians * (self.input_scale_ / self.feature_scale_)

    def _network_value_and_jacobian(
        self, network: TanhMLP, points: torch.Tensor, inputs: tuple[torch.Tensor, torch.Tensor] | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """h and dh/dx of the network at normalised points x (M, d): through the features if any
        (``inputs``: those of :meth:`_network_inputs` at the points, when computed already)."""
        if self.features_ is None:
            return mlp_value_and_jacobian(network, points)
        features, feature_jacobians = self._network_inputs(points) if inputs is None else inputs
        return mlp_value_and_jacobian(network, features, feature_jacobians)

    def _add_network_inputs(self, data: dict[str, torch.Tensor], prefix: str) -> None:
        """With features: ``data[prefix + "_inputs"]`` and its Jacobians at ``data[prefix + "_points"]``
        (or ``data["points"]``), computed once instead of at every step; none for no points."""
        points = data["points" if prefix == "point" else f"{prefix}_points"]
        if self.features_ is None or not points.numel():
            return
        with torch.no_grad():
            inputs, jacobians = self._network_inputs(points.reshape(-1, points.shape[-1]).to(torch.float64))
        data[f"{prefix}_inputs"] = inputs.reshape(*points.shape[:-1], -1).to(points.dtype)
        data[f"{prefix}_input_jacobians"] = jacobians.reshape(*points.shape[:-1], *jacobians.shape[1:]).to(points.dtype)

    def _training_set(
        self,
        normalised: np.ndarray,
        scale: float,
        rng: np.random.Generator,
        sample_features: tuple[np.ndarray, np.ndarray] | None = None,
        groups: np.ndarray | None = None,
    ) -> _TrainingSet:
        """Local PCA, aligned normal frames, the augmented copies and the far field, as tensors.

        ``sample_features``: the features and their Jacobians at the samples (see :meth:`_set_features`).
        ``groups``: each sample's demonstration, shape (N,) int.

        Raises:
            InvalidData: ``codim`` is None, but the neighbourhoods of local PCA lie along single
                demonstrations, so their spectra show a stroke's dimension, not the manifold's.
        """
        pca = LocalPCA(n_neighbors=self.n_neighbors, codim=self._requested_codim).fit(normalised)
        if self._requested_codim is None and groups is not None:
            _check_codim_is_told(pca, groups)
        if sample_features is None:
            aligned, _ = align_normal_bases(
                pca.normal_bases_, pca.neighbor_indices_, pca.neighbor_distances_, normalised
            )
        else:  # the normals and their frames from the features (see feature_normal_bases)
            features, jacobians = sample_features
            pca.normal_bases_, pca.tangent_bases_ = feature_normal_bases(
                features, jacobians, pca.neighbor_indices_, pca.codim_
            )
            aligned = align_to_feature_directions(pca.normal_bases_, jacobians)
        if self.epsilon is not None:
            epsilon = self.epsilon / scale
        else:
            epsilon = pca.tangent_scale_ * (1.0 if self.features_ is None else FEATURE_EPSILON_SHARE)
        if self.n_levels is not None:
            n_levels = int(self.n_levels)
        elif self.features_ is not None:
            n_levels = FEATURE_LEVELS
        else:
            n_levels = int(np.clip(round(AUGMENTATION_REACH / epsilon), MIN_LEVELS, MAX_LEVELS))
        augmented = augment(normalised, aligned, epsilon, n_levels, rng)
        n_far = 0 if self.features_ is not None else far_points_per_sample(augmented.n_slots)
        far_points, far_offsets = far_field_points(normalised, n_far, rng)
        data = {
            "points": _training_tensor(augmented.points),
            "valid": _training_tensor(augmented.valid),
            "tangent_bases": _training_tensor(pca.tangent_bases_),
            "normal_bases": _training_tensor(aligned),
            "far_points": _training_tensor(far_points),
            "far_offsets": _training_tensor(far_offsets),
        }
        self._add_network_inputs(data, "point")
        self._add_network_inputs(data, "far")
        coefficients = np.concatenate([np.zeros((1, pca.codim_)), augmented.coefficients[augmented.directions[1:]]])
        slots = {
            "mirror_slots": torch.from_numpy(augmented.mirror_slots),
            "levels": _training_tensor(augmented.levels),
            "coefficients": _training_tensor(coefficients),
        }
        return _TrainingSet(pca=pca, epsilon=epsilon, n_levels=n_levels, augmented=augmented, data=data, slots=slots)

    def _epoch_options(self, options: TrainingOptions, n_points: int, n_slots: int) -> TrainingOptions:
        """``options`` with the epoch count and the rows an epoch visits (see ``epochs``, ``max_points_per_epoch``)."""
        n_training = n_points - min(int(round(self.validation_fraction * n_points)), MAX_VALIDATION_SAMPLES)
        rows_per_epoch = None
        if self.max_points_per_epoch is not None:
            rows_per_epoch = max(1, int(self.max_points_per_epoch) // n_slots)
            n_training = min(n_training, rows_per_epoch)
        epochs = self.epochs
        if epochs is None:
            steps_per_epoch = max(1, -(-n_training // int(self.batch_size)))
            epochs = max(MIN_EPOCHS, -(-MIN_STEPS // steps_per_epoch))
        return replace(options, epochs=int(epochs), max_rows_per_epoch=rows_per_epoch)

    def _loss_function(self, network: TanhMLP, training_set: _TrainingSet, normalised: np.ndarray):
        """The mini-batch loss of :func:`ecomann_loss` for this network and data."""
        weights = self.loss_weights or ECoMaNNLossWeights()
        tree = cKDTree(normalised)
        samples = _training_tensor(normalised).to(training_set.device)
        normal_bases = training_set.data["normal_bases"]

        def nearest_sample(points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            _, index = tree.query(points.cpu().numpy(), k=1)
            index = torch.from_numpy(index).to(points.device)
            return samples[index], normal_bases[index]

        landing = nearest_sample if weights.far_landing > 0 else None
        output_levels, epsilon = float(training_set.n_levels), training_set.epsilon

        # One unit of network output stands for the full reach n_levels * epsilon, so that the
        # targets are O(1) whatever the dataset's epsilon.
        value_and_jacobian = partial(self._network_value_and_jacobian, network)

        def loss(batch):
            return ecomann_loss(value_and_jacobian, batch, training_set.slots, output_levels, epsilon, weights, landing)

        return loss

    def _mine_and_train_on(
        self, network, loss, training_set: _TrainingSet, options: TrainingOptions, result, X, normalised, rng, groups
    ) -> tuple[list[dict], int, list[int], bool]:
        """Mining rounds after the first training (see ``mining_rounds``).

        Returns:
            ``(history, best_epoch, mined points per round, interrupted)`` over all the training.
        """
        history, best_epoch = list(result.history), result.best_epoch
        mined = []
        if not training_set.data["far_points"].shape[1]:  # mined zeros replace far-field points: none with features
            return history, best_epoch, mined, result.interrupted
        tree = cKDTree(normalised)
        # Sparse samples (a robot's demonstrations in 7 joints) may lie farther apart than the reach:
        # a zero between two of them is the manifold, not a spurious one.
        spacing = float(np.median(tree.query(normalised, k=2)[0][:, 1]))
        far_radius = max(training_set.reach, NEAR_DATA_SPACINGS * spacing)
        for _ in range(int(self.mining_rounds)):
            if result.interrupted:
                break
            n_mined = self._mine_spurious_zeros(X, normalised, tree, training_set.data, far_radius, rng)
            mined.append(n_mined)
            if n_mined < MINING_STOP_SHARE * MINING_PROBES:
                break
            extra = replace(options, epochs=max(1, options.epochs // 3))
            result = _train_in_training_dtype(network, loss, training_set.data, extra, training_set.device, groups)
            offset_epochs = len(history)
            if result.best_epoch >= 0:
                best_epoch = offset_epochs + result.best_epoch
            history.extend(
                {**record, "epoch": offset_epochs + index, "mined_points": n_mined}
                for index, record in enumerate(result.history)
            )
        return history, best_epoch, mined, result.interrupted

    def _mine_spurious_zeros(
        self, X: np.ndarray, normalised: np.ndarray, tree: cKDTree, data: dict, far_radius: float, rng
    ) -> int:
        """Project box probes with the current model; zeros far from the data become far-field points.

        Far-field points drawn at random rarely fall near a spurious zero set when l > 1 (it is
        thin), but projections find it. Each converged probe farther than ``far_radius`` from
        every sample (``tree``: a KD-tree of the normalised samples) replaces a random far-field
        point, labelled with its offset from the nearest sample. Returns the number of such points.
        """
        lower, upper = X.min(axis=0), X.max(axis=0)
        probes = rng.uniform(lower, upper, size=(MINING_PROBES, X.shape[1]))
        # The plain Gauss-Newton projection, no box and no retry: the spurious zeros it finds anywhere.
        projected, converged = project_points(self._network_h_and_jacobian, probes, max_iter=50)
        spots = (projected[converged] - self.input_offset_) / self.input_scale_
        offsets = nearest_sample_offsets(tree, normalised, spots)
        far = np.linalg.norm(offsets, axis=1) > far_radius
        spots, offsets = spots[far], offsets[far]
        far_points, far_offsets = data["far_points"], data["far_offsets"]
        n_rows, n_far = far_points.shape[:2]
        count = min(len(spots), n_rows * n_far // 2)
        rows = rng.integers(0, n_rows, count)
        columns = rng.integers(0, n_far, count)
        # One spot per slot: with a slot drawn twice, which write wins would be up to torch.
        _, first = np.unique(rows * n_far + columns, return_index=True)
        spots, offsets, rows, columns = spots[first], offsets[first], rows[first], columns[first]
        far_points[rows, columns] = torch.from_numpy(spots).to(far_points)
        far_offsets[rows, columns] = torch.from_numpy(offsets).to(far_offsets)
        if self.features_ is not None:
            inputs, jacobians = self._network_inputs(torch.from_numpy(spots))
            data["far_inputs"][rows, columns] = inputs.to(far_points)
            data["far_input_jacobians"][rows, columns] = jacobians.to(far_points)
        return int(count)

    # -- the learned constraint ---------------------------------------------------------------
    def project(
        self,
        X: npt.ArrayLike,
        tol: float = 1e-5,
        max_iter: int = 200,
        bounds: str | tuple[npt.ArrayLike, npt.ArrayLike] | None = "data",
    ) -> tuple[np.ndarray, np.ndarray]:
        """Project points onto the learned manifold, keeping to where the data taught h: what a
        planner's projections do (:meth:`PlanningECoMaNN.project
        <learned_constraints.constraint.planning_model.PlanningECoMaNN.project>`, on this model's weights).

        Args:
            X: Start points, shape (N, d).
            tol, max_iter, bounds: As in :meth:`.LearnedManifold.project`.

        Returns:
            ``(X_projected (N, d), converged (N,) bool)``.
        """
        self._check_fitted()
        return self._planning_view().project(X, tol=tol, max_iter=max_iter, bounds=bounds)

    def retry_start(self, x: np.ndarray) -> np.ndarray:
        """:meth:`~learned_constraints.constraint.planning_model.PlanningECoMaNN.retry_start`: where a
        failed projection from x (d,) starts again, shape (d,)."""
        self._check_fitted()
        return self._planning_view().retry_start(x)

    def retry_starts(self, X: npt.ArrayLike) -> np.ndarray:
        """:meth:`~learned_constraints.constraint.planning_model.PlanningECoMaNN.retry_starts`:
        where a failed or far projection from X (N, d) starts again, shape (N, d)."""
        self._check_fitted()
        return self._planning_view().retry_starts(X)

    def near_data(self, X: npt.ArrayLike) -> np.ndarray:
        """:meth:`PlanningECoMaNN.near_data <learned_constraints.constraint.planning_model.PlanningECoMaNN.near_data>`:
        whether each point of X (N, d) lies where the model was taught, shape (N,) bool."""
        self._check_fitted()
        return self._planning_view().near_data(X)

    def leaves_constants(self, X: npt.ArrayLike) -> np.ndarray:
        """:meth:`PlanningECoMaNN.leaves_constants
        <learned_constraints.constraint.planning_model.PlanningECoMaNN.leaves_constants>`: whether each point of X
        (N, d) leaves a direction the demonstrations keep constant (affine h only), shape (N,) bool."""
        self._check_fitted()
        return self._planning_view().leaves_constants(X)

    @property
    def coverage(self) -> DataCoverage | None:
        """Distances to the training samples ``samples_`` (:class:`~learned_constraints.data_coverage.DataCoverage`),
        ``None`` for a model without them."""
        self._check_fitted()
        return self._planning_view().coverage

    def _planning_view(self) -> PlanningECoMaNN:
        """This model as planning sees it, built once per fit."""
        if getattr(self, "_planning", None) is None:
            self._planning = PlanningECoMaNN.from_estimator(self)
        return self._planning

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """h and its Jacobian, forward mode through the network: one pass for all l rows of J.

        X: (N, d) -> ((N, l), (N, l, d)). Agrees with the autograd Jacobian of
        :meth:`.LearnedManifold.value_and_jacobian` to rounding, at a fraction of its cost (which
        takes l backward passes).
        """
        return self._network_h_and_jacobian(self._points(X))

    def _network_h_and_jacobian(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`value_and_jacobian` of validated points X (N, d), with the network as it is (during ``fit`` too)."""
        values, jacobians = [], []
        with torch.no_grad():
            for start in range(0, len(X), EVALUATION_CHUNK):
                chunk = torch.from_numpy(X[start : start + EVALUATION_CHUNK])
                points = (chunk - torch.from_numpy(self.input_offset_)) / self.input_scale_
                outputs, output_jacobians = self._network_value_and_jacobian(self.network_, points)
                values.append(self.output_scale_ * outputs.numpy())
                jacobians.append((self.output_scale_ / self.input_scale_) * output_jacobians.numpy())
        if not values:
            return np.zeros((0, self.codim_)), np.zeros((0, self.codim_, self.ambient_dim_))
        return np.concatenate(values), np.concatenate(jacobians)

    def _h_torch(self, Q: torch.Tensor) -> torch.Tensor:
        if self.features_ is None:
            offset, scale = torch.from_numpy(self.input_offset_), self.input_scale_
        else:
            Q = self.features_.torch_value_and_jacobian(Q)[0]
            offset, scale = torch.from_numpy(self.feature_offset_), self.feature_scale_
        return self.output_scale_ * self.network_((Q - offset) / scale)

    def mlp_layers(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The network with the input normalisation and output scale folded in.

        h(q) = W_n tanh(... tanh(W_1 q + b_1) ...) + b_n exactly, for compiled evaluation; with
        ``features``, h(q) is this MLP of the features phi(q), not of q.

        Returns:
            ``[(W (out, in), b (out,)), ...]``, float64 copies, first layer first.
        """
        self._check_fitted()
        layers = self.network_.numpy_weights()
        first_weight, first_bias = layers[0]
        offset, scale = self.input_offset_, self.input_scale_
        if self.features_ is not None:
            offset, scale = self.feature_offset_, self.feature_scale_
        layers[0] = (first_weight / scale, first_bias - first_weight @ offset / scale)
        last_weight, last_bias = layers[-1]
        layers[-1] = (last_weight * self.output_scale_, last_bias * self.output_scale_)
        return layers


@dataclass(frozen=True)
class _TrainingSet:
    """What ECoMaNN trains on, in normalised coordinates (see :meth:`ECoMaNN._training_set`)."""

    pca: LocalPCA
    epsilon: float
    n_levels: int
    augmented: AugmentedData
    data: dict[str, torch.Tensor]
    slots: dict[str, torch.Tensor]

    @property
    def device(self) -> torch.device:
        """Where the tensors are."""
        return self.data["points"].device

    def to(self, device: torch.device) -> _TrainingSet:
        """This training set with every tensor on ``device``."""
        data = {name: tensor.to(device) for name, tensor in self.data.items()}
        return replace(self, data=data, slots={name: tensor.to(device) for name, tensor in self.slots.items()})

    @property
    def reach(self) -> float:
        """n_levels * epsilon: how far the labelled copies reach, and what one unit of output means."""
        return self.epsilon * self.n_levels


def _normalise(X: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """``(offset (d,), scale, (X - offset) / scale)``: zero mean and unit RMS spread per axis."""
    offset = X.mean(axis=0)
    scale = float(np.sqrt(((X - offset) ** 2).mean()))
    if not scale > 0:
        raise InvalidData("All points of X are equal; a manifold cannot be learned from one point.")
    return offset, scale, (X - offset) / scale


def _training_tensor(array: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(array)).to(TRAINING_DTYPE)


def _train_in_training_dtype(
    network: TanhMLP, loss, data: dict, options: TrainingOptions, device: torch.device, groups: np.ndarray
):
    """:func:`train_module` with the network in :data:`TRAINING_DTYPE` on ``device``, holding out whole
    demonstrations (``groups``: each sample's, shape (N,)); it is a float64 CPU network again after."""
    network.to(device, TRAINING_DTYPE)
    try:
        return train_module(network, loss, data, options, groups)
    finally:
        network.to("cpu", torch.float64)


def default_hidden_sizes(ambient_dim: int, features: bool = False) -> tuple[int, ...]:
    """Hidden widths for d = ``ambient_dim``: :data:`WIDE_HIDDEN_SIZES` for more than 3 joints seen
    through ``features`` (site poses), else :data:`AUTHORS_HIDDEN_SIZES`.

    On plain coordinates the authors' widths are kept for any d: the zero-set refinement moves all of
    their weights (for up to 9 inputs), but only the last layer of the wide network
    (:data:`~learned_constraints.ecomann.zero_set_refinement.MAX_REFINED_PARAMETERS`)."""
    return WIDE_HIDDEN_SIZES if features and ambient_dim > 3 else AUTHORS_HIDDEN_SIZES


def far_points_per_sample(n_slots: int) -> int:
    """Far-field points per sample: a fifth of all training points (P shell slots per sample).

    ECoMaNN uses none with ``features`` (see ``features`` in :class:`ECoMaNN`)."""
    return max(4, n_slots // 4)


def _randomise_biases(network: TanhMLP, generator: torch.Generator) -> None:
    """Draw the hidden biases uniformly in [-1, 1] (the output bias stays 0).

    With the authors' zero biases a tanh MLP is an odd function, h(-q) = -h(q), at initialisation;
    about the data centre ||h|| must be even, and gradient descent lingers on that plateau for
    many epochs. Unit-norm weight rows and normalised inputs put these hyperplanes across the data.
    """
    with torch.no_grad():
        for layer in network.layers[:-1]:
            layer.bias.uniform_(-1.0, 1.0, generator=generator)


SAME_STROKE_SHARE = 0.8
"""With more than one demonstration, local PCA is not trusted to count the constraints when more than
this share of the samples' neighbours come from their own demonstration: the neighbourhoods then
span a stroke, a curve, whatever the manifold's dimension."""


def _own_demonstration_share(pca: LocalPCA, groups: np.ndarray) -> float:
    """The share of the samples' local-PCA neighbours that come from their own demonstration (0 with a
    single demonstration: nothing to tell apart)."""
    if len(np.unique(groups)) < 2:
        return 0.0
    return float(np.mean(groups[pca.neighbor_indices_] == groups[:, None]))


def _check_codim_is_told(pca: LocalPCA, groups: np.ndarray) -> None:
    """Raise if local PCA's estimate of l rests on neighbourhoods along single demonstrations."""
    same = _own_demonstration_share(pca, groups)
    if same > SAME_STROKE_SHARE:
        scores = ", ".join(f"l={len(pca.gap_scores_) - m}: {score:.2f}" for m, score in enumerate(pca.gap_scores_))
        raise InvalidData(
            f"The data cannot tell the number of constraints l: {same:.0%} of the samples' nearest neighbours lie "
            f"on their own demonstration, so local PCA sees single strokes (it would guess l={pca.codim_}; log-gap "
            f"scores {scores}). Pass codim (--codim L), or record demonstrations that cross each other more."
        )


def _check_affine_dimension(
    affine: AffineFit, normalised: np.ndarray, groups: np.ndarray, n_neighbors: int | None
) -> AffineFit:
    """``affine``, or it rejected where local PCA shows the samples on a manifold of more constraints
    (a circle in a plane: the plane is affine, the circle is not). Local PCA is trusted for that
    only where its neighbourhoods do not lie along single demonstrations (see :data:`SAME_STROKE_SHARE`)."""
    inliers = ~affine.set_aside
    pca = LocalPCA(n_neighbors=n_neighbors).fit(normalised[inliers])
    if _own_demonstration_share(pca, groups[inliers]) > SAME_STROKE_SHARE or pca.codim_ <= affine.codim:
        return affine
    reason = (
        f"the affine constraint makes l={affine.codim}, but local PCA sees the samples on a manifold of "
        f"l={pca.codim_} constraints"
    )
    return replace(affine, accepted=False, reason=reason)


def _inputs_and_jacobians(
    X: np.ndarray, sample_features: tuple[np.ndarray, np.ndarray] | None
) -> tuple[np.ndarray, np.ndarray]:
    """What the network sees at the samples X (N, d) and its q-Jacobian: the features, or q and I."""
    if sample_features is not None:
        return sample_features
    return X, np.broadcast_to(np.eye(X.shape[1]), (len(X), X.shape[1], X.shape[1]))
