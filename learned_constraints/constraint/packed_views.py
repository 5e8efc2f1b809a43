"""Views of the slots of a packed model (:mod:`.packed_arrays`), for jitted code: no copies.

``floats`` and ``ints`` as :func:`~.packed_arrays.pack_arrays` returns them; ``slot`` the index of
an array in the sequence packed.
"""

from __future__ import annotations

import numba

from .packed_arrays import SLOT_HEADER


@numba.njit(cache=True)
def slot_count(ints):
    """The number of slots."""
    return ints[0]


@numba.njit(cache=True)
def slot_shape(ints, slot):
    """``(n0, n1, n2)``: the slot's shape padded with 1 to three dimensions."""
    start = 1 + SLOT_HEADER * slot
    return ints[start + 1], ints[start + 2], ints[start + 3]


@numba.njit(cache=True)
def float_vector(floats, ints, slot):
    """A 1-D float slot, as a view (n0,)."""
    start = 1 + SLOT_HEADER * slot
    offset = ints[start]
    return floats[offset : offset + ints[start + 1]]


@numba.njit(cache=True)
def float_matrix(floats, ints, slot):
    """A 2-D float slot, as a view (n0, n1)."""
    start = 1 + SLOT_HEADER * slot
    offset, rows, columns = ints[start], ints[start + 1], ints[start + 2]
    return floats[offset : offset + rows * columns].reshape((rows, columns))


@numba.njit(cache=True)
def float_cube(floats, ints, slot):
    """A 3-D float slot, as a view (n0, n1, n2)."""
    start = 1 + SLOT_HEADER * slot
    offset, n0, n1, n2 = ints[start], ints[start + 1], ints[start + 2], ints[start + 3]
    return floats[offset : offset + n0 * n1 * n2].reshape((n0, n1, n2))


@numba.njit(cache=True)
def int_vector(ints, slot):
    """A 1-D integer slot, as a view (n0,)."""
    start = 1 + SLOT_HEADER * slot
    offset = ints[start]
    return ints[offset : offset + ints[start + 1]]


@numba.njit(cache=True)
def int_matrix(ints, slot):
    """A 2-D integer slot, as a view (n0, n1)."""
    start = 1 + SLOT_HEADER * slot
    offset, rows, columns = ints[start], ints[start + 1], ints[start + 2]
    return ints[offset : offset + rows * columns].reshape((rows, columns))
