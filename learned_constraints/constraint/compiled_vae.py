"""The VAE constraint compiled with numba: h and its Jacobian for one configuration.

It runs the same steps as ``VAE._h_torch`` (encoder mean, shrunk and backtracked Gauss-Newton
to the foot point, normal-space residual) in plain loops, and returns the Jacobian that torch autograd gives
for that function (the foot point held constant; see :class:`~learned_constraints.vae.estimator.VAE`). The
weights are packed into two flat arrays (:mod:`learned_constraints.constraint.packed_arrays`), the
arguments of :func:`vae_evaluate`, which is compiled once per machine (numba's cache), not per model.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from .compiled_mlp import CompiledEvaluator
from .packed_arrays import float_matrix, float_vector, int_matrix, int_vector, pack_arrays

Layers = Sequence[tuple[np.ndarray, np.ndarray]]


def _pack(layers: Layers) -> tuple[np.ndarray, np.ndarray]:
    """Flatten ``(W, b)`` pairs: parameters (P,) and a table (n_layers, 4) of rows, columns,
    weight offset, bias offset."""
    table, chunks, offset = [], [], 0
    for weight, bias in layers:
        rows, columns = weight.shape
        table.append((rows, columns, offset, offset + rows * columns))
        chunks += [np.ascontiguousarray(weight, dtype=np.float64).ravel(), np.asarray(bias, dtype=np.float64)]
        offset += rows * columns + rows
    return np.concatenate(chunks), np.array(table, dtype=np.int64)


@numba.njit(cache=True)
def _encoder_mean(x, params, table, latent_dim, mean, scale, width, latent):
    """Writes the encoder mean for x (d,) into latent (m,)."""
    current = np.empty(width)
    following = np.empty(width)
    for i in range(x.size):
        current[i] = (x[i] - mean[i]) / scale[i]
    n_layers = table.shape[0]
    for layer in range(n_layers):
        rows, columns, weights, biases = table[layer]
        last = layer == n_layers - 1
        for i in range(latent_dim if last else rows):
            total = params[biases + i]
            for k in range(columns):
                total += params[weights + i * columns + k] * current[k]
            following[i] = total if last else np.tanh(total)
        current, following = following, current
    for i in range(latent_dim):
        latent[i] = current[i]


@numba.njit(cache=True)
def _decode_with_jacobian(latent, params, table, mean, scale, width, decoded, jacobian):
    """Writes D(z) (d,) and dD/dz (d, m) in original coordinates."""
    m = latent.size
    value = np.zeros(width)
    tangent = np.zeros((width, m))
    next_value = np.empty(width)
    next_tangent = np.empty((width, m))
    for i in range(m):
        value[i] = latent[i]
        tangent[i, i] = 1.0
    n_layers = table.shape[0]
    for layer in range(n_layers):
        rows, columns, weights, biases = table[layer]
        for i in range(rows):
            total = params[biases + i]
            for k in range(columns):
                total += params[weights + i * columns + k] * value[k]
            for j in range(m):
                derivative = 0.0
                for k in range(columns):
                    derivative += params[weights + i * columns + k] * tangent[k, j]
                next_tangent[i, j] = derivative
            if layer < n_layers - 1:
                total = np.tanh(total)
                slope = 1.0 - total * total
                for j in range(m):
                    next_tangent[i, j] *= slope
            next_value[i] = total
        value, next_value = next_value, value
        tangent, next_tangent = next_tangent, tangent
    for i in range(decoded.size):
        decoded[i] = mean[i] + scale[i] * value[i]
        for j in range(m):
            jacobian[i, j] = scale[i] * tangent[i, j]


@numba.njit(cache=True)
def _damped_gram(jacobian, damping):
    d, m = jacobian.shape
    gram = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            total = 0.0
            for i in range(d):
                total += jacobian[i, a] * jacobian[i, b]
            gram[a, b] = total + (damping if a == b else 0.0)
    return gram


@numba.njit(cache=True)
def _evaluate(
    x, h_out, jacobian_out, encoder, encoder_table, decoder, decoder_table, mean, scale, reference, counts, constants
):
    d = x.size
    m, max_steps, width, halvings = counts[0], counts[1], counts[2], counts[3]
    damping, max_step, tolerance, radius, small_step = (
        constants[0],
        constants[1],
        constants[2],
        constants[3],
        constants[4],
    )
    latent = np.empty(m)
    decoded = np.empty(d)
    jacobian = np.empty((d, m))
    residual = np.empty(d)
    trial = np.empty(m)
    trial_decoded = np.empty(d)
    trial_jacobian = np.empty((d, m))
    _encoder_mean(x, encoder, encoder_table, m, mean, scale, width, latent)
    _decode_with_jacobian(latent, decoder, decoder_table, mean, scale, width, decoded, jacobian)
    distance = np.sqrt(np.sum((x - decoded) ** 2))
    for _ in range(max_steps):
        for i in range(d):
            residual[i] = x[i] - decoded[i]
        step = np.linalg.solve(_damped_gram(jacobian, damping), jacobian.T @ residual)
        size = np.sqrt(np.sum(step * step))
        if size <= tolerance:
            break
        step = step / np.sqrt(1.0 + (size / max_step) ** 2)
        accepted = False
        for _ in range(halvings + 1):
            for j in range(m):
                trial[j] = latent[j] + step[j]
            _decode_with_jacobian(trial, decoder, decoder_table, mean, scale, width, trial_decoded, trial_jacobian)
            trial_distance = np.sqrt(np.sum((x - trial_decoded) ** 2))
            if (trial_distance < distance or size <= small_step) and np.sqrt(np.sum(trial * trial)) <= radius:
                latent[:] = trial
                decoded[:] = trial_decoded
                jacobian[:, :] = trial_jacobian
                distance = trial_distance
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
    for i in range(d):  # decoded and jacobian are those of the final latent point
        residual[i] = x[i] - decoded[i]
    projector = np.eye(d) - jacobian @ np.linalg.solve(_damped_gram(jacobian, damping), jacobian.T)
    if d - m == 1:
        column = 0
        for i in range(1, d):
            if projector[i, i] > projector[column, column]:
                column = i
        frame = np.empty((d, d))
        frame[:, :m] = jacobian
        frame[:, m] = projector[:, column]
        determinant = np.linalg.det(frame)
        sign = -1.0 if determinant < 0.0 else 1.0
        root = np.sqrt(projector[column, column])
        value = 0.0
        for i in range(d):
            jacobian_out[0, i] = sign * projector[i, column] / root
            value += jacobian_out[0, i] * residual[i]
        h_out[0] = value
    else:
        rows = reference.T @ projector  # (l, d)
        for r in range(d - m):
            value = 0.0
            for i in range(d):
                jacobian_out[r, i] = rows[r, i]
                value += rows[r, i] * residual[i]
            h_out[r] = value


@numba.njit(cache=True)
def vae_evaluate(x, h_out, jacobian_out, floats, ints):
    """``evaluate`` of a VAE constraint packed by :func:`build_vae_evaluator`."""
    _evaluate(
        x,
        h_out,
        jacobian_out,
        float_vector(floats, ints, 0),
        int_matrix(ints, 1),
        float_vector(floats, ints, 2),
        int_matrix(ints, 3),
        float_vector(floats, ints, 4),
        float_vector(floats, ints, 5),
        float_matrix(floats, ints, 6),
        int_vector(ints, 7),
        float_vector(floats, ints, 8),
    )


def build_vae_evaluator(
    encoder: Layers,
    decoder: Layers,
    mean: np.ndarray,
    scale: np.ndarray,
    latent_dim: int,
    refinement_steps: int,
    reference_normals: np.ndarray,
    damping: float,
    max_step: float,
    tolerance: float,
    halvings: int,
    radius: float,
    small_step: float,
) -> CompiledEvaluator:
    """The compiled evaluator of one fitted VAE: :func:`vae_evaluate` and its packed arrays.

    Args:
        encoder: Encoder layers ``(W, b)``; the first ``latent_dim`` outputs are the mean.
        decoder: Decoder layers ``(W, b)``.
        mean: Standardisation offset, shape (d,).
        scale: Standardisation scale, shape (d,).
        latent_dim: m, the latent dimension.
        refinement_steps: Most foot-point Gauss-Newton steps.
        reference_normals: Reference normal basis for l > 1, shape (d, l) (unused for l = 1).
        damping: Added to the diagonal of J^T J.
        max_step: Largest latent step.
        tolerance: A foot-point step this small ends the iteration.
        halvings: Most halvings of a step that does not reduce ||x - D(z)||.
        radius: Latent points stay in the ball ``|z| <= radius``.
        small_step: Steps shorter than this skip the decrease test.
    """
    encoder_params, encoder_table = _pack(encoder)
    decoder_params, decoder_table = _pack(decoder)
    width = max(int(encoder_table[:, 0].max()), int(decoder_table[:, 0].max()), len(mean), int(latent_dim))
    reference = np.asarray(reference_normals, dtype=np.float64)
    counts = np.array([latent_dim, refinement_steps, width, halvings], dtype=np.int64)
    constants = np.array([damping, max_step, tolerance, radius, small_step], dtype=np.float64)
    arrays = [encoder_params, encoder_table, decoder_params, decoder_table, mean, scale, reference, counts, constants]
    floats, ints = pack_arrays(arrays)
    d = len(mean)
    return CompiledEvaluator(d, d - int(latent_dim), vae_evaluate, floats, ints)
