"""Tanh multilayer perceptrons, the networks behind every learned model.

No batch normalisation: ECoMaNN trains the network's input Jacobian, and batch statistics would
couple samples in it (and differ between training and planning). The networks are float64 (ECoMaNN
trains in float32 and converts back).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn


class TanhMLP(nn.Module):
    """``Linear -> tanh`` for every hidden layer, then a plain ``Linear`` output layer.

    Args:
        in_features: Input size.
        hidden_sizes: Width of each hidden layer.
        out_features: Output size.
        generator: Random source for the initial weights (reproducible by seed).
    """

    def __init__(
        self,
        in_features: int,
        hidden_sizes: Sequence[int],
        out_features: int,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        sizes = [int(in_features), *map(int, hidden_sizes), int(out_features)]
        self.layers = nn.ModuleList(nn.Linear(a, b, dtype=torch.float64) for a, b in zip(sizes[:-1], sizes[1:]))
        self.reset_parameters(generator)

    @classmethod
    def from_numpy_weights(cls, layers: Sequence[tuple[np.ndarray, np.ndarray]]) -> TanhMLP:
        """The network of :meth:`numpy_weights`'s ``[(W (out, in), b (out,)), ...]``, first layer first."""
        network = cls(layers[0][0].shape[1], [weight.shape[0] for weight, _ in layers[:-1]], layers[-1][0].shape[0])
        with torch.no_grad():
            for layer, (weight, bias) in zip(network.layers, layers):
                layer.weight.copy_(torch.from_numpy(np.asarray(weight, dtype=np.float64)))
                layer.bias.copy_(torch.from_numpy(np.asarray(bias, dtype=np.float64)))
        return network

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        """Gaussian weights with every row scaled to unit norm, zero biases (as the authors do)."""
        with torch.no_grad():
            for layer in self.layers:
                weight = torch.randn(layer.weight.shape, generator=generator, dtype=torch.float64)
                layer.weight.copy_(weight / weight.norm(dim=1, keepdim=True))
                layer.bias.zero_()

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """inputs: shape (N, in_features) -> shape (N, out_features)."""
        hidden = inputs
        for layer in self.layers[:-1]:
            hidden = torch.tanh(layer(hidden))
        return self.layers[-1](hidden)

    def numpy_weights(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The layers as ``(W, b)`` pairs, W of shape (out, in), b of shape (out,), float64 copies."""
        return [(layer.weight.detach().numpy().copy(), layer.bias.detach().numpy().copy()) for layer in self.layers]
