"""Input checks: shapes, NaN/inf, too few points, dimension mismatches."""

import numpy as np
import pytest

from learned_constraints import DimensionMismatch, InvalidData
from learned_constraints.validation import check_samples, check_state


@pytest.mark.parametrize(
    "X, kwargs, error, match",
    [
        (np.zeros(5), {}, InvalidData, r"must be 2-D with shape \(N, d\)"),
        (np.zeros((2, 3, 4)), {}, InvalidData, "must be 2-D"),
        (np.zeros(3), {"ambient_dim": 3}, InvalidData, r"X.reshape\(1, -1\)"),
        (np.array([[0.0, np.nan], [1.0, 2.0]]), {}, InvalidData, "NaN or inf in 1 row"),
        (np.array([[0.0, np.inf]]), {}, InvalidData, "NaN or inf"),
        (np.zeros((3, 2)), {"min_samples": 10}, InvalidData, "at least 10 are needed"),
        (np.zeros((3, 2)), {"ambient_dim": 3}, DimensionMismatch, "d=2 columns, but the model or problem has d=3"),
        ([["a", "b"]], {}, InvalidData, "numeric array"),
    ],
)
def test_bad_samples_raise(X, kwargs, error, match):
    with pytest.raises(error, match=match):
        check_samples(X, **kwargs)


def test_good_samples_become_contiguous_float64():
    X = check_samples(np.arange(12, dtype=np.int32).reshape(3, 4)[:, ::2])
    assert X.dtype == np.float64 and X.flags.c_contiguous and X.shape == (3, 2)


def test_check_state():
    assert check_state([1, 2, 3], 3).dtype == np.float64
    with pytest.raises(InvalidData, match=r"shape \(3,\)"):
        check_state([1, 2], 3)
    with pytest.raises(InvalidData, match="NaN"):
        check_state([1, np.nan, 3], 3)
