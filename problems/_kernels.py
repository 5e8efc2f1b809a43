"""numba kernels for the per-state arithmetic of the robot constraints (OMPL calls them ~1e5 times
per solve, where numpy's per-call overhead on 2x6 arrays would dominate MuJoCo's own cost).

The Newton step of their projection is :func:`learned_constraints.min_norm_step.gauss_newton_update`,
shared with the learned constraints' compiled kernels."""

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
