"""Training a VAE: beta-weighted ELBO, a held-out validation split and best-epoch selection."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
from tqdm.auto import tqdm

from .exceptions import InvalidData, InvalidOption
from .networks import TanhMLP


@dataclass(frozen=True)
class VAETrainingOptions:
    """Settings of :func:`train_vae`.

    Attributes:
        beta: Weight of the KL divergence (mean over batch and latent dimensions, as the authors).
        epochs: Passes over the training split.
        batch_size: Mini-batch size.
        learning_rate: Adam step size.
        validation_fraction: Share of the points held out; the epoch with the lowest validation
            loss is kept (0: the lowest training loss).
        progress: tqdm bar on stderr.
    """

    beta: float = 0.25
    epochs: int = 200
    batch_size: int = 128
    learning_rate: float = 3e-3
    validation_fraction: float = 0.15
    progress: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.beta, (int, float)) and np.isfinite(self.beta) and self.beta >= 0):
            raise InvalidOption(f"beta must be a finite number >= 0, got {self.beta!r}.")
        for name in ("epochs", "batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise InvalidOption(f"{name} must be an integer >= 1, got {value!r}.")
        if not (isinstance(self.learning_rate, (int, float)) and self.learning_rate > 0):
            raise InvalidOption(f"learning_rate must be > 0, got {self.learning_rate!r}.")
        if not (isinstance(self.validation_fraction, (int, float)) and 0 <= self.validation_fraction < 1):
            raise InvalidOption(
                f"validation_fraction must be in [0, 1), got {self.validation_fraction!r}."
            )


@dataclass(frozen=True)
class TrainingHistory:
    """What :func:`train_vae` did.

    Attributes:
        train_loss: Mean training loss per epoch, shape (epochs,).
        validation_loss: Validation loss per epoch, shape (epochs,) (NaN without a split).
        best_epoch: Index of the kept epoch.
        best_validation_loss: Its selection loss.
    """

    train_loss: np.ndarray
    validation_loss: np.ndarray
    best_epoch: int
    best_validation_loss: float


def vae_loss(
    encoder: TanhMLP, decoder: TanhMLP, X: torch.Tensor, beta: float, noise: torch.Tensor | None
) -> torch.Tensor:
    """Reconstruction MSE (mean over dimensions of standardised data) + beta * KL divergence.

    Args:
        X: Standardised points, shape (B, d).
        noise: Reparameterisation noise, shape (B, m); None decodes the mean (deterministic).
    """
    latent_dim = decoder.layers[0].in_features
    encoded = encoder(X)
    mean, log_variance = encoded[:, :latent_dim], encoded[:, latent_dim:]
    latent = mean if noise is None else mean + noise * torch.exp(0.5 * log_variance)
    reconstruction = ((decoder(latent) - X) ** 2).mean()
    divergence = -0.5 * (1.0 + log_variance - mean**2 - torch.exp(log_variance)).mean()
    return reconstruction + beta * divergence


def train_vae(
    encoder: TanhMLP,
    decoder: TanhMLP,
    X: np.ndarray,
    options: VAETrainingOptions,
    generator: torch.Generator,
) -> TrainingHistory:
    """Train ``encoder`` and ``decoder`` in place and leave them at the best epoch.

    Args:
        encoder: d -> 2m network (mean, log-variance).
        decoder: m -> d network.
        X: Standardised training points, shape (N, d).
        options: Settings.
        generator: Random source of the split, the batch order and the noise.

    Returns:
        The loss history.
    """
    data = torch.from_numpy(np.ascontiguousarray(X))
    order = torch.randperm(len(data), generator=generator)
    n_validation = int(round(options.validation_fraction * len(data))) if options.validation_fraction else 0
    n_validation = min(max(n_validation, 1 if options.validation_fraction else 0), len(data) - 1)
    validation, train = data[order[:n_validation]], data[order[n_validation:]]
    latent_dim = decoder.layers[0].in_features
    parameters = list(encoder.parameters()) + list(decoder.parameters())
    optimizer = torch.optim.Adam(parameters, lr=options.learning_rate)
    train_losses, validation_losses = [], []
    best = (np.inf, -1, None)
    bar = tqdm(range(options.epochs), desc="VAE", unit="epoch", disable=not options.progress, leave=False)
    for epoch in bar:
        permutation = torch.randperm(len(train), generator=generator)
        total = 0.0
        for start in range(0, len(train), options.batch_size):
            batch = train[permutation[start : start + options.batch_size]]
            noise = torch.randn(len(batch), latent_dim, generator=generator, dtype=torch.float64)
            loss = vae_loss(encoder, decoder, batch, options.beta, noise)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(batch)
        train_losses.append(total / len(train))
        with torch.no_grad():
            selection = vae_loss(encoder, decoder, validation if n_validation else train, options.beta, None)
        validation_losses.append(float(selection) if n_validation else np.nan)
        if float(selection) < best[0]:
            best = (float(selection), epoch, copy.deepcopy((encoder.state_dict(), decoder.state_dict())))
        bar.set_postfix(train=f"{train_losses[-1]:.4f}", valid=f"{float(selection):.4f}")
    bar.close()
    if best[2] is None:
        raise InvalidData(
            "VAE training diverged (the loss is NaN or inf in every epoch). Check the data for "
            "outliers, or lower learning_rate."
        )
    encoder.load_state_dict(best[2][0])
    decoder.load_state_dict(best[2][1])
    return TrainingHistory(np.array(train_losses), np.array(validation_losses), best[1], best[0])
