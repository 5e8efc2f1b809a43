"""The VAE constraint compiled with numba: h and its Jacobian for one configuration.

It runs the same steps as ``VAE._h_torch`` (encoder mean, a fixed number of shrunk Gauss-Newton
steps towards the foot point, normal part of the residual in an orthonormal normal frame) in
plain loops, and returns the Jacobian that torch autograd gives for that function (the latent
point and the frame held constant; see :class:`~learned_constraints.vae.estimator.VAE`). The
weights are packed into two flat arrays (:mod:`learned_constraints.constraint.packed_arrays`), the
arguments of :func:`vae_evaluate`, whose kernels are compiled once per machine (:mod:`.compiled_mlp`), not per model.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from .compiled_mlp import CompiledEvaluator
from .packed_arrays import pack_arrays
from .packed_views import float_matrix, float_vector, int_matrix, int_vector

Layers = Sequence[tuple[np.ndarray, np.ndarray]]

NETWORK_FASTMATH = {"contract", "reassoc"}
"""numba's ``fastmath`` flags of the networks: multiplies and adds may fuse and the sums along a
weight row may be reordered (so that they vectorise); NaN and inf are kept. h and J then agree
with torch's to float64 rounding of those sums."""
FRAME_RANK_TOLERANCE = 1e-6
"""For l >= 2: the reference normals A give the normal frame while the smallest eigenvalue of
(P A)^T P A exceeds this (angles below about 89.9 degrees between A and the normal space); see
:func:`normal_frame`."""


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


@numba.njit(cache=True, fastmath=NETWORK_FASTMATH)
def _encoder_mean(x, params, table, mean, scale, current, following, latent):
    """Writes the encoder mean for x (d,) into latent (m,); ``current``, ``following`` (width,) are scratch."""
    latent_dim = latent.size
    for i in range(x.size):
        current[i] = (x[i] - mean[i]) / scale[i]
    n_layers = table.shape[0]
    for layer in range(n_layers):
        rows, columns, weights, biases = table[layer]
        last = layer == n_layers - 1
        for i in range(latent_dim if last else rows):
            row = params[weights + i * columns : weights + (i + 1) * columns]
            total = params[biases + i]
            for k in range(columns):
                total += row[k] * current[k]
            following[i] = total if last else np.tanh(total)
        current, following = following, current
    for i in range(latent_dim):
        latent[i] = current[i]


@numba.njit(cache=True, fastmath=NETWORK_FASTMATH)
def _decode_with_jacobian(
    latent, params, table, mean, scale, value, tangent, next_value, next_tangent, decoded, jacobian
):
    """Writes D(z) (d,) and dD/dz (d, m) in original coordinates.

    ``value``, ``next_value`` (width,) and ``tangent``, ``next_tangent`` (m, width) are scratch: the
    tangents are stored one latent direction per row, so that every inner loop runs along a
    weight row and a tangent row, both contiguous.
    """
    m = latent.size
    for i in range(m):
        value[i] = latent[i]
        for j in range(m):
            tangent[j, i] = 1.0 if i == j else 0.0
    n_layers = table.shape[0]
    for layer in range(n_layers):
        rows, columns, weights, biases = table[layer]
        last = layer == n_layers - 1
        for i in range(rows):
            row = params[weights + i * columns : weights + (i + 1) * columns]
            total = params[biases + i]
            for k in range(columns):
                total += row[k] * value[k]
            slope = 1.0
            if not last:
                total = np.tanh(total)
                slope = 1.0 - total * total
            next_value[i] = total
            for j in range(m):
                derivative = 0.0
                for k in range(columns):
                    derivative += row[k] * tangent[j, k]
                next_tangent[j, i] = slope * derivative
        value, next_value = next_value, value
        tangent, next_tangent = next_tangent, tangent
    for i in range(decoded.size):
        decoded[i] = mean[i] + scale[i] * value[i]
        for j in range(m):
            jacobian[i, j] = scale[i] * tangent[j, i]


@numba.njit(cache=True)
def _inverse_damped_gram(jacobian, damping, inverse):
    """Writes (J^T J + damping I)^{-1} (m, m) into ``inverse``, by Cholesky (J: (d, m); m is small)."""
    d, m = jacobian.shape
    lower = np.zeros((m, m))
    for a in range(m):
        for b in range(a + 1):
            total = damping if a == b else 0.0
            for i in range(d):
                total += jacobian[i, a] * jacobian[i, b]
            for k in range(b):
                total -= lower[a, k] * lower[b, k]
            lower[a, b] = np.sqrt(total) if a == b else total / lower[b, b]
    for column in range(m):  # solve L L^T x = e_column
        for a in range(m):
            total = 1.0 if a == column else 0.0
            for k in range(a):
                total -= lower[a, k] * inverse[k, column]
            inverse[a, column] = total / lower[a, a]
        for a in range(m - 1, -1, -1):
            total = inverse[a, column]
            for k in range(a + 1, m):
                total -= lower[k, a] * inverse[k, column]
            inverse[a, column] = total / lower[a, a]


@numba.njit(cache=True)
def _determinant_sign(matrix):
    """The sign (+1.0 or -1.0; +1.0 for a singular matrix) of det(matrix) (n, n), by LU with partial
    pivoting; ``matrix`` is overwritten."""
    n = matrix.shape[0]
    sign = 1.0
    for column in range(n):
        pivot = column
        for row in range(column + 1, n):
            if abs(matrix[row, column]) > abs(matrix[pivot, column]):
                pivot = row
        if matrix[pivot, column] == 0.0:
            return 1.0
        if pivot != column:
            sign = -sign
            for k in range(n):
                matrix[column, k], matrix[pivot, k] = matrix[pivot, k], matrix[column, k]
        if matrix[column, column] < 0.0:
            sign = -sign
        for row in range(column + 1, n):
            factor = matrix[row, column] / matrix[column, column]
            for k in range(column, n):
                matrix[row, k] -= factor * matrix[column, k]
    return sign


@numba.njit(cache=True)
def normal_frame(projector, reference, frame_out):
    """Writes an orthonormal basis of the normal space at a decoded point into frame_out (d, l), l >= 2.

    The basis nearest the reference normals A (d, l) among the orthonormal bases of the normal
    space: the polar factor P A ((P A)^T P A)^(-1/2), P the normal projector (d, d). It equals A
    where A spans the normal space and turns with the normal space, smoothly, while P A keeps full
    rank. Where it does not (the normal space makes 90 degrees with a reference direction), the l
    coordinate axes e_j of largest P_jj take the place of A.
    """
    d, l = frame_out.shape
    columns = projector @ reference
    gram = columns.T @ columns
    eigenvalues, eigenvectors = np.linalg.eigh(gram)
    if not eigenvalues[0] > FRAME_RANK_TOLERANCE:
        axes = np.argsort(-np.diag(projector), kind="mergesort")[:l]
        columns = np.empty((d, l))
        for c in range(l):
            columns[:, c] = projector[:, axes[c]]
        gram = columns.T @ columns
        eigenvalues, eigenvectors = np.linalg.eigh(gram)
    root = eigenvectors @ np.diag(1.0 / np.sqrt(np.maximum(eigenvalues, 1e-300))) @ eigenvectors.T
    frame_out[:, :] = columns @ root


@numba.njit(cache=True)
def _evaluate(
    x, h_out, jacobian_out, encoder, encoder_table, decoder, decoder_table, mean, scale, reference, counts, constants
):
    d = x.size
    m, n_steps, width = counts[0], counts[1], counts[2]
    damping, max_step = constants[0], constants[1]
    value, next_value = np.empty(width), np.empty(width)
    tangent, next_tangent = np.empty((m, width)), np.empty((m, width))
    latent = np.empty(m)
    decoded = np.empty(d)
    jacobian = np.empty((d, m))
    residual = np.empty(d)
    inverse = np.empty((m, m))
    gradient = np.empty(m)
    _encoder_mean(x, encoder, encoder_table, mean, scale, value, next_value, latent)
    _decode_with_jacobian(
        latent, decoder, decoder_table, mean, scale, value, tangent, next_value, next_tangent, decoded, jacobian
    )
    for _ in range(n_steps):
        _inverse_damped_gram(jacobian, damping, inverse)
        for j in range(m):
            total = 0.0
            for i in range(d):
                total += jacobian[i, j] * (x[i] - decoded[i])
            gradient[j] = total
        squared = 0.0
        for a in range(m):
            total = 0.0
            for b in range(m):
                total += inverse[a, b] * gradient[b]
            residual[a] = total  # the step, kept in the residual's first m entries
            squared += total * total
        shrink = 1.0 / np.sqrt(1.0 + squared / (max_step * max_step))
        for j in range(m):
            latent[j] += shrink * residual[j]
        _decode_with_jacobian(
            latent, decoder, decoder_table, mean, scale, value, tangent, next_value, next_tangent, decoded, jacobian
        )
    for i in range(d):
        residual[i] = x[i] - decoded[i]
    _inverse_damped_gram(jacobian, damping, inverse)
    weighted = jacobian @ inverse  # (d, m)
    projector = np.empty((d, d))
    for i in range(d):
        for k in range(d):
            total = 0.0
            for j in range(m):
                total += weighted[i, j] * jacobian[k, j]
            projector[i, k] = (1.0 if i == k else 0.0) - total
    if d - m == 1:
        column = 0
        for i in range(1, d):
            if projector[i, i] > projector[column, column]:
                column = i
        frame = np.empty((d, d))
        frame[:, :m] = jacobian
        frame[:, m] = projector[:, column]
        sign = _determinant_sign(frame)
        root = np.sqrt(projector[column, column])
        total = 0.0
        for i in range(d):
            jacobian_out[0, i] = sign * projector[i, column] / root
            total += jacobian_out[0, i] * residual[i]
        h_out[0] = total
    else:
        frame = np.empty((d, d - m))
        normal_frame(projector, reference, frame)
        for r in range(d - m):
            total = 0.0
            for i in range(d):
                jacobian_out[r, i] = frame[i, r]
                total += frame[i, r] * residual[i]
            h_out[r] = total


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
    foot_steps: int,
    reference_normals: np.ndarray,
    damping: float,
    max_step: float,
) -> CompiledEvaluator:
    """The compiled evaluator of one fitted VAE: :func:`vae_evaluate` and its packed arrays.

    Args:
        encoder: Encoder layers ``(W, b)``; the first ``latent_dim`` outputs are the mean.
        decoder: Decoder layers ``(W, b)``.
        mean: Standardisation offset, shape (d,).
        scale: Standardisation scale, shape (d,).
        latent_dim: m, the latent dimension.
        foot_steps: K, the Gauss-Newton steps from the encoder mean towards the foot point.
        reference_normals: Reference normal basis for l > 1, shape (d, l) (unused for l = 1).
        damping: Added to the diagonal of J^T J.
        max_step: Latent steps s are shrunk to ``s / sqrt(1 + |s|^2 / max_step^2)``.
    """
    encoder_params, encoder_table = _pack(encoder)
    decoder_params, decoder_table = _pack(decoder)
    width = max(int(encoder_table[:, 0].max()), int(decoder_table[:, 0].max()), len(mean), int(latent_dim))
    reference = np.asarray(reference_normals, dtype=np.float64)
    counts = np.array([latent_dim, foot_steps, width], dtype=np.int64)
    constants = np.array([damping, max_step], dtype=np.float64)
    arrays = [encoder_params, encoder_table, decoder_params, decoder_table, mean, scale, reference, counts, constants]
    floats, ints = pack_arrays(arrays)
    d = len(mean)
    return CompiledEvaluator(d, d - int(latent_dim), floats, ints, evaluate=vae_evaluate)


@numba.njit(cache=True, nogil=True)
def vae_reconstruct(x, out, floats, ints):
    """The reconstruction D(E(x)) of one configuration x (d,) into out (d,), for the VAE packed by
    :func:`build_vae_evaluator` (its ``floats`` and ``ints``)."""
    encoder, encoder_table = float_vector(floats, ints, 0), int_matrix(ints, 1)
    decoder, decoder_table = float_vector(floats, ints, 2), int_matrix(ints, 3)
    mean, scale, counts = float_vector(floats, ints, 4), float_vector(floats, ints, 5), int_vector(ints, 7)
    m, width = counts[0], counts[2]
    value, next_value = np.empty(width), np.empty(width)
    tangent, next_tangent = np.empty((m, width)), np.empty((m, width))
    latent = np.empty(m)
    jacobian = np.empty((x.size, m))
    _encoder_mean(x, encoder, encoder_table, mean, scale, value, next_value, latent)
    _decode_with_jacobian(
        latent, decoder, decoder_table, mean, scale, value, tangent, next_value, next_tangent, out, jacobian
    )
