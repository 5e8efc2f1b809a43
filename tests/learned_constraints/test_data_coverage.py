"""Where the data ends: distances to the training samples, the widest gap inside them."""

import numpy as np
import pytest
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial.distance import cdist

from learned_constraints.data_coverage import EXTRAPOLATION_GAPS, DataCoverage

GAP = 0.2  # between two neighbouring strokes


@pytest.fixture(scope="module")
def strokes():
    """Ten strokes of 200 points, straight lines 0.2 apart, dense along each (about 5e-3), with noise."""
    rng = np.random.default_rng(0)
    along = np.linspace(0.0, 1.0, 200)
    lines = [np.column_stack([along, np.full(200, GAP * k), np.zeros(200)]) for k in range(10)]
    return np.vstack(lines) + 1e-4 * rng.standard_normal((2000, 3))


def test_the_widest_gap_is_the_longest_spanning_tree_edge():
    points = np.random.default_rng(1).standard_normal((300, 4))
    coverage = DataCoverage(points)
    assert coverage.widest_gap == pytest.approx(minimum_spanning_tree(cdist(points, points)).max(), rel=1e-12)
    assert coverage.extrapolation_radius == EXTRAPOLATION_GAPS * coverage.widest_gap


def test_points_between_strokes_are_inside_and_points_beyond_them_are_not(strokes):
    coverage = DataCoverage(strokes)
    assert coverage.widest_gap == pytest.approx(GAP, rel=0.05)
    assert coverage.median_spacing < GAP / 20  # the strokes are dense: their own spacing says nothing
    between = np.array([[0.5, GAP * 4.5, 0.0], [0.25, GAP * 0.5, 0.0], [0.75, GAP * 7.5, 0.05]])
    beyond = np.array([[0.5, GAP * 9 + 3 * GAP, 0.0], [1.0 + 2 * GAP, 2 * GAP, 0.0], [0.5, 2 * GAP, 2 * GAP]])
    assert (coverage.distance(between) < coverage.extrapolation_radius).all()
    assert (coverage.distance(beyond) > coverage.extrapolation_radius).all()
    np.testing.assert_allclose(coverage.distance(beyond), [3 * GAP, 2 * GAP, 2 * GAP], rtol=1e-2)


def test_too_few_samples_are_refused():
    with pytest.raises(ValueError, match="N >= 2"):
        DataCoverage(np.zeros((1, 3)))
