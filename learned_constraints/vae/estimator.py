"""The variational autoencoder baseline, usable both as a generator and as an equality constraint.

The paper's VAE ("Learning Manifolds for Sequential Motion Planning", RSS 2020 workshop) is an
encoder/decoder pair of tanh MLPs trained with a reconstruction error plus beta times the KL
divergence to N(0, I). Its decoder
maps the latent space R^m onto an m-dimensional *decoded manifold* in R^d; this module turns that
manifold into a constraint h(q) = 0 of co-dimension l = d - m (definition in :class:`VAE`).

Two changes to the paper's training, both on by default and both off in its presets, make the
generator usable on data that cover a whole manifold (see :class:`VAE`): a decoder variance
learned with the weights, and generation from a mixture fitted to the latent codes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
import torch

from ..constraint.compiled_vae import FRAME_RANK_TOLERANCE, build_vae_evaluator
from ..constraint.planning_model import PlanningVAE
from ..data_coverage import DataCoverage
from ..data_files import data_hash
from ..exceptions import InvalidData, InvalidOption, unknown_name_error
from ..learned_manifold import LearnedManifold
from ..model_states import VAE_STATE
from ..networks import TanhMLP
from ..training import TrainingOptions, train_module
from ..validation import check_demonstration_labels, check_samples
from .latent_mixture import LatentMixture, check_component_count

PAPER_BETA = 0.25
"""The paper's KL weight (with its fixed decoder variance)."""


@dataclass(frozen=True)
class VAEPreset:
    """The paper's settings for one dataset (W paper, Sec. Experiments).

    Attributes:
        hidden_sizes: Encoder hidden widths (the decoder uses them reversed).
        latent_dim: m, the latent dimension.
        beta: Weight of the KL term.
        epochs: Training epochs.
        allow_full_latent: latent_dim may equal d (Nav: a region, not a manifold).
        decoder_variance: The paper's loss: ``"fixed"`` (NMSE).
        latent_prior: The paper's generator: ``"standard"`` (decode draws of N(0, I)).
        lr_patience: The paper's constant learning rate: ``None``.
        round_trips: The paper's generator decodes the draws as they are: 0.
        average_decay: The paper keeps the last iterate: ``None``.
        sample_in_box: The paper's generator keeps every draw: ``False``.
    """

    hidden_sizes: tuple[int, ...]
    latent_dim: int
    beta: float = PAPER_BETA
    epochs: int = 200
    allow_full_latent: bool = False
    decoder_variance: str = "fixed"
    latent_prior: str = "standard"
    lr_patience: int | None = None
    round_trips: int = 0
    average_decay: float | None = None
    sample_in_box: bool = False


PRESETS: dict[str, VAEPreset] = {
    "nav": VAEPreset((6, 4), 2, allow_full_latent=True),
    "plane": VAEPreset((12, 9, 6), 2),
    "sphere": VAEPreset((8, 6, 6, 4), 2),
    "orient": VAEPreset((8, 6, 6, 4), 5),
    "tilt": VAEPreset((8, 6, 6, 4), 3),
    "handover": VAEPreset((8, 6, 6, 4), 7, epochs=500),
}
"""Per-dataset presets; ``VAE.from_preset(name)``. Nav's latent_dim equals its d = 2: that model
is a generator of the region only (see :class:`VAE`). The paper's latents for Orient (5) and
Handover (7) exceed the dimensions of this project's manifolds (4 and 3), so those presets
reproduce the paper's generators, but as constraints they have too few equations (l = 1); for
planning fit ``VAE(latent_dim=d - l)``."""

DEFAULT_HIDDEN_SIZES = (128, 128, 128)
DEFAULT_BETA = 0.1
"""The KL weight with the learned decoder variance and ``beta=None``. Larger betas leave the
reconstructions less accurate and, larger still, collapse the posterior to the prior
(``python -m benchmarks.paper_tables`` measures the VAE at the defaults)."""
DECODER_VARIANCES = ("learned", "fixed")
LATENT_PRIORS = ("mixture", "standard")
GRAM_DAMPING = 1e-10
"""Added to J^T J (m, m) so that a decoder with a degenerate Jacobian still gives finite steps."""
DEFAULT_FOOT_STEPS = 1
"""K, the Gauss-Newton steps from the encoder mean towards the foot point (see :class:`VAE`)."""


class _Scalar(torch.nn.Module):
    """One trained number (the decoder's log-variance), so that it is among the module's parameters."""

    def __init__(self) -> None:
        super().__init__()
        self.value = torch.nn.Parameter(torch.zeros((), dtype=torch.float64))


MAX_LATENT_STEP = 1.0
"""Gauss-Newton steps are shrunk smoothly, ``step / sqrt(1 + |step|^2 / MAX^2)``, to at most this
(one prior standard deviation)."""
DEFAULT_AVERAGE_DECAY = 0.999
"""Per-step decay of the parameter average that is validated and kept (a horizon of about
1 / (1 - decay) = 1000 steps)."""
MAX_SAMPLE_ROUNDS = 20
"""With ``sample_in_box``: most rounds of redrawing the draws that fell outside the data's box."""
DEFAULT_EPOCHS = 400
MIN_STEPS = 20_000
"""With ``epochs=None``: train for at least this many mini-batch steps and DEFAULT_EPOCHS epochs, so
that small datasets (few steps per epoch) are not stopped while they still improve."""


def _check_latent_dim(latent_dim: object, ambient_dim: int | None = None, allow_full_latent: bool = False) -> int:
    if isinstance(latent_dim, bool) or not isinstance(latent_dim, (int, np.integer)) or latent_dim < 1:
        raise InvalidOption(
            f"latent_dim must be an integer >= 1 (the dimension of the learned manifold), got {latent_dim!r}."
        )
    if ambient_dim is not None and latent_dim > ambient_dim:
        raise InvalidOption(
            f"latent_dim={latent_dim} exceeds the data's dimension d={ambient_dim}; "
            f"use 1 <= latent_dim <= d - 1 for a constraint of co-dimension d - latent_dim."
        )
    if ambient_dim is not None and latent_dim == ambient_dim and not allow_full_latent:
        raise InvalidOption(
            f"latent_dim={latent_dim} equals the data's dimension d={ambient_dim}, which leaves no constraint "
            f"(co-dimension d - latent_dim = 0); use 1 <= latent_dim <= d - 1, or allow_full_latent=True "
            "for a generator of a full-dimensional region (the paper's Nav VAE)."
        )
    return int(latent_dim)


def _normal_frames(normal_projector: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
    """Orthonormal normal frames (N, d, l) for l >= 2, as
    :func:`~learned_constraints.constraint.compiled_vae.normal_frame` computes one: the polar factor
    of P A, or of the columns of P at its l largest diagonal entries where P A is rank-deficient.

    Args:
        normal_projector: P, shape (N, d, d).
        reference: The reference normals A, shape (d, l).
    """
    l = reference.shape[1]
    columns = normal_projector @ reference
    eigenvalues = torch.linalg.eigvalsh(columns.transpose(1, 2) @ columns)
    deficient = ~(eigenvalues[:, 0] > FRAME_RANK_TOLERANCE)
    if deficient.any():
        axes = torch.argsort(-torch.diagonal(normal_projector[deficient], dim1=1, dim2=2), dim=1, stable=True)[:, :l]
        columns = columns.clone()
        columns[deficient] = torch.gather(
            normal_projector[deficient], 2, axes[:, None, :].expand(-1, normal_projector.shape[1], -1)
        )
    eigenvalues, eigenvectors = torch.linalg.eigh(columns.transpose(1, 2) @ columns)
    inverse_root = torch.diag_embed(1.0 / torch.sqrt(eigenvalues.clamp_min(1e-300)))
    return columns @ (eigenvectors @ inverse_root @ eigenvectors.transpose(1, 2))


class VAE(LearnedManifold):
    """Variational autoencoder whose decoded manifold is an equality constraint of co-dimension d - m.

    Inputs are standardised per dimension (mean and scale are learned and stored); the encoder
    maps a standardised q to the mean and log-variance of z in R^m, the decoder maps z back.

    **The constraint.** Let D(z) be the decoder in the original coordinates, J(z) = dD/dz (d, m)
    and E(q) the encoder mean. For a configuration q:

    1. Latent point z_K(q): K = ``foot_steps`` Gauss-Newton steps on ||q - D(z)||^2 from
       z_0 = E(q), each s = (J^T J + 1e-10 I)^{-1} J^T (q - D(z)) shrunk smoothly to
       ``s / sqrt(1 + |s|^2)`` (at most one prior standard deviation). No stopping test and no
       line search: a fixed computation, so h is one smooth function of q, and each call costs
       one encoder pass and K + 1 decoder passes with their Jacobian.
    2. Residual r = q - D(z_K).
    3. An orthonormal normal frame N (d, l) at D(z_K), from P = I - J (J^T J)^{-1} J^T, the
       orthogonal projector onto the normal space there:

       * l = 1: n = s P e_j / sqrt(P_jj), the unit normal oriented by the chart
         (s = sign det[J, P e_j]); it is the same vector for every column j, so choosing
         j = argmax P_jj (for accuracy) keeps h smooth.
       * l > 1: the orthonormal basis of the normal space nearest a fixed reference basis A
         (d, l) (the normal space at D(0), stored): the polar factor of P A (the columns of P at
         its l largest diagonal entries where P A is rank-deficient).

    and h(q) = N^T r, the normal part of the residual. The Jacobian is torch autograd of
    ``_h_torch`` with z_K and N held constant (computed without gradient): dh/dq = N^T,
    orthonormal rows, so a Newton step q - N h moves along the normal space only. The exact
    Jacobian differs by terms proportional to the tangential part of r, small near the decoded
    manifold, which only slow Newton from quadratic to fast linear convergence.

    Where the foot point is exact (K large) the zero set of h is the decoded manifold and ``|h|`` the
    distance to it. With K steps the zero set lies within about curvature x e_K^2 of it, e_K the
    remaining foot-point error: e_0 = ``|E(D(z)) - z|`` in ambient units (the encoder's round-trip
    error), and each step squares it, roughly, near the manifold. Far from the data (where the
    encoder's guess is poor) h may also vanish at points off the decoded manifold, so, as for
    ECoMaNN, :meth:`near_data` keeps planners' goals near the training samples and
    :meth:`retry_starts` restarts failed projections from the reconstruction D(E(q)).
    :meth:`compiled_evaluator` computes the same value and Jacobian in numba.

    **Training and generation.** With ``decoder_variance="fixed"`` (the paper's) the loss is the
    mean squared error of the standardised reconstruction, averaged over the d dimensions, plus
    beta times the KL divergence averaged over the m latent dimensions. With ``"learned"`` (the
    default) the decoder is a Gaussian N(D(z), gamma I) whose variance gamma is trained with the
    weights (the "calibrated decoder" of Rybkin et al., ICML 2021), and the loss is the negative
    ELBO per point: sum over d of ``(|x - D(z)|^2 / gamma + log gamma) / 2`` plus beta times the KL
    divergence summed over m. The variance shrinks with the reconstruction error, so the fit
    keeps sharpening where a fixed weight would let the KL term blur it. With
    ``latent_prior="standard"`` :meth:`sample` decodes draws of N(0, I); with ``"mixture"`` (the
    default) it decodes draws of a Gaussian mixture fitted after training to the encoder means of
    the data (:class:`~learned_constraints.vae.latent_mixture.LatentMixture`), so that the draws come
    from where the codes are, not from the holes between them. Each decoded draw then makes
    ``round_trips`` encoder-decoder round trips, x <- D(E(x)): the sample is still a decoded latent
    point, but its latent z is replaced by E(D(z)), which lies on the set of codes the encoder
    gives the data, where the decoder was trained (a mixture component spreads into the latent
    directions the codes do not fill). With ``sample_in_box`` (the default) a sample outside the
    training data's bounding box (``domain_``: for a robot, beyond the joint ranges it was shown)
    is replaced by a new draw, as :meth:`.LearnedManifold.project` keeps to that box. The parameters kept are an
    exponential moving average of the iterates (``average_decay``), validated each epoch.
    ``python -m benchmarks.paper_tables`` measures the generated samples' ground-truth error with
    these defaults.

    With ``latent_dim == d`` and ``allow_full_latent=True`` (the paper's Nav setting) the model is
    a generator of a full-dimensional region only: ``sample`` and ``reconstruct`` work, the
    constraint methods raise :class:`.InvalidOption`.

    Args:
        latent_dim: m, the dimension of the manifold (1 <= m <= d - 1 for a constraint).
        hidden_sizes: Encoder hidden widths; the decoder uses them reversed. None: (128, 128, 128).
        beta: Weight of the KL divergence in the loss; None: 0.1 with the learned decoder
            variance, 0.25 (the paper's) with the fixed one.
        epochs: Training epochs; None: 400, or more if that makes fewer than 20 000 mini-batch steps.
        batch_size: Mini-batch size.
        learning_rate: Adam step size (3e-3: 1e-3 sometimes stalls on a plateau with the
            paper's small networks).
        validation_fraction: Share of the data held out to select the best epoch.
        foot_steps: K, the Gauss-Newton steps from the encoder mean towards the foot point (see
            above): each makes h more exact and its evaluation slower.
        seed: Seed of the initial weights, the split, the batches and the noise.
        progress: Show a tqdm bar on stderr while fitting.
        allow_full_latent: Accept latent_dim == d (a generator without a constraint).
        decoder_variance: ``"learned"`` or ``"fixed"`` (see above).
        latent_prior: ``"mixture"`` or ``"standard"``: what :meth:`sample` draws from.
        mixture_components: K of the latent mixture; None chooses it by held-out likelihood.
        lr_patience: Halve the learning rate after this many epochs without a better
            validation loss; None keeps it constant.
        round_trips: Encoder-decoder round trips :meth:`sample` applies to each decoded draw
            (see above); 0 returns the decoded draws.
        average_decay: Per-step decay in (0, 1) of the parameter average that is validated and
            kept (torch's ``AveragedModel``); None keeps the last iterate.
        sample_in_box: :meth:`sample` returns only configurations inside the training data's
            bounding box, redrawing the others.
    """

    checkpoint_kind = "vae"
    fitted_state = VAE_STATE
    """What ``fit`` sets: :data:`~learned_constraints.model_states.VAE_STATE`."""

    def __init__(
        self,
        latent_dim: int,
        hidden_sizes: Sequence[int] | None = None,
        beta: float | None = None,
        epochs: int | None = None,
        batch_size: int = 128,
        learning_rate: float = 3e-3,
        validation_fraction: float = 0.15,
        foot_steps: int = DEFAULT_FOOT_STEPS,
        seed: int = 0,
        progress: bool = True,
        allow_full_latent: bool = False,
        decoder_variance: str = "learned",
        latent_prior: str = "mixture",
        mixture_components: int | None = None,
        lr_patience: int | None = 10,
        round_trips: int = 2,
        average_decay: float | None = DEFAULT_AVERAGE_DECAY,
        sample_in_box: bool = True,
    ) -> None:
        self.latent_dim = latent_dim
        self.hidden_sizes = hidden_sizes
        self.beta = beta
        self.epochs = epochs
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.lr_patience = lr_patience
        self.validation_fraction = validation_fraction
        self.foot_steps = foot_steps
        self.seed = seed
        self.progress = progress
        self.allow_full_latent = allow_full_latent
        self.decoder_variance = decoder_variance
        self.latent_prior = latent_prior
        self.mixture_components = mixture_components
        self.round_trips = round_trips
        self.average_decay = average_decay
        self.sample_in_box = sample_in_box

    @classmethod
    def from_preset(cls, name: str, **overrides) -> VAE:
        """The paper's VAE for dataset ``name`` (nav, sphere, plane, orient, tilt, handover).

        Args:
            name: Preset name.
            **overrides: Any other constructor argument (e.g. ``seed``, ``epochs``).

        Raises:
            UnknownName: No preset of that name; the message lists them.
        """
        if name not in PRESETS:
            raise unknown_name_error("VAE preset", name, PRESETS)
        preset = PRESETS[name]
        settings = dict(
            latent_dim=preset.latent_dim,
            hidden_sizes=preset.hidden_sizes,
            beta=preset.beta,
            epochs=preset.epochs,
            allow_full_latent=preset.allow_full_latent,
            decoder_variance=preset.decoder_variance,
            latent_prior=preset.latent_prior,
            lr_patience=preset.lr_patience,
            round_trips=preset.round_trips,
            average_decay=preset.average_decay,
            sample_in_box=preset.sample_in_box,
        )
        settings.update(overrides)
        return cls(**settings)

    # -- fitting --------------------------------------------------------------------------
    @property
    def beta_(self) -> float:
        """The KL weight in use: ``beta``, or its default for the decoder variance."""
        if self.beta is not None:
            return float(self.beta)
        return DEFAULT_BETA if self.decoder_variance == "learned" else PAPER_BETA

    def _check_choices(self) -> None:
        for name, choices in (("decoder_variance", DECODER_VARIANCES), ("latent_prior", LATENT_PRIORS)):
            if getattr(self, name) not in choices:
                raise InvalidOption(
                    f"{name} must be one of {', '.join(map(repr, choices))}, got {getattr(self, name)!r}."
                )
        check_component_count(self.mixture_components)
        trips = self.round_trips
        if isinstance(trips, bool) or not isinstance(trips, (int, np.integer)) or trips < 0:
            raise InvalidOption(f"round_trips must be an integer >= 0, got {trips!r}.")
        decay = self.average_decay
        if decay is not None and (isinstance(decay, bool) or not isinstance(decay, (int, float)) or not 0 < decay < 1):
            raise InvalidOption(f"average_decay must be a number in (0, 1) or None, got {decay!r}.")
        if not isinstance(self.sample_in_box, (bool, np.bool_)):
            raise InvalidOption(f"sample_in_box must be True or False, got {self.sample_in_box!r}.")

    def _training_options(self) -> TrainingOptions:
        beta = self.beta
        if beta is not None and not (isinstance(beta, (int, float)) and np.isfinite(beta) and beta >= 0):
            raise InvalidOption(f"beta must be a finite number >= 0, got {self.beta!r}.")
        self._check_choices()
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise InvalidOption(f"seed must be an integer, got {self.seed!r}.")
        epochs = DEFAULT_EPOCHS if self.epochs is None else self.epochs
        return TrainingOptions(
            epochs=int(epochs) if isinstance(epochs, np.integer) else epochs,
            batch_size=self.batch_size,
            learning_rate=self.learning_rate,
            validation_fraction=self.validation_fraction,
            patience=None,
            lr_patience=self.lr_patience,
            average_decay=None if self.average_decay is None else float(self.average_decay),
            seed=int(self.seed),
            progress=self.progress,
            description="VAE",
        )

    def _loss(self, networks: torch.nn.ModuleDict, generator: torch.Generator):
        """The beta-VAE loss on a batch of standardised points ``{"x": (B, d)}``.

        ``decoder_variance="fixed"``: mean squared error over the batch and the d dimensions (the
        authors' NMSE, as the data are standardised) plus beta times the KL divergence to N(0, I)
        averaged over the batch and the m latent dimensions. ``"learned"``: the Gaussian negative
        log-likelihood with variance exp(``networks["decoder_log_variance"]``), summed over the d
        dimensions, plus beta times the KL divergence summed over m, averaged over the batch.
        Under ``torch.no_grad`` (validation) z is the encoder mean, so the selection loss is
        deterministic.
        """
        m, beta = self.latent_dim, self.beta_
        learned = self.decoder_variance == "learned"

        def loss(batch: dict[str, torch.Tensor]):
            X = batch["x"]
            encoded = networks["encoder"](X)
            mean, log_variance = encoded[:, :m], encoded[:, m:]
            latent = mean
            if torch.is_grad_enabled():
                noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype)
                latent = mean + noise * torch.exp(0.5 * log_variance)
            squared_error = (networks["decoder"](latent) - X) ** 2
            divergence = -0.5 * (1.0 + log_variance - mean**2 - torch.exp(log_variance))
            parts = {"reconstruction": squared_error.mean(), "kl": divergence.mean()}
            if not learned:
                return parts["reconstruction"] + beta * parts["kl"], parts
            log_gamma = networks["decoder_log_variance"].value
            likelihood = 0.5 * (squared_error * torch.exp(-log_gamma) + log_gamma).sum(dim=1)
            return (likelihood + beta * divergence.sum(dim=1)).mean(), parts

        return loss

    def fit(self, X: npt.ArrayLike, y: None = None, demonstrations: npt.ArrayLike | None = None) -> VAE:
        """Learn the VAE from on-manifold points.

        Args:
            X: Samples, shape (N, d), N >= 10.
            y: Ignored (scikit-learn's signature).
            demonstrations: The demonstration each sample came from, shape (N,) (str or int), or
                ``None``; recorded as ``demonstration_names_``.

        Returns:
            self.

        Raises:
            InvalidOption: latent_dim outside 1..d, or a bad training option.
            InvalidData: Bad samples (wrong shape, NaN or inf, fewer than 10, all equal).
        """
        _check_latent_dim(self.latent_dim)
        options = self._training_options()
        steps = self.foot_steps
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
            raise InvalidOption(f"foot_steps must be an integer >= 0, got {steps!r}.")
        hidden = DEFAULT_HIDDEN_SIZES if self.hidden_sizes is None else tuple(self.hidden_sizes)
        if not all(isinstance(width, (int, np.integer)) and width >= 1 for width in hidden):
            raise InvalidOption(f"hidden_sizes must be positive integers, got {self.hidden_sizes!r}.")
        X = check_samples(X, min_samples=10)
        if (X == X[0]).all():
            raise InvalidData("All points of X are equal; a manifold cannot be learned from one point.")
        _, names = check_demonstration_labels(demonstrations, len(X))
        self.demonstration_names_ = names if demonstrations is not None else ()
        d = X.shape[1]
        m = _check_latent_dim(self.latent_dim, d, bool(self.allow_full_latent))
        if self.latent_prior == "mixture":
            check_component_count(self.mixture_components, len(X))  # before training, not after
        if self.epochs is None:
            steps_per_epoch = -(-round(len(X) * (1.0 - options.validation_fraction)) // options.batch_size)
            options = replace(options, epochs=max(DEFAULT_EPOCHS, -(-MIN_STEPS // max(steps_per_epoch, 1))))
        self._compiled_evaluator = None
        self._planning = None
        self.ambient_dim_ = d
        self.codim_ = d - m
        self._set_domain(X)
        self.mean_ = X.mean(axis=0)
        spread = X.std(axis=0)
        self.scale_ = np.where(spread > 1e-12 * max(spread.max(), 1e-300), spread, 1.0)
        generator = torch.Generator().manual_seed(int(self.seed))
        self.encoder_ = TanhMLP(d, hidden, 2 * m, generator=generator)
        self.decoder_ = TanhMLP(m, tuple(reversed(hidden)), d, generator=generator)
        networks = torch.nn.ModuleDict({"encoder": self.encoder_, "decoder": self.decoder_})
        if self.decoder_variance == "learned":
            networks["decoder_log_variance"] = _Scalar()
        standardised = (X - self.mean_) / self.scale_
        result = train_module(networks, self._loss(networks, generator), {"x": torch.from_numpy(standardised)}, options)
        self.best_epoch_ = result.best_epoch
        self.best_validation_loss_ = result.best_loss
        self.training_seconds_ = result.seconds
        self.interrupted_ = result.interrupted
        self.decoder_std_ = (
            float(torch.exp(0.5 * networks["decoder_log_variance"].value).item())
            if "decoder_log_variance" in networks
            else None
        )
        self.data_hash_ = data_hash(X)
        self.samples_ = X.copy()
        self.reference_normals_ = self._normal_basis_at_origin() if self.codim_ > 1 else np.zeros((d, 0))
        self.latent_mixture_ = None
        if self.latent_prior == "mixture":
            with torch.no_grad():
                codes = self.encoder_(torch.from_numpy(standardised))[:, :m].numpy()
            self.latent_mixture_ = LatentMixture.fit(codes, self.mixture_components, seed=int(self.seed))
        return self

    def _normal_basis_at_origin(self) -> np.ndarray:
        with torch.no_grad():
            _, jacobian = self._decode_with_jacobian(torch.zeros(1, self.latent_dim, dtype=torch.float64))
        left, _, _ = np.linalg.svd(jacobian[0].numpy())
        return np.ascontiguousarray(left[:, self.latent_dim :])

    # -- generation -----------------------------------------------------------------------
    def encode(self, X: npt.ArrayLike) -> np.ndarray:
        """Encoder mean. X: shape (N, d) -> z, shape (N, m)."""
        X = self._points_any(X)
        with torch.no_grad():
            return self._encode_torch(torch.from_numpy(X)).numpy()

    def decode(self, Z: npt.ArrayLike) -> np.ndarray:
        """Decoder. Z: latent points, shape (N, m) -> configurations, shape (N, d)."""
        self._check_fitted()
        Z = check_samples(Z, ambient_dim=self.latent_dim, name="Z")
        with torch.no_grad():
            return self._decode_torch(torch.from_numpy(Z)).numpy()

    def sample(self, n: int, seed: int | np.random.Generator | None = None) -> np.ndarray:
        """Generate configurations by decoding latent draws: of the fitted latent mixture
        (``latent_prior="mixture"``) or of the prior N(0, I) (``"standard"``); then
        ``round_trips`` encoder-decoder round trips of each. With ``sample_in_box``, draws that
        land outside the training data's bounding box (``domain_``) are replaced by new ones.

        Args:
            n: Number of samples.
            seed: Seed or generator; None draws fresh randomness.

        Returns:
            Generated configurations, shape (n, d).

        Raises:
            InvalidOption: ``n`` is not an integer >= 0, or with ``sample_in_box`` fewer than n
                of the draws of ``MAX_SAMPLE_ROUNDS`` rounds fell inside the box.
        """
        self._check_fitted()
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise InvalidOption(f"n must be an integer >= 0, got {n!r}.")
        rng = np.random.default_rng(seed)
        box = self.domain_ if self.sample_in_box else None
        if box is None or not n:
            return self._generate(int(n), rng)
        kept, n_kept, n_drawn = [], 0, 0
        for _ in range(MAX_SAMPLE_ROUNDS):
            if n_kept == n:
                break
            share = n_kept / n_drawn if n_kept else 1.0
            missing = n - n_kept
            batch = self._generate(min(max(int(np.ceil(1.1 * missing / share)), 16), 20 * missing + 16), rng)
            n_drawn += len(batch)
            inside = batch[((batch >= box[0]) & (batch <= box[1])).all(axis=1)][:missing]
            kept.append(inside)
            n_kept += len(inside)
        if n_kept < n:
            raise InvalidOption(
                f"Only {n_kept} of {n_drawn} generated configurations fell inside the training data's box; "
                "set sample_in_box=False to keep draws outside it."
            )
        return np.concatenate(kept)

    def _generate(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` decoded latent draws after ``round_trips`` round trips, shape (n, d)."""
        if not n:
            return np.zeros((0, self.ambient_dim_))
        if self.latent_mixture_ is not None:
            latent = self.latent_mixture_.sample(n, rng)
        else:
            latent = rng.standard_normal((n, self.latent_dim))
        with torch.no_grad():
            generated = self._decode_torch(torch.from_numpy(latent))
            for _ in range(int(self.round_trips)):
                generated = self._decode_torch(self._encode_torch(generated))
        return generated.numpy()

    def reconstruct(self, X: npt.ArrayLike) -> np.ndarray:
        """Deterministic reconstruction D(E(q)) (decoder of the encoder mean). X: (N, d) -> (N, d)."""
        X = self._points_any(X)
        with torch.no_grad():
            return self._decode_torch(self._encode_torch(torch.from_numpy(X))).numpy()

    # -- torch pieces ---------------------------------------------------------------------
    def _points_any(self, X: npt.ArrayLike) -> np.ndarray:
        return LearnedManifold._points(self, X)

    def _points(self, X: npt.ArrayLike) -> np.ndarray:
        X = super()._points(X)
        self._check_constraint()
        return X

    def _check_constraint(self) -> None:
        if self.codim_ == 0:
            raise InvalidOption(
                f"This VAE has latent_dim = d = {self.ambient_dim_}: it generates a full-dimensional "
                "region, not a manifold, so it has no equality constraint. Use sample()/reconstruct(), "
                "or refit with latent_dim < d."
            )

    def _encode_torch(self, Q: torch.Tensor) -> torch.Tensor:
        mean = torch.from_numpy(self.mean_)
        scale = torch.from_numpy(self.scale_)
        return self.encoder_((Q - mean) / scale)[:, : self.latent_dim]

    def _decode_torch(self, Z: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(self.mean_) + torch.from_numpy(self.scale_) * self.decoder_(Z)

    def _decode_with_jacobian(self, Z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """D(z) (N, d) and dD/dz (N, d, m) in original coordinates, by forward-mode through the MLP."""
        hidden = Z
        tangent = torch.eye(Z.shape[1], dtype=Z.dtype).expand(Z.shape[0], -1, -1)
        layers = self.decoder_.layers
        for layer in layers[:-1]:
            hidden = torch.tanh(layer(hidden))
            tangent = (1.0 - hidden**2)[:, :, None] * torch.matmul(layer.weight, tangent)
        output = layers[-1](hidden)
        tangent = torch.matmul(layers[-1].weight, tangent)
        scale = torch.from_numpy(self.scale_)
        return torch.from_numpy(self.mean_) + scale * output, scale[None, :, None] * tangent

    def _foot_latent(self, Q: torch.Tensor) -> torch.Tensor:
        """z_K, the latent point after ``foot_steps`` Gauss-Newton steps from E(q); (N, d) -> (N, m),
        without gradient. See the class docstring."""
        identity = torch.eye(self.latent_dim, dtype=Q.dtype)
        with torch.no_grad():
            latent = self._encode_torch(Q)
            for _ in range(int(self.foot_steps)):
                decoded, jacobian = self._decode_with_jacobian(latent)
                gram = jacobian.transpose(1, 2) @ jacobian + GRAM_DAMPING * identity
                gradient = jacobian.transpose(1, 2) @ (Q - decoded)[:, :, None]
                step = torch.linalg.solve(gram, gradient)[:, :, 0]
                size = torch.linalg.norm(step, dim=1)
                latent = latent + step / torch.sqrt(1.0 + (size / MAX_LATENT_STEP) ** 2)[:, None]
        return latent

    def _h_torch(self, Q: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():  # z_K and the frame are constants in Q
            decoded, jacobian = self._decode_with_jacobian(self._foot_latent(Q))
            gram = jacobian.transpose(1, 2) @ jacobian + GRAM_DAMPING * torch.eye(self.latent_dim, dtype=Q.dtype)
            tangent_part = jacobian @ torch.linalg.solve(gram, jacobian.transpose(1, 2))
            normal_projector = torch.eye(Q.shape[1], dtype=Q.dtype) - tangent_part  # (N, d, d)
            if self.codim_ == 1:
                diagonal = torch.diagonal(normal_projector, dim1=1, dim2=2)
                column = diagonal.argmax(dim=1)
                rows = torch.arange(Q.shape[0])
                normal = normal_projector[rows, :, column]  # (N, d) = P e_j
                sign = torch.sign(torch.linalg.det(torch.cat([jacobian, normal[:, :, None]], dim=2)))
                sign[sign == 0] = 1.0
                frame = (sign[:, None] * normal / torch.sqrt(diagonal[rows, column])[:, None])[:, :, None]
            else:
                frame = _normal_frames(normal_projector, torch.from_numpy(self.reference_normals_))
        return ((Q - decoded)[:, None, :] @ frame)[:, 0, :]  # (N, l) = N^T r

    # -- near the data (lc.LearnedConstraint's TrainingDataModel) ------------------------------
    def retry_start(self, x: np.ndarray) -> np.ndarray:
        """:meth:`~learned_constraints.constraint.planning_model.PlanningVAE.retry_start`: the
        reconstruction D(E(x)) of one start x (d,), unchecked, shape (d,)."""
        return self._planning_view().retry_start(x)

    def retry_starts(self, X: npt.ArrayLike) -> np.ndarray:
        """:meth:`~learned_constraints.constraint.planning_model.PlanningVAE.retry_starts`: where a
        failed projection from X (N, d) starts again, the reconstructions D(E(q)), shape (N, d)."""
        return self._planning_view().retry_starts(self._points(X))

    def near_data(self, X: npt.ArrayLike) -> np.ndarray:
        """``PlanningVAE.near_data`` (:class:`~learned_constraints.constraint.planning_model.PlanningVAE`):
        whether each point of X (N, d) lies near the training samples, shape (N,) bool."""
        return self._planning_view().near_data(self._points(X))

    @property
    def coverage(self) -> DataCoverage | None:
        """Distances to the training samples ``samples_`` (:class:`~learned_constraints.data_coverage.DataCoverage`),
        ``None`` for a model saved without them."""
        self._check_fitted()
        return self._planning_view().coverage

    def _planning_view(self) -> PlanningVAE:
        """This model as planning sees it, built once per fit."""
        if getattr(self, "_planning", None) is None:
            self._planning = PlanningVAE.from_estimator(self)
        return self._planning

    # -- compiled evaluation --------------------------------------------------------------
    def compiled_evaluator(self):
        """The :class:`~learned_constraints.constraint.compiled_mlp.CompiledEvaluator` of h: its
        ``evaluate(x, h_out, J_out, floats, ints)`` equals ``h`` and ``jacobian``.

        Same steps and the same Jacobian as :meth:`~.LearnedManifold.h` and
        :meth:`~.LearnedManifold.jacobian` (see the class docstring), in plain loops, the weights
        in ``floats`` and ``ints``. Built on the first call and reused by the model afterwards.
        """
        self._check_fitted()
        self._check_constraint()
        if getattr(self, "_compiled_evaluator", None) is None:
            self._compiled_evaluator = build_vae_evaluator(
                encoder=self.encoder_.numpy_weights(),
                decoder=self.decoder_.numpy_weights(),
                mean=self.mean_,
                scale=self.scale_,
                latent_dim=self.latent_dim,
                foot_steps=int(self.foot_steps),
                reference_normals=self.reference_normals_,
                damping=GRAM_DAMPING,
                max_step=MAX_LATENT_STEP,
            )
        return self._compiled_evaluator

    # -- checkpoints ----------------------------------------------------------------------
    @classmethod
    def _params_from_json(cls, params: dict, fitted: dict) -> dict:
        """The constructor arguments of a checkpoint's ``params`` (JSON keeps ``hidden_sizes`` as a list)."""
        hidden_sizes = params.get("hidden_sizes")
        # A model saved before foot_steps bounded an exact foot-point search by refinement_steps; it
        # now takes the default number of steps.
        params = {name: value for name, value in params.items() if name != "refinement_steps"}
        return {**params, "hidden_sizes": None if hidden_sizes is None else tuple(hidden_sizes)}

    @classmethod
    def _from_checkpoint(cls, meta: dict, arrays: dict[str, np.ndarray]) -> VAE:
        """:meth:`LearnedManifold._from_checkpoint`, with the stored choices checked."""
        model = super()._from_checkpoint(meta, arrays)
        model._check_choices()
        return model
