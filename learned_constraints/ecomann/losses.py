"""The ECoMaNN training loss: norm levels, Jacobian subspace alignment and the siamese terms.

Terms (each averaged over the slots that survived cleaning; distances are divided by epsilon
so that every term is in "levels" and one set of weights fits every dataset):

* ``norm_level``: (||h(q)|| - i epsilon)^2, 0 on the manifold.
* ``signed_level``: ||h(q + i epsilon A c_k) - i epsilon c_k||^2. The reflection and same-level
  terms below ask that h(q + i epsilon A c_k) = i epsilon R c_k for one orthogonal R shared by
  the whole manifold (A the aligned normal frame); any such R can be absorbed by the output layer,
  so this term fixes R = I and states the same goal as a direct regression target, which removes
  the sign plateau that the norm alone has (||h|| cannot tell +h from -h).
* ``null_space``: ||J V_T||_F^2 / ||J||_F^2, the part of the Jacobian's row space that lies in
  the local tangent space V_T (0 iff the tangent space is inside J's null space). This replaces
  the authors' four SVD-based terms: with P_T = V_T V_T^T it equals ||P_T P_R||^2 scaled by J's
  singular values, needs no per-sample SVD and has smooth gradients where singular values meet.
* ``row_space`` (l > 1 only): ||l G / tr(G) - I||_F^2 / l with G = (J V_N)(J V_N)^T: the rows of
  J must span the whole normal space V_N, not a line in it.
* ``reflection``: h(q - v) = -h(q + v) for the mirror copies.
* ``same_level``: all copies at the same (level, direction) slot have the same h vector (the
  variance across the batch's sources).
* ``fraction``: h has the same direction h/||h|| at every level of a normal ray.
* ``far_field``: ((||h(p)|| - D(p)) / D(p))^2 for points p spread over the bounding box, D the
  distance to the nearest sample (see :func:`.augmentation.far_field_points`): no zeros of h far
  from the data. A relative error, so that the far points do not outweigh the shell.
* ``on_manifold``: ||h(q)||^2 at the samples themselves. ``norm_level`` holds them too, but as
  one slot in P; the zero set is what a projection ends on, so it gets a term of its own.
* ``far_landing``: where Gauss-Newton steps from the far points land, after each of
  ``LANDING_STEPS`` steps: log(1 + ||N_x^T m||^2 / epsilon^2 + ||m||^2 / D(p)^2),
  q_0 = p, q_(k+1) = q_k - J^+ h(q_k), x(q) the sample nearest to q, N_x its aligned normal
  basis (both held constant in the gradient) and m = q_k - x(q_k) the miss. The first part is
  the distance off the manifold (to first order), in levels: a landing between samples costs
  nothing there, one beside the manifold costs as much however far p started. The second keeps
  the landing among the data, where h was taught, relative to how far p started: a start far
  from the data may land farther from a sample than one close by. A step may land on any
  sample: "land near the data" has a smooth solution (head for the closest point of the
  manifold), where a target of the nearest sample to p would jump between Voronoi cells. A step
  field that leads to the data from everywhere leaves no basin for a spurious zero set, which
  random far points seldom hit when l > 1 (it is thin). The log keeps the rare near-singular J
  from dominating.

The Jacobian is computed forward-mode through the tanh layers, (M, l, d) in one pass, and the
total is differentiated by ordinary backpropagation (no double backward, no per-sample SVD).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import torch

from ..exceptions import InvalidOption
from ..networks import TanhMLP
from ..newton import FLOAT32_RIDGE, RIDGE

_TINY = 1e-12


@dataclass(frozen=True)
class ECoMaNNLossWeights:
    """Weights of the loss terms (the authors use 1 for each of theirs; see the module docstring)."""

    norm_level: float = 1.0
    signed_level: float = 1.0
    null_space: float = 1.0
    row_space: float = 1.0
    reflection: float = 1.0
    same_level: float = 1.0
    fraction: float = 1.0
    far_field: float = 1.0
    far_landing: float = 3.0
    on_manifold: float = 3.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (isinstance(value, (int, float)) and value >= 0 and value == value):
                raise InvalidOption(f"Loss weight '{name}' must be a number >= 0, got {value!r}.")


def mlp_value_and_jacobian(
    network: TanhMLP, inputs: torch.Tensor, input_jacobians: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Output and Jacobian of a tanh MLP, forward mode, differentiable.

    Args:
        network: The MLP.
        inputs: Shape (M, n).
        input_jacobians: d inputs / d x (M, n, d) when the inputs are functions of points x, or None:
            the Jacobian is then with respect to the inputs (d = n). The d tangents are carried
            through the layers rather than the n of the inputs, which costs d/n as much.

    Returns:
        ``(outputs (M, l), jacobians (M, l, d))``.
    """
    layers = list(network.layers)
    first = layers[0]
    if len(layers) == 1:  # affine: h = W x + b
        jacobian = first.weight if input_jacobians is None else first.weight @ input_jacobians
        return first(inputs), jacobian.expand(len(inputs), *jacobian.shape[-2:])
    hidden = torch.tanh(first(inputs))
    # tangents[k] = d hidden / d x_k, shape (d, M, width): every layer is one large matrix product.
    if input_jacobians is None:
        tangents = first.weight.T[:, None, :] * (1.0 - hidden**2)[None]
    else:
        tangents = (first.weight @ input_jacobians).permute(2, 0, 1) * (1.0 - hidden**2)[None]
    for layer in layers[1:-1]:
        hidden = torch.tanh(layer(hidden))
        tangents = (tangents @ layer.weight.T) * (1.0 - hidden**2)[None]
    last = layers[-1]
    return last(hidden), (tangents @ last.weight.T).permute(1, 2, 0)


LANDING_STEPS = 2
"""Gauss-Newton steps rolled out from each far point by the ``far_landing`` term."""


def gauss_newton_steps(outputs: torch.Tensor, jacobians: torch.Tensor) -> torch.Tensor:
    """Gauss-Newton steps J^+ h, (M, l) values and (M, l, d) Jacobians -> (M, d).

    The ridge is :data:`~learned_constraints.newton.rule.RIDGE` ||J||_F^2 in float64 and
    :data:`~learned_constraints.newton.rule.FLOAT32_RIDGE` ||J||_F^2 in lower precision. Kept beside
    the numpy step (:func:`~learned_constraints.newton.batched.gauss_newton_step`) because training and
    the zero-set refinement differentiate through it.
    """
    codim = outputs.shape[1]
    gram = jacobians @ jacobians.transpose(-1, -2)
    relative_ridge = RIDGE if gram.dtype == torch.float64 else FLOAT32_RIDGE
    ridge = relative_ridge * torch.diagonal(gram, dim1=-2, dim2=-1).sum(-1).clamp_min(_TINY)
    gram = gram + ridge[:, None, None] * torch.eye(codim, dtype=gram.dtype, device=gram.device)
    return (jacobians.transpose(-1, -2) @ torch.linalg.solve(gram, outputs[..., None]))[..., 0]


def _weighted_mean(values: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    return (values * weights).sum() / weights.sum().clamp_min(1.0)


ValueAndJacobian = Callable[..., tuple[torch.Tensor, torch.Tensor]]
"""The network's h and input Jacobian at normalised points: (M, d) -> ((M, l), (M, l, d)), differentiable.

Called with a second argument where the batch holds the network's inputs at those points ready-made
(``point_inputs``/``far_inputs`` (.., n) and their Jacobians ``point_input_jacobians``/
``far_input_jacobians`` (.., n, d), e.g. a robot's site poses): ``(inputs (M, n), dinputs/dx (M, n, d))``."""


def _evaluate(value_and_jacobian: ValueAndJacobian, batch: dict, prefix: str, points: torch.Tensor):
    """``value_and_jacobian`` at points (M, d), with the batch's ready-made inputs of ``prefix`` if any."""
    if f"{prefix}_inputs" not in batch:
        return value_and_jacobian(points)
    inputs, jacobians = batch[f"{prefix}_inputs"], batch[f"{prefix}_input_jacobians"]
    return value_and_jacobian(
        points, (inputs.reshape(len(points), -1), jacobians.reshape(len(points), -1, points.shape[1]))
    )


def ecomann_loss(
    value_and_jacobian: ValueAndJacobian,
    batch: dict[str, torch.Tensor],
    slots: dict[str, torch.Tensor],
    output_levels: float,
    level_size: float,
    weights: ECoMaNNLossWeights,
    nearest_sample: Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]] | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The weighted total loss on a mini-batch of sources and every term separately.

    Args:
        value_and_jacobian: The network's h and Jacobian at normalised points (e.g.
            :func:`mlp_value_and_jacobian` with the network bound).
        batch: ``points`` (B, P, d), ``valid`` (B, P) float 0/1, ``tangent_bases`` (B, d, d-l),
            ``normal_bases`` (B, d, l), ``far_points`` (B, F, d) and ``far_offsets`` (B, F, d) (from the
            nearest sample), all in normalised coordinates.
        slots: Shared slot layout: ``levels`` (P,) int, ``mirror_slots`` (P,) int and
            ``coefficients`` (P, l), the unit offset direction c_k of each slot in the aligned
            normal frame (zeros for slot 0); see :mod:`.augmentation`.
        output_levels: How many levels one unit of network output stands for.
        level_size: epsilon [normalised units], to express far-field distances in levels.
        weights: Term weights.
        nearest_sample: Maps points (M, d) to the nearest samples (M, d) and their aligned
            normal bases (M, d, l), normalised; ``None`` leaves ``far_landing`` at 0 (it needs
            the data).

    Returns:
        ``(total, terms)``: the scalar loss and a dict of the unweighted terms.
    """
    points, valid = batch["points"], batch["valid"]
    n_sources, n_slots, ambient_dim = points.shape
    outputs, jacobians = _evaluate(value_and_jacobian, batch, "point", points.reshape(-1, ambient_dim))
    codim = outputs.shape[1]
    outputs = outputs.reshape(n_sources, n_slots, codim) * output_levels  # in levels
    jacobians = jacobians.reshape(n_sources, n_slots, codim, ambient_dim)
    norms = torch.sqrt((outputs**2).sum(-1) + _TINY)
    terms: dict[str, torch.Tensor] = {}
    terms["norm_level"] = _weighted_mean((norms - slots["levels"]) ** 2, valid)
    terms["on_manifold"] = (outputs[:, 0] ** 2).sum(-1).mean()
    signed_targets = slots["levels"][:, None] * slots["coefficients"]  # (P, l), in levels
    terms["signed_level"] = _weighted_mean(((outputs - signed_targets) ** 2).sum(-1), valid)

    jacobian_energy = (jacobians**2).sum((-1, -2)) + _TINY
    tangent_part = torch.einsum("bpld,bdm->bplm", jacobians, batch["tangent_bases"])
    terms["null_space"] = _weighted_mean((tangent_part**2).sum((-1, -2)) / jacobian_energy, valid)
    if codim > 1:
        normal_part = torch.einsum("bpld,bdk->bplk", jacobians, batch["normal_bases"])
        gram = normal_part @ normal_part.transpose(-1, -2)
        trace = torch.diagonal(gram, dim1=-2, dim2=-1).sum(-1) + _TINY
        identity = torch.eye(codim, dtype=gram.dtype, device=gram.device)
        deviation = codim * gram / trace[..., None, None] - identity
        terms["row_space"] = _weighted_mean((deviation**2).sum((-1, -2)) / codim, valid)
    else:
        terms["row_space"] = outputs.new_zeros(())

    off = slots["levels"] > 0
    off_outputs, off_valid = outputs[:, off], valid[:, off]
    if off_outputs.shape[1]:
        mirror = slots["mirror_slots"][off]
        pair_valid = off_valid * valid[:, mirror]
        terms["reflection"] = _weighted_mean(((off_outputs + outputs[:, mirror]) ** 2).sum(-1), pair_valid)

        slot_mean = (off_outputs * off_valid[..., None]).sum(0) / off_valid.sum(0).clamp_min(1.0)[:, None]
        terms["same_level"] = _weighted_mean(((off_outputs - slot_mean) ** 2).sum(-1), off_valid)

        n_levels = int(slots["levels"].max())
        directions_per_level = off_outputs.shape[1] // n_levels
        unit = (off_outputs / norms[:, off, None]).reshape(n_sources, n_levels, directions_per_level, codim)
        ray_valid = off_valid.reshape(n_sources, n_levels, directions_per_level)
        ray_mean = (unit * ray_valid[..., None]).sum(1, keepdim=True) / ray_valid.sum(1, keepdim=True).clamp_min(1.0)[
            ..., None
        ]
        terms["fraction"] = _weighted_mean(((unit - ray_mean) ** 2).sum(-1), ray_valid)
    else:
        for name in ("reflection", "same_level", "fraction"):
            terms[name] = outputs.new_zeros(())

    far_points, far_offsets = batch["far_points"], batch["far_offsets"]
    if far_points.shape[1]:
        far_outputs, far_jacobians = _evaluate(value_and_jacobian, batch, "far", far_points.reshape(-1, ambient_dim))
        far_offsets = far_offsets.reshape(-1, ambient_dim)
        far_distances = torch.linalg.vector_norm(far_offsets, dim=-1).clamp_min(level_size)
        far_norms = torch.linalg.vector_norm(far_outputs, dim=-1) * output_levels
        far_levels = far_distances / level_size
        terms["far_field"] = (((far_norms - far_levels) / far_levels.clamp_min(1.0)) ** 2).mean()
        if nearest_sample is not None:
            landed = far_points.reshape(-1, ambient_dim) - gauss_newton_steps(far_outputs, far_jacobians)
            landings = []
            for step_index in range(LANDING_STEPS):
                if step_index:
                    landed = landed - gauss_newton_steps(*value_and_jacobian(landed))
                target, target_normals = nearest_sample(landed.detach())
                miss = landed - target
                off_manifold = (torch.einsum("md,mdk->mk", miss, target_normals) ** 2).sum(-1) / level_size**2
                spread = (miss**2).sum(-1) / far_distances**2
                landings.append(torch.log1p(off_manifold + spread).mean())
            terms["far_landing"] = sum(landings) / len(landings)
        else:
            terms["far_landing"] = outputs.new_zeros(())
    else:
        terms["far_field"] = terms["far_landing"] = outputs.new_zeros(())

    total = sum(getattr(weights, name) * value for name, value in terms.items())
    return total, terms
