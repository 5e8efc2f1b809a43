"""Consistent orientation of local normal bases across a sampled manifold.

Local PCA gives each point a normal basis B_i (d, l) with an arbitrary sign (l = 1) or an arbitrary
orthogonal transform of its columns (l > 1). The authors' orthogonal subspace alignment makes them
consistent by walking a spanning tree of the samples and rotating each child's frame onto its
parent's. We do the same with the exact optimum instead of gradient descent: the orthogonal R that
minimises ||I - (B_i R)^T A_p||_F (A_p the parent's aligned frame) is the orthogonal polar factor
of M = B_i^T A_p, R = U V^T from M = U S V^T (orthogonal Procrustes). It ranges over O(l), which
covers both of the authors' candidate copies (B_i and B_i with its first column negated, each
rotated within SO(l)); for l = 1 it is the sign of n_i . n_p.

Tree: the minimum spanning tree of the symmetrised kNN graph (edge weights = distances), walked
breadth-first from a root per connected component; all nodes of one tree depth are aligned in one
batched step.

Separate pieces (the kNN graph has several components, e.g. the two parallel sheets of the Plane
dataset in joint space) are then oriented one after another, each against the closest piece
already oriented, through the closest pair of points (a, b) between them. For l > 1 the frame is
carried across that bridge by Procrustes, as across any tree edge. For l = 1 that would be wrong
for pieces that face each other: two parallel sheets with the same normal direction force h to
change sign a second time between them, a spurious zero sheet where projections end. So when the
bridge w = b - a is mostly along both normals, the sign is chosen to make the normals of the two
facing sides point both towards or both away from each other (n_a . w and n_b . w of opposite
sign), which lets h keep one sign between the pieces.

With features phi(x) (a robot's site poses, which the network sees instead of x), the frames come
from phi instead (:func:`align_to_feature_directions`): a frame that the tree carries parallel in x
twists against the constraint's own directions in phi, and the network, a function of phi, cannot
follow the twist.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial import cKDTree

from ..exceptions import InvalidData


def spanning_tree_parents(neighbor_indices: np.ndarray, neighbor_distances: np.ndarray) -> np.ndarray:
    """Parent of every point in a minimum spanning forest of the kNN graph, walked breadth-first.

    Args:
        neighbor_indices: The K nearest neighbours of each point, shape (N, K).
        neighbor_distances: Their distances, shape (N, K).

    Returns:
        ``parents`` shape (N,): the parent index of each point, -1 for the root of each connected
        component (the component's lowest index).
    """
    n_points, n_neighbors = neighbor_indices.shape
    rows = np.repeat(np.arange(n_points), n_neighbors)
    # Zero-length edges (duplicate points) would vanish from a sparse graph: give them a tiny weight.
    weights = np.maximum(neighbor_distances.ravel(), 1e-300)
    graph = coo_matrix((weights, (rows, neighbor_indices.ravel())), shape=(n_points, n_points)).tocsr()
    graph = graph.maximum(graph.T)
    tree = minimum_spanning_tree(graph)
    tree = tree.maximum(tree.T)
    _, labels = connected_components(tree, directed=False)
    parents = np.full(n_points, -1, dtype=np.int64)
    for component in np.unique(labels):
        root = int(np.flatnonzero(labels == component)[0])
        _, predecessors = breadth_first_order(tree, root, directed=False, return_predecessors=True)
        members = labels == component
        parents[members] = predecessors[members]
    parents[parents < 0] = -1
    return parents


def tree_depths(parents: np.ndarray) -> np.ndarray:
    """Depth of every node of a forest given by ``parents`` (roots have depth 0), shape (N,).

    Pointer jumping: O(N log depth), no loop over nodes.
    """
    nodes = np.arange(parents.size)
    jump = np.where(parents < 0, nodes, parents)
    depths = (parents >= 0).astype(np.int64)  # distance from each node to jump[node]
    while not np.array_equal(jump[jump], jump):
        depths = depths + depths[jump]
        jump = jump[jump]
    return depths


def procrustes_rotations(frames: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Orthogonal R minimising ||frames @ R - targets||_F for each pair (the polar factor).

    Args:
        frames: Orthonormal bases, shape (M, d, l).
        targets: Orthonormal bases, shape (M, d, l).

    Returns:
        R, shape (M, l, l), each in O(l).
    """
    u, _, vt = np.linalg.svd(np.swapaxes(frames, 1, 2) @ targets)
    return u @ vt


def align_normal_bases(
    normal_bases: npt.ArrayLike,
    neighbor_indices: np.ndarray,
    neighbor_distances: np.ndarray,
    points: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Rotate every normal basis onto its spanning-tree parent's, from the roots outwards.

    Args:
        normal_bases: PCA normal bases, shape (N, d, l), orthonormal columns.
        neighbor_indices: kNN indices (self excluded), shape (N, K).
        neighbor_distances: kNN distances, shape (N, K).
        points: The samples, shape (N, d); needed to orient separate pieces against each other
            (without them each piece keeps the orientation of its own root).

    Returns:
        ``(aligned (N, d, l), parents (N,))``: the aligned bases (each the input times an
        orthogonal l x l matrix, so it spans the same normal space) and the tree used.

    Raises:
        InvalidData: Shapes that do not match.
    """
    bases = np.asarray(normal_bases, dtype=np.float64)
    if bases.ndim != 3 or neighbor_indices.shape[0] != bases.shape[0]:
        raise InvalidData(
            f"normal_bases must have shape (N, d, l) with N = {neighbor_indices.shape[0]} rows of the "
            f"neighbour table; got {bases.shape}."
        )
    parents = spanning_tree_parents(neighbor_indices, neighbor_distances)
    depths = tree_depths(parents)
    if points is not None and points.shape[0] != bases.shape[0]:
        raise InvalidData(f"points must have {bases.shape[0]} rows like normal_bases; got {points.shape}.")
    aligned = bases.copy()
    order = np.argsort(depths, kind="stable")
    boundaries = np.searchsorted(depths[order], np.arange(1, depths.max() + 2))
    for start, stop in zip(boundaries[:-1], boundaries[1:]):
        nodes = order[start:stop]
        rotations = procrustes_rotations(bases[nodes], aligned[parents[nodes]])
        aligned[nodes] = bases[nodes] @ rotations
    if points is not None and (parents < 0).sum() > 1:
        _orient_pieces(np.asarray(points, dtype=np.float64), aligned, parents)
    return aligned, parents


FACING = 0.5
"""``|cos|`` between the bridge and both normals above which two l = 1 pieces count as facing."""


def _orient_pieces(points: np.ndarray, aligned: np.ndarray, parents: np.ndarray) -> None:
    """Orient every piece of the forest against the closest piece already oriented (in place)."""
    roots = np.flatnonzero(parents < 0)
    jump = np.where(parents < 0, np.arange(parents.size), parents)
    while not np.array_equal(jump[jump], jump):
        jump = jump[jump]
    sizes = np.array([(jump == root).sum() for root in roots])
    done = jump == roots[np.argmax(sizes)]
    while not done.all():
        done_index = np.flatnonzero(done)
        distances, nearest = cKDTree(points[done_index]).query(points[~done], k=1)
        closest = int(np.argmin(distances))
        b = np.flatnonzero(~done)[closest]
        a = done_index[nearest[closest]]
        piece = jump == jump[b]
        if aligned.shape[2] == 1:
            bridge = points[b] - points[a]
            bridge = bridge / max(np.linalg.norm(bridge), 1e-300)
            along_a, along_b = aligned[a, :, 0] @ bridge, aligned[b, :, 0] @ bridge
            if min(abs(along_a), abs(along_b)) > FACING:
                flip = along_a * along_b > 0
            else:
                flip = aligned[a, :, 0] @ aligned[b, :, 0] < 0
            if flip:
                aligned[piece] *= -1.0
        else:
            rotation = procrustes_rotations(aligned[b][None], aligned[a][None])[0]
            aligned[piece] = aligned[piece] @ rotation
        done |= piece


def alignment_agreement(aligned: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """How well each aligned frame matches its parent's: tr(A_i^T A_p) / l in [-1, 1], shape (N,).

    Roots get 1. Values near 1 everywhere mean a consistent orientation.
    """
    agreement = np.ones(aligned.shape[0])
    children = np.flatnonzero(parents >= 0)
    products = np.einsum("ndl,ndl->n", aligned[children], aligned[parents[children]])
    agreement[children] = products / aligned.shape[2]
    return agreement


def align_to_feature_directions(normal_bases: npt.ArrayLike, feature_jacobians: np.ndarray) -> np.ndarray:
    """Orient every normal basis by the l feature directions that the normal motions move most.

    Each normal basis N_i (d, l) moves the features phi along the image dphi/dx N_i (n, l). The l
    directions D (n, l) nearest to all those images (the top eigenvectors of the sum of their
    orthogonal projectors) are the constraint's directions in phi: for a constraint linear in phi,
    its own rows. Every frame is N_i times the orthogonal polar factor of N_i^T (dphi/dx)^T D, so
    that h(x + N_i R_i c) = c asks h to move along D c in phi wherever x is, one frame for the whole
    manifold (no tree, no pieces).

    Args:
        normal_bases: Normal bases in x, shape (N, d, l), orthonormal columns.
        feature_jacobians: dphi/dx at the samples, shape (N, n, d), in the same units of x.

    Returns:
        The aligned bases, shape (N, d, l): each the input times an orthogonal l x l matrix.

    Raises:
        InvalidData: Shapes that do not match.
    """
    bases = np.asarray(normal_bases, dtype=np.float64)
    jacobians = np.asarray(feature_jacobians, dtype=np.float64)
    if (
        bases.ndim != 3
        or jacobians.ndim != 3
        or jacobians.shape[0] != bases.shape[0]
        or jacobians.shape[2] != bases.shape[1]
    ):
        raise InvalidData(
            f"normal_bases (N, d, l) and feature_jacobians (N, n, d) must share N and d; got {bases.shape} and "
            f"{jacobians.shape}."
        )
    codim = bases.shape[2]
    moved = jacobians @ bases  # (N, n, l): dphi/dx N_i
    images, _ = np.linalg.qr(moved)  # orthonormal bases of their spans
    _, vectors = np.linalg.eigh(np.einsum("iak,ibk->ab", images, images))
    directions = vectors[:, ::-1][:, :codim]
    overlap = moved.transpose(0, 2, 1) @ directions  # (N, l, l): N_i^T (dphi/dx)^T D
    left, _, right = np.linalg.svd(overlap)
    return np.ascontiguousarray(bases @ (left @ right))
