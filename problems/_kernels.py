"""numba kernels for the per-state arithmetic of the robot constraints (OMPL calls them ~1e5 times
per solve, where numpy's per-call overhead on 2x6 arrays would dominate MuJoCo's own cost)."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def upright_values(xmat: np.ndarray, out: np.ndarray) -> None:
    """out (2,) = 2 (z_x, z_y) / (1 + z_z), z = third column of the flat row-major site_xmat (9,)."""
    denominator = 1.0 + xmat[8]
    if denominator < 1e-9:  # the downward pole (robot_manifolds.POLE)
        out[0] = 2e9
        out[1] = 0.0
        return
    out[0] = 2.0 * xmat[2] / denominator
    out[1] = 2.0 * xmat[5] / denominator


@numba.njit(cache=True)
def upright_jacobian(xmat: np.ndarray, jacr: np.ndarray, d: int, out: np.ndarray) -> None:
    """out (2, d): d(upright_values)/dq from the site's angular Jacobian jacr (3, >= d)."""
    zx, zy, zz = xmat[2], xmat[5], xmat[8]
    denominator = max(1.0 + zz, 1e-9)
    scale = 2.0 / denominator
    xy = zx * zy / denominator
    a00, a01, a02 = -scale * xy, scale * (zz + zx * zx / denominator), -scale * zy
    a10, a11, a12 = -scale * (zz + zy * zy / denominator), scale * xy, scale * zx
    for i in range(d):
        wx, wy, wz = jacr[0, i], jacr[1, i], jacr[2, i]
        out[0, i] = a00 * wx + a01 * wy + a02 * wz
        out[1, i] = a10 * wx + a11 * wy + a12 * wz


@numba.njit(cache=True)
def squared_norm(values: np.ndarray) -> float:
    total = 0.0
    for v in values:
        total += v * v
    return total


@numba.njit(cache=True)
def gauss_newton_update(x: np.ndarray, values: np.ndarray, jacobian: np.ndarray) -> None:
    """x -= J^T (J J^T + eps I)^-1 h in place (minimum-norm step; Cholesky of the l x l Gram matrix)."""
    l, d = jacobian.shape
    gram = np.empty((l, l))
    largest = 1e-300
    for i in range(l):
        for j in range(i + 1):
            total = 0.0
            for k in range(d):
                total += jacobian[i, k] * jacobian[j, k]
            gram[i, j] = total
            gram[j, i] = total
            largest = max(largest, abs(total))
    for i in range(l):
        gram[i, i] += 1e-12 * largest
    # Cholesky factor in the lower triangle, then two triangular solves.
    for j in range(l):
        total = gram[j, j]
        for k in range(j):
            total -= gram[j, k] * gram[j, k]
        pivot = np.sqrt(max(total, 1e-300))
        gram[j, j] = pivot
        for i in range(j + 1, l):
            total = gram[i, j]
            for k in range(j):
                total -= gram[i, k] * gram[j, k]
            gram[i, j] = total / pivot
    weights = values.copy()
    for i in range(l):
        for k in range(i):
            weights[i] -= gram[i, k] * weights[k]
        weights[i] /= gram[i, i]
    for i in range(l - 1, -1, -1):
        for k in range(i + 1, l):
            weights[i] -= gram[k, i] * weights[k]
        weights[i] /= gram[i, i]
    for k in range(d):
        step = 0.0
        for i in range(l):
            step += jacobian[i, k] * weights[i]
        x[k] -= step
