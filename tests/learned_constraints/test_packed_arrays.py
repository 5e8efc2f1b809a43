"""Packed model arrays: every slot reads back as it was packed, in numba, as a view."""

import numba
import numpy as np
import pytest

from learned_constraints import InvalidData
from learned_constraints.constraint.packed_arrays import pack_arrays
from learned_constraints.constraint.packed_views import (
    float_cube,
    float_matrix,
    float_vector,
    int_matrix,
    int_vector,
    slot_count,
    slot_shape,
)


@numba.njit
def _read_back(floats, ints):
    return (
        float_vector(floats, ints, 0).copy(),
        int_matrix(ints, 1).copy(),
        float_cube(floats, ints, 2).copy(),
        int_vector(ints, 3).copy(),
        float_matrix(floats, ints, 4).copy(),
        float_matrix(floats, ints, 5).copy(),
        slot_count(ints),
        slot_shape(ints, 2),
    )


def test_every_slot_reads_back_exactly():
    rng = np.random.default_rng(0)
    arrays = [
        rng.standard_normal(5),
        rng.integers(-9, 9, size=(3, 4)),
        rng.standard_normal((2, 3, 3)),
        np.array([7, 0, 2], dtype=np.int32),
        rng.standard_normal((4, 2)).T,  # not contiguous: packed as its values
        np.zeros((3, 0)),
    ]
    floats, ints = pack_arrays(arrays)
    assert floats.dtype == np.float64 and ints.dtype == np.int64
    assert not floats.flags.writeable and not ints.flags.writeable
    *read, count, shape = _read_back(floats, ints)
    assert count == len(arrays) and shape == (2, 3, 3)
    for original, back in zip(arrays, read):
        assert back.shape == original.shape
        np.testing.assert_array_equal(back, original)


@numba.njit
def _sum_of_view(floats, ints):
    view = float_matrix(floats, ints, 0)
    return view.ctypes.data - floats.ctypes.data, view.sum()


def test_a_view_is_not_a_copy():
    floats, ints = pack_arrays([np.arange(6.0).reshape(2, 3)])
    offset, total = _sum_of_view(floats, ints)
    assert offset == 0 and total == 15.0


@pytest.mark.parametrize(
    "array, match", [(np.zeros((1, 1, 1, 1)), "at most 3 dimensions"), (np.array(["a"]), "float and integer")]
)
def test_what_cannot_be_packed_is_refused(array, match):
    with pytest.raises(InvalidData, match=match):
        pack_arrays([np.zeros(2), array])
