"""The VAE constraint compiled with numba: h and its exact Jacobian for one configuration.

It evaluates the same steps as ``VAE._h_torch`` (encoder mean, shrunk Gauss-Newton refinement
of the latent point, normal-space residual) and differentiates them in forward mode: every
quantity carries its derivative with respect to the d inputs, and the decoder also propagates
its Hessian in z, which the derivative of a Gauss-Newton step needs. The weights are closure
constants, so numba compiles them into the function.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numba
import numpy as np

Layers = Sequence[tuple[np.ndarray, np.ndarray]]


def _pack(layers: Layers) -> tuple[np.ndarray, np.ndarray]:
    """Flatten ``(W, b)`` pairs: parameters (P,) and a table (n_layers, 4) of out, in, offsets."""
    table, chunks, offset = [], [], 0
    for weight, bias in layers:
        rows, columns = weight.shape
        table.append((rows, columns, offset, offset + rows * columns))
        chunks += [np.ascontiguousarray(weight, dtype=np.float64).ravel(), np.asarray(bias, dtype=np.float64)]
        offset += rows * columns + rows
    return np.concatenate(chunks), np.array(table, dtype=np.int64)


@numba.njit(cache=True)
def _layer(params, table, index):
    rows, columns, start, bias_start = table[index]
    weight = params[start:bias_start].reshape((rows, columns))
    bias = params[bias_start : bias_start + rows]
    return weight, bias


@numba.njit(cache=True)
def _encoder_mean(x, params, table, latent_dim, mean, scale):
    """Encoder mean z (m,) and dz/dx (m, d)."""
    d = x.size
    value = (x - mean) / scale
    derivative = np.zeros((d, d))
    for i in range(d):
        derivative[i, i] = 1.0 / scale[i]
    n_layers = table.shape[0]
    for index in range(n_layers - 1):
        weight, bias = _layer(params, table, index)
        value = np.tanh(weight @ value + bias)
        derivative = (1.0 - value**2).reshape((-1, 1)) * (weight @ derivative)
    weight, bias = _layer(params, table, n_layers - 1)
    return weight[:latent_dim] @ value + bias[:latent_dim], weight[:latent_dim] @ derivative


@numba.njit(cache=True)
def _decoder_second_order(z, params, table, mean, scale):
    """D(z) (d,), dD/dz (d, m) and d2D/dz2 (d, m, m), in original coordinates."""
    m = z.size
    value = z.copy()
    first = np.eye(m)
    second = np.zeros((m, m, m))
    n_layers = table.shape[0]
    for index in range(n_layers):
        weight, bias = _layer(params, table, index)
        pre = weight @ value + bias
        pre_first = weight @ first
        pre_second = (weight @ second.reshape((second.shape[0], m * m))).reshape((weight.shape[0], m, m))
        if index == n_layers - 1:
            value, first, second = pre, pre_first, pre_second
        else:
            value = np.tanh(pre)
            slope = 1.0 - value**2
            curvature = -2.0 * value * slope
            second = np.empty_like(pre_second)
            for i in range(weight.shape[0]):
                for j in range(m):
                    for k in range(m):
                        second[i, j, k] = (
                            curvature[i] * pre_first[i, j] * pre_first[i, k] + slope[i] * pre_second[i, j, k]
                        )
            first = slope.reshape((-1, 1)) * pre_first
    d = value.size
    decoded = mean + scale * value
    jacobian = scale.reshape((-1, 1)) * first
    hessian = scale.reshape((-1, 1, 1)) * second
    return decoded, jacobian, hessian


@numba.njit(cache=True)
def _jacobian_derivatives(hessian, latent_derivative):
    """dJ/dx_p = sum_k H[:, :, k] dz_k/dx_p for every p: shape (d, m, d)."""
    d, m, _ = hessian.shape
    n_inputs = latent_derivative.shape[1]
    out = np.zeros((d, m, n_inputs))
    for p in range(n_inputs):
        for k in range(m):
            out[:, :, p] += hessian[:, :, k] * latent_derivative[k, p]
    return out


@numba.njit(cache=True)
def _evaluate(
    x, h_out, jacobian_out, encoder, encoder_table, decoder, decoder_table,
    mean, scale, reference, counts, constants,
):
    d = x.size
    m, refinement_steps = counts[0], counts[1]
    damping, max_step = constants[0], constants[1]
    identity_m = np.eye(m)
    latent, latent_derivative = _encoder_mean(x, encoder, encoder_table, m, mean, scale)
    for _ in range(refinement_steps):
        decoded, jacobian, hessian = _decoder_second_order(latent, decoder, decoder_table, mean, scale)
        jacobian_derivative = _jacobian_derivatives(hessian, latent_derivative)
        residual = x - decoded
        residual_derivative = np.eye(d) - jacobian @ latent_derivative
        gram_inverse = np.linalg.inv(jacobian.T @ jacobian + damping * identity_m)
        step = gram_inverse @ (jacobian.T @ residual)
        squash = 1.0 / np.sqrt(1.0 + (step @ step) / max_step**2)
        new_derivative = latent_derivative.copy()
        for p in range(d):
            jp = jacobian_derivative[:, :, p]
            gram_p = jp.T @ jacobian + jacobian.T @ jp
            gradient_p = jp.T @ residual + jacobian.T @ residual_derivative[:, p]
            step_p = gram_inverse @ (gradient_p - gram_p @ step)
            squash_p = -(squash**3) * (step @ step_p) / max_step**2
            new_derivative[:, p] += squash_p * step + squash * step_p
        latent = latent + squash * step
        latent_derivative = new_derivative
    decoded, jacobian, hessian = _decoder_second_order(latent, decoder, decoder_table, mean, scale)
    jacobian_derivative = _jacobian_derivatives(hessian, latent_derivative)
    residual = x - decoded
    residual_derivative = np.eye(d) - jacobian @ latent_derivative
    gram_inverse = np.linalg.inv(jacobian.T @ jacobian + damping * identity_m)
    projector = np.eye(d) - jacobian @ gram_inverse @ jacobian.T
    projector_derivative = np.empty((d, d, d))
    for p in range(d):
        jp = jacobian_derivative[:, :, p]
        gram_p = jp.T @ jacobian + jacobian.T @ jp
        projector_derivative[:, :, p] = -(
            jp @ gram_inverse @ jacobian.T
            + jacobian @ gram_inverse @ jp.T
            - jacobian @ gram_inverse @ gram_p @ gram_inverse @ jacobian.T
        )
    if d - m == 1:
        column = 0
        for i in range(1, d):
            if projector[i, i] > projector[column, column]:
                column = i
        frame = np.empty((d, d))
        frame[:, :m] = jacobian
        frame[:, m] = projector[:, column]
        sign = 1.0 if np.linalg.det(frame) >= 0.0 else -1.0
        root = np.sqrt(projector[column, column])
        normal = sign * projector[:, column] / root
        h_out[0] = normal @ residual
        for p in range(d):
            normal_p = sign * (
                projector_derivative[:, column, p] / root
                - projector[:, column] * projector_derivative[column, column, p] / (2.0 * root**3)
            )
            jacobian_out[0, p] = normal_p @ residual + normal @ residual_derivative[:, p]
    else:
        normal_residual = projector @ residual
        h_out[:] = reference.T @ normal_residual
        for p in range(d):
            jacobian_out[:, p] = reference.T @ (
                projector_derivative[:, :, p] @ residual + projector @ residual_derivative[:, p]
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
) -> Callable[[np.ndarray, np.ndarray, np.ndarray], None]:
    """Compile ``f(x (d,), h_out (l,), J_out (l, d))`` for one fitted VAE.

    Args:
        encoder: Encoder layers ``(W, b)``; the first ``latent_dim`` outputs are the mean.
        decoder: Decoder layers ``(W, b)``.
        mean: Standardisation offset, shape (d,).
        scale: Standardisation scale, shape (d,).
        latent_dim: m.
        refinement_steps: Gauss-Newton steps (as the model).
        reference_normals: Reference normal basis for l > 1, shape (d, l) (ignored for l = 1).
        damping: Added to J^T J.
        max_step: Largest latent step.
    """
    encoder_params, encoder_table = _pack(encoder)
    decoder_params, decoder_table = _pack(decoder)
    mean = np.ascontiguousarray(mean, dtype=np.float64)
    scale = np.ascontiguousarray(scale, dtype=np.float64)
    reference = np.ascontiguousarray(reference_normals, dtype=np.float64)
    # Integers and floats go in arrays: numba would specialise (recompile) on closure scalars.
    counts = np.array([latent_dim, refinement_steps], dtype=np.int64)
    constants = np.array([damping, max_step], dtype=np.float64)

    @numba.njit
    def evaluate(x, h_out, jacobian_out):
        _evaluate(
            x, h_out, jacobian_out, encoder_params, encoder_table, decoder_params, decoder_table,
            mean, scale, reference, counts, constants,
        )

    return evaluate
