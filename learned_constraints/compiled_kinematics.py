"""phi(q) and dphi/dq of kinematic features at one point, jitted: what compiled constraints call.

The chains are the arrays of :data:`~learned_constraints.kinematic_features.ARRAY_SHAPES`
(:meth:`~learned_constraints.kinematic_features.KinematicFeatures.chain_arrays`); the batched numpy
and torch evaluation of the same features is in :mod:`learned_constraints.kinematic_features`.
"""

from __future__ import annotations

import numba
import numpy as np

from .kinematic_features import FIXED, HINGE, SLIDE


@numba.njit(cache=True)
def _multiply_right(rotation, matrix):
    """rotation <- rotation @ matrix, both (3, 3), in place."""
    for i in range(3):
        r0, r1, r2 = rotation[i, 0], rotation[i, 1], rotation[i, 2]
        for j in range(3):
            rotation[i, j] = r0 * matrix[0, j] + r1 * matrix[1, j] + r2 * matrix[2, j]


@numba.njit(cache=True)
def _add_matrix_vector(out, matrix, vector):
    """out (3,) += matrix (3, 3) @ vector (3,)."""
    for i in range(3):
        out[i] += matrix[i, 0] * vector[0] + matrix[i, 1] * vector[1] + matrix[i, 2] * vector[2]


@numba.njit(cache=True)
def _add_cross(out, a, b):
    """out (3,) += a (3,) x b (3,)."""
    out[0] += a[1] * b[2] - a[2] * b[1]
    out[1] += a[2] * b[0] - a[0] * b[2]
    out[2] += a[0] * b[1] - a[1] * b[0]


@numba.njit(cache=True)
def _axis_rotation(out, axis, angle):
    """out (3, 3) <- Rot(axis, angle) = cos I + sin skew(axis) + (1 - cos) axis axis^T, for a unit axis (3,)."""
    cos, sin = np.cos(angle), np.sin(angle)
    for i in range(3):
        for j in range(3):
            out[i, j] = (1.0 - cos) * axis[i] * axis[j]
        out[i, i] += cos
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        out[j, k] -= sin * axis[i]
        out[k, j] += sin * axis[i]


@numba.njit(cache=True)
def evaluate_point(
    q, f_out, J_out, step_kind, step_rotation, step_translation, step_axis, step_joint, step_offset,
    site_step_start, base_rotation, base_position,
):  # fmt: skip
    """phi(q) into f_out (n,) and dphi/dq into J_out (n, d), C-contiguous, for the arrays of
    :data:`~learned_constraints.kinematic_features.ARRAY_SHAPES`
    (in that order;
    :meth:`~learned_constraints.kinematic_features.KinematicFeatures.chain_arrays`). Jitted and cached;
    compiled constraints call it."""
    n_sites = base_position.shape[0]
    if f_out.shape[0] != 12 * n_sites or J_out.shape[0] != 12 * n_sites or J_out.shape[1] != q.shape[0]:
        raise ValueError("evaluate(q, f_out, J_out): the buffers must have shapes (d,), (n,) and (n, d).")
    J_out[:] = 0.0
    step_matrix = np.empty((3, 3))
    hinges = np.empty((step_kind.shape[0], 2, 3))  # world axis and origin of each hinge of the current site
    for site in range(n_sites):
        row, first, last = 12 * site, site_step_start[site], site_step_start[site + 1]
        position, rotation = f_out[row : row + 3], f_out[row + 3 : row + 12].reshape(3, 3)
        position[:], rotation[:] = base_position[site], base_rotation[site]
        for step in range(first, last):
            if step_kind[step] == FIXED:
                _add_matrix_vector(position, rotation, step_translation[step])
                _multiply_right(rotation, step_rotation[step])
                continue
            joint, world_axis = step_joint[step], hinges[step - first, 0]
            angle = q[joint] - step_offset[step]
            world_axis[:] = 0.0
            _add_matrix_vector(world_axis, rotation, step_axis[step])
            if step_kind[step] == SLIDE:
                for i in range(3):
                    position[i] += world_axis[i] * angle
                    J_out[row + i, joint] += world_axis[i]
            else:
                hinges[step - first, 1] = position
                _axis_rotation(step_matrix, step_axis[step], angle)
                _multiply_right(rotation, step_matrix)
        for step in range(first, last):  # dp/dq = w x (p - o), dR/dq = skew(w) R
            if step_kind[step] == HINGE:
                joint, world_axis, lever = step_joint[step], hinges[step - first, 0], hinges[step - first, 1]
                for i in range(3):
                    lever[i] = position[i] - lever[i]
                _add_cross(J_out[row : row + 3, joint], world_axis, lever)
                for column in range(3):
                    _add_cross(J_out[row + 3 + column : row + 12 : 3, joint], world_axis, rotation[:, column])
