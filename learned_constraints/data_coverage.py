"""Where a model's training samples lie: distances to them, their spacing, and where the data ends.

A learned h is taught near its samples; far from them it is an extrapolation. :class:`DataCoverage`
answers how far a configuration is from the nearest training sample (in joint space, the samples'
own units) and whether that is beyond :attr:`DataCoverage.extrapolation_radius`, the widest gap
inside the data itself.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

MAX_GAP_SAMPLES = 1000
""":attr:`DataCoverage.widest_gap` is measured on at most this many samples (every k-th, in their
order, so that each recorded stroke keeps its shape), which bounds its cost (O(n^2) distances)."""
EXTRAPOLATION_GAPS = 1.0
""":attr:`DataCoverage.extrapolation_radius` in units of :attr:`DataCoverage.widest_gap`."""


class DataCoverage:
    """Distances to a model's training samples, by a KD-tree built when it is made (so that a
    planner's first query, timed with the plan, does not pay for importing ``scipy.spatial``).

    Args:
        samples: The training samples, shape (N, d), N >= 2 [joint units].
    """

    def __init__(self, samples: npt.ArrayLike) -> None:
        from scipy.spatial import cKDTree  # here: only planning with a learned model needs it

        self.samples = np.ascontiguousarray(samples, dtype=np.float64)
        if self.samples.ndim != 2 or len(self.samples) < 2:
            raise ValueError(f"DataCoverage needs samples of shape (N >= 2, d), got {self.samples.shape}.")
        self._tree = cKDTree(self.samples)
        self._median_spacing: float | None = None
        self._widest_gap: float | None = None

    def nearest(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Distance to the nearest sample (N,) and its index (N,), for points X (N, d)."""
        distance, index = self._tree.query(np.asarray(X, dtype=np.float64), k=1)
        return distance, index

    def distance(self, X: npt.ArrayLike) -> np.ndarray:
        """Distance of each point of X (N, d) to the nearest training sample, shape (N,)."""
        return self.nearest(X)[0]

    @property
    def median_spacing(self) -> float:
        """The median distance of a sample to its nearest other sample."""
        if self._median_spacing is None:
            self._median_spacing = float(np.median(self._tree.query(self.samples, k=2)[0][:, 1]))
        return self._median_spacing

    @property
    def widest_gap(self) -> float:
        """The longest edge of the Euclidean minimum spanning tree of the samples: the widest jump
        between two parts of the data (between two recorded strokes, for demonstrations recorded as
        strokes; about the spacing, for samples spread evenly). Measured on at most
        :data:`MAX_GAP_SAMPLES` of them (Prim's algorithm)."""
        if self._widest_gap is None:
            stride = -(-len(self.samples) // MAX_GAP_SAMPLES)
            self._widest_gap = _longest_spanning_tree_edge(self.samples[::stride])
        return self._widest_gap

    @property
    def extrapolation_radius(self) -> float:
        """Farther than this from every training sample, h is an extrapolation: :data:`EXTRAPOLATION_GAPS`
        times :attr:`widest_gap`. A point between two strokes is at most half their gap from one of
        them, so points amid the demonstrations stay inside; a point outside the data by more than
        the widest gap inside it does not."""
        return EXTRAPOLATION_GAPS * self.widest_gap


def _longest_spanning_tree_edge(points: np.ndarray) -> float:
    """The longest edge of the Euclidean minimum spanning tree of points (n, d), by Prim's algorithm
    on the full distance matrix (n^2 floats)."""
    n = len(points)
    if n < 2:
        return 0.0
    squared = np.einsum("ij,ij->i", points, points)
    distances = np.sqrt(np.maximum(squared[:, None] + squared[None, :] - 2.0 * points @ points.T, 0.0))
    reach = distances[0].copy()  # distance of each point to the tree
    reach[0] = np.inf
    joined = np.zeros(n, dtype=bool)
    joined[0] = True
    longest = 0.0
    for _ in range(n - 1):
        nearest = int(np.argmin(reach))
        longest = max(longest, float(reach[nearest]))
        joined[nearest] = True
        np.minimum(reach, distances[nearest], out=reach)
        reach[joined] = np.inf
    return longest


__all__ = ["EXTRAPOLATION_GAPS", "MAX_GAP_SAMPLES", "DataCoverage"]
