"""Move a trained network's zero set onto its samples, to float64 precision, keeping its shape.

Mini-batch training in float32 leaves a learned h a little off its own samples: every term of the
ECoMaNN loss pulls on the same weights, and the zero set is one of them. OMPL asks more of a
constraint: its default tolerance is ||h|| <= 1e-4 at every state, start and goal included.
:func:`refine_zero_set` is the last step of training. It runs damped Gauss-Newton
(Levenberg-Marquardt) iterations in float64, on full batches, over the network's parameters, on
two kinds of residual:

* the network's output at the samples x_i, which should be 0;
* at anchors a_i = x_i + J(x_i)^+ c_i (c_i uniform in [-1, 1]^l, J the trained network's input
  Jacobian: points up to one output unit off the zero set), the change of the level difference
  (h(a_i) - h(x_i)) - (h_0(a_i) - h_0(x_i)) against the trained network h_0, weighted by
  :data:`ANCHOR_WEIGHT`. The zero set moves onto the samples; the levels around it, and so the
  Jacobian, stay as trained.

Each iteration solves the P x P normal equations of the P refined parameters by Cholesky, with
Marquardt's diagonal damping. For a tall m x P residual Jacobian this costs one matrix product,
where scipy's ``least_squares`` factors the m x P matrix itself (QR or SVD) at every iteration.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
import scipy.linalg
import torch
from torch.func import functional_call, jacrev, vmap
from tqdm.auto import tqdm

from ..networks import TanhMLP
from ..training import single_thread
from .losses import gauss_newton_steps, mlp_value_and_jacobian

ANCHORS = 500
"""Anchors in the refinement, at a seeded subset of the refined samples."""
ANCHOR_WEIGHT = 0.03
"""Weight of the anchor residuals against the zero residuals."""
MAX_REFINED_PARAMETERS = 2000
"""The trailing layers whose parameters add up to at most this many are refined (at least the last
layer), the others keep their trained weights: every layer of the authors' widths on up to 9
inputs, the last layer of a 64-wide network. Each iteration solves a system of this size."""
REFINED_SAMPLES = 4000
"""Samples in the refinement, a seeded subset of larger datasets. Between refined samples the zero
set is only as exact as training left it, so a subset much smaller than the data leaves ||h|| on
the true manifold above OMPL's tolerance in places (``python -m benchmarks.exact_constraints``
measures ||h|| on the true manifolds)."""
_INITIAL_DAMPING, _MAX_DAMPING = 1e-3, 1e8


@dataclass(frozen=True)
class RefinementReport:
    """What :func:`refine_zero_set` did; residuals are network outputs at the samples [output units].

    Attributes:
        iterations: Accepted iterations.
        refined_parameters: How many parameters were refined (see :data:`MAX_REFINED_PARAMETERS`).
        max_before, max_after: Largest ||output|| at the refined samples before and after.
        median_before, median_after: Its median before and after.
        seconds: Wall time [s].
        interrupted: Ctrl-C stopped it (the last accepted iteration is kept).
    """

    iterations: int
    refined_parameters: int
    max_before: float
    max_after: float
    median_before: float
    median_after: float
    seconds: float
    interrupted: bool = False

    def to_json(self) -> dict:
        """This report as JSON types, for a checkpoint."""
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> RefinementReport:
        """The report of :meth:`to_json`."""
        return cls(**data)


def refine_zero_set(
    network: TanhMLP, inputs: np.ndarray, max_iterations: int, rng: np.random.Generator, progress: bool = False
) -> RefinementReport:
    """Refine ``network`` in place (float64) so that it is 0 at ``inputs``, its levels kept (module docstring).

    Args:
        network: The trained network, float64.
        inputs: The network's inputs at the samples, shape (N, n).
        max_iterations: At most this many accepted iterations; 0 changes nothing.
        rng: Draws the subset of samples and the anchors.
        progress: Show a progress bar (one tick per iteration, the largest residual) on stderr.

    Returns:
        The :class:`RefinementReport`.
    """
    with single_thread():  # torch's small evaluations; the normal equations use numpy's threads
        return _refine(network, inputs, max_iterations, rng, progress)


def _refine(
    network: TanhMLP, inputs: np.ndarray, max_iterations: int, rng: np.random.Generator, progress: bool
) -> RefinementReport:
    started = time.perf_counter()
    if len(inputs) > REFINED_SAMPLES:
        inputs = inputs[np.sort(rng.choice(len(inputs), REFINED_SAMPLES, replace=False))]
    zeros = torch.as_tensor(inputs, dtype=torch.float64)
    anchored = torch.from_numpy(np.sort(rng.choice(len(zeros), min(ANCHORS, len(zeros)), replace=False)))
    with torch.no_grad():
        anchors = zeros[anchored] + _unit_steps(network, zeros[anchored], rng)
        kept_levels = network(anchors) - network(zeros[anchored])
    names = _refined_names(network)
    parameters = {name: value.detach().clone() for name, value in network.named_parameters() if name in names}
    fixed = {name: value.detach() for name, value in network.named_parameters() if name not in names}

    def output(values: dict[str, torch.Tensor], point: torch.Tensor) -> torch.Tensor:
        return functional_call(network, {**fixed, **values}, (point[None],))[0]

    def residuals(values: dict[str, torch.Tensor]) -> torch.Tensor:
        with torch.no_grad():
            at_zeros = functional_call(network, {**fixed, **values}, (zeros,))
            levels = functional_call(network, {**fixed, **values}, (anchors,)) - at_zeros[anchored]
        return torch.cat([at_zeros.reshape(-1), ANCHOR_WEIGHT * (levels - kept_levels).reshape(-1)])

    def residual_jacobian(values: dict[str, torch.Tensor]) -> torch.Tensor:
        per_point = vmap(jacrev(output), in_dims=(None, 0))
        at_zeros, at_anchors = per_point(values, zeros), per_point(values, anchors)
        zero_rows = torch.cat([at_zeros[name].reshape(n_zero_rows, -1) for name in names], 1)
        anchor_rows = torch.cat([at_anchors[name].reshape(len(anchors) * codim, -1) for name in names], 1)
        anchored_rows = zero_rows.reshape(len(zeros), codim, -1)[anchored].reshape(len(anchors) * codim, -1)
        return torch.cat([zero_rows, ANCHOR_WEIGHT * (anchor_rows - anchored_rows)])

    codim = kept_levels.shape[1]
    n_zero_rows = len(zeros) * codim
    current = residuals(parameters)
    before = current[:n_zero_rows].reshape(-1, codim).norm(dim=1)
    cost, damping, iterations, interrupted = float(current @ current), _INITIAL_DAMPING, 0, False
    bar = tqdm(total=max_iterations, desc="zero-set refinement", disable=not progress, leave=False)
    try:
        while iterations < max_iterations and damping <= _MAX_DAMPING:
            jacobian = residual_jacobian(parameters).numpy()
            gradient, normal_matrix = jacobian.T @ current.numpy(), jacobian.T @ jacobian
            diagonal = np.diagonal(normal_matrix) + 1e-12
            growth = 2.0
            while damping <= _MAX_DAMPING:
                try:
                    factor = scipy.linalg.cho_factor(normal_matrix + np.diag(damping * diagonal), check_finite=False)
                except np.linalg.LinAlgError:  # not positive definite at this damping
                    damping *= growth
                    continue
                step = scipy.linalg.cho_solve(factor, -gradient, check_finite=False)
                candidate = _moved(parameters, names, torch.from_numpy(step))
                candidate_residuals = residuals(candidate)
                candidate_cost = float(candidate_residuals @ candidate_residuals)
                predicted = float(step @ (damping * diagonal * step - gradient))
                if candidate_cost < cost:
                    # Nielsen's update: the better the quadratic model predicted the gain, the less damping.
                    ratio = (cost - candidate_cost) / max(predicted, 1e-300)
                    damping *= max(1.0 / 3.0, 1.0 - (2.0 * ratio - 1.0) ** 3)
                    parameters, current, cost, iterations = (
                        candidate,
                        candidate_residuals,
                        candidate_cost,
                        iterations + 1,
                    )
                    bar.update(1)
                    bar.set_postfix(largest=f"{float(current[:n_zero_rows].abs().max()):.2e}")
                    break
                damping, growth = damping * growth, growth * 2.0
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    with torch.no_grad():
        for name, value in network.named_parameters():
            if name in parameters:
                value.copy_(parameters[name])
    after = current[:n_zero_rows].reshape(-1, codim).norm(dim=1)
    return RefinementReport(
        iterations=iterations,
        refined_parameters=sum(value.numel() for value in parameters.values()),
        max_before=float(before.max()),
        max_after=float(after.max()),
        median_before=float(before.median()),
        median_after=float(after.median()),
        seconds=time.perf_counter() - started,
        interrupted=interrupted,
    )


def _unit_steps(network: TanhMLP, points: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    """Minimum-norm input steps J^+ c from points (M, n) to outputs changed by c ~ U[-1, 1]^l: (M, n)."""
    outputs, jacobians = mlp_value_and_jacobian(network, points)
    targets = torch.from_numpy(rng.uniform(-1.0, 1.0, size=outputs.shape))
    return gauss_newton_steps(targets, jacobians)


def _refined_names(network: TanhMLP) -> list[str]:
    """The parameter names of the trailing layers that fit :data:`MAX_REFINED_PARAMETERS` (at least the last)."""
    names, total = [], 0
    for index in reversed(range(len(network.layers))):
        layer = network.layers[index]
        size = layer.weight.numel() + layer.bias.numel()
        if names and total + size > MAX_REFINED_PARAMETERS:
            break
        names = [f"layers.{index}.weight", f"layers.{index}.bias", *names]
        total += size
    return names


def _moved(parameters: dict[str, torch.Tensor], names: list[str], step: torch.Tensor) -> dict[str, torch.Tensor]:
    """``parameters`` plus the flat ``step``, split in the order of ``names``."""
    moved, start = {}, 0
    for name in names:
        value = parameters[name]
        moved[name] = value + step[start : start + value.numel()].reshape(value.shape)
        start += value.numel()
    return moved
