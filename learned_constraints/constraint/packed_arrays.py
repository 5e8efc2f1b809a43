"""A model's arrays packed into two flat arrays, which compiled code reads as views.

The compiled constraint kernels (:mod:`learned_constraints.constraint.compiled_mlp`) are compiled
once per kind of model, not per model: a model reaches them at call time as two arguments,
``floats`` (float64) and ``ints`` (int64), from which the jitted code takes its weights, tables
and kinematic chains as views, without copying. Two arguments cost a call almost nothing; a tuple
of a dozen arrays would cost more than the network it describes.

Layout: ``ints`` starts with the slot count n, then 4 entries per slot (offset, and the shape padded
with 1 to three dimensions), then the data of the integer slots; ``floats`` holds the data of the
float slots. A slot's offset is into ``floats`` or ``ints`` by its dtype, which the reader knows.
Jitted code reads the slots with :mod:`.packed_views`; this module needs numpy only, so that planning
can pack a model without importing numba.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..exceptions import InvalidData

SLOT_HEADER = 4
"""Entries per slot in the header: offset, three sizes."""


def pack_arrays(arrays: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Pack arrays (float or integer, up to 3-D) into ``(floats, ints)``, slot i holding ``arrays[i]``.

    Returns:
        ``floats`` (F,) float64 and ``ints`` (I,) int64, C-contiguous and read-only.

    Raises:
        InvalidData: An array of more than 3 dimensions, or neither float nor integer.
    """
    arrays = [np.asarray(array) for array in arrays]
    header = [len(arrays)]
    float_chunks, int_chunks = [], []
    float_size, int_size = 0, 1 + SLOT_HEADER * len(arrays)
    for index, array in enumerate(arrays):
        if array.ndim > 3:
            raise InvalidData(f"Slot {index}: arrays of at most 3 dimensions can be packed, got shape {array.shape}.")
        shape = list(array.shape) + [1] * (3 - array.ndim)
        if np.issubdtype(array.dtype, np.floating):
            header += [float_size, *shape]
            float_chunks.append(array.astype(np.float64).ravel())
            float_size += array.size
        elif np.issubdtype(array.dtype, np.integer):
            header += [int_size, *shape]
            int_chunks.append(array.astype(np.int64).ravel())
            int_size += array.size
        else:
            raise InvalidData(f"Slot {index}: only float and integer arrays can be packed, got {array.dtype}.")
    floats = np.concatenate([np.zeros(0), *float_chunks])
    ints = np.concatenate([np.asarray(header, dtype=np.int64), *int_chunks])
    for packed in (floats, ints):
        packed.flags.writeable = False
    return floats, ints


__all__ = ["SLOT_HEADER", "pack_arrays"]
