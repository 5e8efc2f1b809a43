"""numba functions of site poses for the robot constraints: h and dh/dphi at kinematic features phi.

Each is ``function(phi (n,), parameters (p,), h_out (l,), dh_dphi_out (l, n))`` in the layout of
:mod:`learned_constraints.kinematic_features` (per site: position, then the rotation row-major, 12
entries). The robot constraints compile :func:`site_constraint`, which runs one of them by a code,
into one-callback OMPL kernels
(:func:`learned_constraints.constraint.compiled_mlp.feature_function_kernels`): one compile on a
machine for all of them, where each function of its own would be compiled apart. The robot
constraints name it (:data:`problems.robot_manifolds.SITE_CONSTRAINT`) without importing this
module: only compiling the kernels needs numba.
"""

from __future__ import annotations

import numba

from .robot_manifolds import AT_POINT, ON_PLANE, UPRIGHT

SITE = 12
"""Features per site: position (3), rotation row-major (9)."""


@numba.njit(cache=True)
def _upright(phi, site, h_out, dh_dphi, row, pole):
    """Rows ``row`` and ``row + 1``: 2 (z_x, z_y) / (1 + z_z) of site ``site``'s z-axis
    (:func:`problems.robot_manifolds.upright_residual`)."""
    first = SITE * site + 3  # R[i, 2] is phi[first + 3 i + 2]
    zx, zy, zz = phi[first + 2], phi[first + 5], phi[first + 8]
    denominator = max(1.0 + zz, pole)
    if 1.0 + zz < pole:
        h_out[row], h_out[row + 1] = 2.0 / pole, 0.0
    else:
        h_out[row], h_out[row + 1] = 2.0 * zx / denominator, 2.0 * zy / denominator
    dh_dphi[row, first + 2] = 2.0 / denominator
    dh_dphi[row, first + 8] = -2.0 * zx / denominator**2
    dh_dphi[row + 1, first + 5] = 2.0 / denominator
    dh_dphi[row + 1, first + 8] = -2.0 * zy / denominator**2


@numba.njit(cache=True)
def on_plane(phi, parameters, h_out, dh_dphi):
    """h = n . p - c of site 0; parameters (n_x, n_y, n_z, c)."""
    dh_dphi[:] = 0.0
    h_out[0] = -parameters[3]
    for i in range(3):
        h_out[0] += parameters[i] * phi[i]
        dh_dphi[0, i] = parameters[i]


@numba.njit(cache=True)
def upright(phi, parameters, h_out, dh_dphi):
    """h = upright residual of site 0's z-axis; parameters (pole,)."""
    dh_dphi[:] = 0.0
    _upright(phi, 0, h_out, dh_dphi, 0, parameters[0])


@numba.njit(cache=True)
def at_point(phi, parameters, h_out, dh_dphi):
    """h = p - point of site 0; parameters = point (3,)."""
    dh_dphi[:] = 0.0
    for i in range(3):
        h_out[i] = phi[i] - parameters[i]
        dh_dphi[i, i] = 1.0


@numba.njit(cache=True)
def handover(phi, parameters, h_out, dh_dphi):
    """h = [p_0 - p_1, upright residual of site 0's z-axis]; parameters (pole,)."""
    dh_dphi[:] = 0.0
    for i in range(3):
        h_out[i] = phi[i] - phi[SITE + i]
        dh_dphi[i, i] = 1.0
        dh_dphi[i, SITE + i] = -1.0
    _upright(phi, 0, h_out, dh_dphi, 3, parameters[0])


@numba.njit(cache=True)
def site_constraint(phi, parameters, h_out, dh_dphi):
    """The function ``parameters[0]`` names (``ON_PLANE``, ...), given ``parameters[1:]``."""
    code, own = parameters[0], parameters[1:]
    if code == ON_PLANE:
        on_plane(phi, own, h_out, dh_dphi)
    elif code == UPRIGHT:
        upright(phi, own, h_out, dh_dphi)
    elif code == AT_POINT:
        at_point(phi, own, h_out, dh_dphi)
    else:
        handover(phi, own, h_out, dh_dphi)
