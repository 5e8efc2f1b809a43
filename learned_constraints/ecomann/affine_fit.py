"""An affine constraint h(q) = A (phi(q) - mu) fitted to demonstrations, robust to noise and outliers.

The simplest h that can explain a constraint on a robot's site poses: where the constraint is
linear in the pose features phi (the gripper points down: the third column of its rotation is
(0, 0, -1); the tool stays at one height), the features of every demonstrated configuration lie on
an affine subspace, whatever the joints do. A global PCA of the features finds it: the directions
the demonstrations leave constant (their spread is at the noise level) against those they move in
(spread at the scale of the motion), split at a clear gap in the spectrum. Without features,
phi(q) = q and the subspace is a flat in joint space.

Several constant feature directions may constrain the same motions (the rotation's third column and
third row both say "pointing down"); l, the number of constraints, is the rank of their Jacobian with
respect to q at the demonstrations. Of the first-order constants, the l combinations whose Jacobian
keeps its rank at every demonstration are kept (a mix of the third column and the third row loses
rank at some yaw, and there the zero set branches off the manifold), whitened so that J J^T is
about I on average: ||h(q)|| then approximates the distance of q to the manifold [data units], as
ECoMaNN's networks do.

The fit is a least-squares one (PCA), so the zero set passes through the middle of the noise.
Points off the constraint (a tool lifted between two strokes, a slip) are set aside: the fit is
repeated on the points whose residual is within :data:`OUTLIER_MEDIANS` median residuals, until the
set stops changing. The fit is accepted only if held-out whole demonstrations satisfy it as well as
the demonstrations it was fitted on (group k-fold), so a curved constraint that a flat only
approximates (between the strokes it would be wrong) is rejected and left to the network.

Everything is numpy; one fit of 2000 points with 12 features takes milliseconds.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import replace

import numpy as np
import scipy.linalg
import scipy.optimize

from ..constraint.affine import AffineFit
from ..exceptions import InvalidData

MIN_SPECTRAL_GAP = 10.0
"""The constant directions are split from the moving ones at the largest ratio of consecutive
spreads (see ``feature_spreads``), if it is at least this."""
METRIC_REGULARISATION = 1e-9
"""Added to the feature-rate metric, as a share of its mean eigenvalue, for feature directions that no
joint motion changes."""
RESIDUAL_FLOOR = 1e-6
"""Spreads below this share of the largest count as equal (exact constants differ by rounding)."""
OUTLIER_FLOOR = 1e-3
"""Residuals below this share of the motion's widest spread are never outliers: in exact data (the
residuals of a controller's lag, or of the precision the data was made with) there is no noise to
measure outliers against."""
FIRST_ORDER_SHARE = 1e-2
"""Combinations of the constant directions whose mean squared rate of change with q is below this share
of the largest are constant to second order and left out of h."""
CHECK_QUANTILE = 0.99
CHECK_FLOOR = 1e-3
"""``off_constraint`` flags a point whose deviation along a constant direction exceeds
:data:`OUTLIER_MEDIANS` times this quantile of the inliers' deviations there (their noise), or this
share of the features' RMS spread, whichever is larger."""
AXIS_SHARE = 0.9
"""A feature axis whose projection onto the constant directions has at least this length is a start of
the choice of h's combinations (see ``_best_conditioned_combinations``)."""
MAX_AXIS_STARTS = 1000
"""At most this many l-subsets of those axes are tried as starts."""
MIN_RANK_GAP = 10.0
"""l is where the sorted median singular values of the constant directions' Jacobians drop by at
least this factor; a weaker drop means the data cannot tell l."""
OUTLIER_MEDIANS = 4.0
"""A point whose residual ||h|| exceeds this many times the median residual is set aside as off the
constraint (for Gaussian noise in l = 3 directions, about 1e-7 of the points would be)."""
MAX_HELDOUT_RATIO = 2.0
"""Accepted if the held-out demonstrations' RMS residual is at most this many times the RMS
residual of the demonstrations the fit saw."""
N_FOLDS = 5
"""Folds of the held-out check (fewer with fewer demonstrations)."""
MAX_TRIMMING_ROUNDS = 10
ROBUST_START_POINTS = 600
"""Most points, evenly spread, that the robust first fit (:data:`ROBUST_SUPPORT`) estimates from."""
ROBUST_SUPPORT = 0.75
"""The first fit's location and covariance are the minimum covariance determinant estimate of this
share of (at most :data:`ROBUST_START_POINTS` of) the points: up to a quarter may be outliers."""


def fit_affine_constraint(
    features: np.ndarray, feature_jacobians: np.ndarray, groups: np.ndarray, codim: int | None = None
) -> AffineFit:
    """Fit h(q) = A (phi(q) - mu) to demonstrations, setting outliers aside.

    Args:
        features: phi at the samples, shape (N, n).
        feature_jacobians: dphi/dq at the samples, shape (N, n, d).
        groups: The demonstration of each sample, shape (N,) int; one group: no grouping.
        codim: l if known; ``None`` estimates it.

    Returns:
        The fit; ``accepted`` says whether it explains the data.
    """
    n_points = len(features)
    inliers = np.ones(n_points, dtype=bool)
    start = _robust_start(features)
    fit = None
    for _ in range(MAX_TRIMMING_ROUNDS):
        fit = _fit_once(features, feature_jacobians, inliers, codim, start)
        start = None
        if fit.matrix.shape[0] == 0:
            break
        residuals = fit.residuals(features)
        median = np.median(residuals[inliers])
        extent = float(fit.feature_spreads[-1])  # the widest spread of the motion [joint-space units]
        new_inliers = residuals <= max(OUTLIER_MEDIANS * median, OUTLIER_FLOOR * extent)
        if np.array_equal(new_inliers, inliers):
            break
        inliers = new_inliers
    set_aside = ~inliers
    if fit.matrix.shape[0] == 0:
        return _rejected(fit, set_aside, fit.reason)
    heldout_ratio = _heldout_ratio(features, feature_jacobians, groups, inliers, fit.codim, fit.n_constant)
    if not heldout_ratio <= MAX_HELDOUT_RATIO:
        reason = (
            f"held-out demonstrations leave the affine constraint {heldout_ratio:.1f} times as far as the fitted "
            f"ones (at most {MAX_HELDOUT_RATIO:g} accepted)"
        )
        return _rejected(fit, set_aside, reason, heldout_ratio)
    deviations = np.abs((features[inliers] - fit.offset) @ fit.check_matrix.T)  # (N_inliers, m)
    spread = float(np.sqrt(np.mean(np.var(features[inliers], axis=0))))
    tolerance = np.maximum(OUTLIER_MEDIANS * np.quantile(deviations, CHECK_QUANTILE, axis=0), CHECK_FLOOR * spread)
    return replace(fit, set_aside=set_aside, heldout_ratio=heldout_ratio, check_tolerance=tolerance)


def _rejected(fit: AffineFit, set_aside: np.ndarray, reason: str, heldout_ratio: float = float("nan")) -> AffineFit:
    """``fit`` not accepted, for ``reason``; a rejected fit checks nothing (no ``check_matrix``)."""
    return replace(
        fit,
        set_aside=set_aside,
        heldout_ratio=heldout_ratio,
        accepted=False,
        reason=reason,
        check_matrix=np.zeros((0, 0)),
        check_tolerance=np.zeros(0),
    )


def _robust_start(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Location and covariance of the features that outliers do not sway: scikit-learn's minimum
    covariance determinant estimate (on at most :data:`ROBUST_START_POINTS` of them, evenly spread),
    whose support is the :data:`ROBUST_SUPPORT` of the points that are most tightly clustered; points
    off the constraint, which stray along its directions, are not among them."""
    from sklearn.covariance import MinCovDet

    subset = features[np.linspace(0, len(features) - 1, min(len(features), ROBUST_START_POINTS)).astype(int)]
    with warnings.catch_warnings():  # nearly singular covariances (constant directions) make it warn
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", UserWarning)  # "not full rank": the same reason
        estimate = MinCovDet(support_fraction=ROBUST_SUPPORT, random_state=0).fit(subset)
    return estimate.location_, estimate.covariance_


def _fit_once(
    features: np.ndarray,
    feature_jacobians: np.ndarray,
    inliers: np.ndarray,
    codim: int | None,
    start: tuple[np.ndarray, np.ndarray] | None = None,
    n_constant: int | None = None,
) -> AffineFit:
    """PCA of the inliers' features (or the ``start`` location and covariance), the constant
    directions and the l combinations of them whose Jacobian keeps its rank at every inlier."""
    n_features, ambient_dim = feature_jacobians.shape[1:]
    if start is None:
        offset = features[inliers].mean(axis=0)
        centred = features[inliers] - offset
        covariance = centred.T @ centred / max(len(centred) - 1, 1)
    else:
        offset, covariance = start
    # Spreads in joint-space units: the variance along u over the mean squared rate at which u^T phi
    # changes with q (a generalised eigenproblem), so that the spreads of rotation entries and of
    # positions compare, and a direction constant to second order (a rotation entry at its extremum,
    # whose rate vanishes there too) is as small as the first-order ones.
    metric = np.einsum("nfd,ngd->fg", feature_jacobians[inliers], feature_jacobians[inliers]) / inliers.sum()
    regularised = metric + METRIC_REGULARISATION * np.trace(metric) / n_features * np.eye(n_features)
    variances, directions = scipy.linalg.eigh(covariance, regularised)  # increasing
    spreads = np.sqrt(np.maximum(variances, 0.0))
    empty = np.zeros((0, n_features))
    if n_constant is None:
        n_constant = _constant_count(spreads)
    if n_constant == 0:
        reason = (
            "the demonstrations' features show no clear split between directions they keep constant and "
            f"directions they move in (spreads {_format(spreads)})"
        )
        return AffineFit(empty, offset, 0, ~inliers, spreads, 0, np.zeros(0), np.nan, False, reason)
    constant = np.linalg.qr(directions[:, :n_constant])[0]  # (n, m), orthonormal (the eigenvectors are not)
    check_matrix = constant.T  # every constant direction, first order or not: what off_constraint checks
    jacobians = np.einsum("fm,nfd->nmd", constant, feature_jacobians[inliers])  # (N, m, d)
    rank_values = np.median(np.linalg.svd(jacobians, compute_uv=False), axis=0)  # (min(m, d),)
    rank = _rank(rank_values)
    l = codim if codim is not None else rank
    if codim is not None and codim > rank:
        reason = (
            f"the directions the demonstrations keep constant make {rank} constraints, fewer than "
            f"codim={codim} (median singular values of their Jacobians {_format(rank_values)})"
        )
        return AffineFit(empty, offset, 0, ~inliers, spreads, n_constant, rank_values, np.nan, False, reason)
    if l == 0 or l >= ambient_dim:
        reason = (
            "the data cannot tell the number of constraints: the Jacobians of the constant feature directions "
            f"have median singular values {_format(rank_values)}, with no clear drop"
        )
        return AffineFit(empty, offset, 0, ~inliers, spreads, n_constant, rank_values, np.nan, False, reason)
    # Constants to first order only: a combination whose rate vanishes on the manifold (a rotation entry
    # at its extremum) is constant there to second order, and its weight in h would blow up under the
    # whitening below, with a zero set that strays from the manifold a little way off it.
    gradient_gram = np.einsum("nmd,nkd->mk", jacobians, jacobians) / len(jacobians)
    energies, bases = np.linalg.eigh(gradient_gram)
    first_order = bases[:, energies >= FIRST_ORDER_SHARE * energies[-1]]
    constant = constant @ first_order
    jacobians = np.einsum("mk,nmd->nkd", first_order, jacobians)
    # The images of the Jacobians: the changes of the constants that motions of q can make.
    left, _, _ = np.linalg.svd(jacobians, full_matrices=False)  # (N, m, min(m, d))
    images = left[:, :, :l]
    # Feature axes nearly inside the first-order constant directions, in their coordinates (m, k).
    axes = constant.T[:, np.linalg.norm(constant, axis=1) >= AXIS_SHARE]
    axes = axes / np.linalg.norm(axes, axis=0)
    selection = constant @ _best_conditioned_combinations(images, axes)  # (n, l)
    selected_jacobians = np.einsum("fl,nfd->nld", selection, feature_jacobians[inliers])
    metric = np.einsum("nld,nkd->lk", selected_jacobians, selected_jacobians) / len(selected_jacobians)
    eigenvalues, eigenvectors = np.linalg.eigh(metric)
    whitening = eigenvectors @ np.diag(1.0 / np.sqrt(np.maximum(eigenvalues, np.finfo(float).tiny))) @ eigenvectors.T
    matrix = whitening @ selection.T  # (l, n)
    return AffineFit(matrix, offset, int(l), ~inliers, spreads, n_constant, rank_values, np.nan, True, "", check_matrix)


def _best_conditioned_combinations(images: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """The l orthonormal combinations W (m, l) of the constants that stay in the Jacobians' images
    ``images`` (N, m, l) at every sample: W maximises the mean over samples of log det(W^T P_i W),
    P_i the projector onto image i, which a single sample where W turns away from its image (h's
    Jacobian losing rank there, and its zero set branching off the manifold) drags to -inf.

    The starts: the top eigenvectors of the mean projector (the combinations in the images on
    average), and every l of the feature axes that lie (nearly) in the constant directions, ``axes``
    (m, k) in their coordinates (a constraint in a world frame keeps single pose entries constant).
    The best start is refined by scipy's L-BFGS."""
    n_constants, l = images.shape[1:]
    _, eigenvectors = np.linalg.eigh(np.einsum("nml,nkl->mk", images, images) / len(images))
    starts = [eigenvectors[:, ::-1][:, :l]]
    if l == n_constants:
        return starts[0]
    floor = np.finfo(float).tiny

    def negative_mean_log_det(flat: np.ndarray) -> float:
        combinations = np.linalg.qr(flat.reshape(n_constants, l))[0]
        overlap = np.einsum("nml,mk->nlk", images, combinations)  # U_i^T W, (N, l, l)
        determinants = np.linalg.det(overlap) ** 2  # det(W^T P_i W)
        return -float(np.mean(np.log(np.maximum(determinants, floor))))

    for subset in itertools.islice(itertools.combinations(range(axes.shape[1]), l), MAX_AXIS_STARTS):
        chosen = axes[:, subset]
        if np.linalg.matrix_rank(chosen, tol=1e-6) == l:
            starts.append(np.linalg.qr(chosen)[0])
    start = min(starts, key=lambda candidate: negative_mean_log_det(candidate.ravel()))
    result = scipy.optimize.minimize(negative_mean_log_det, start.ravel(), method="L-BFGS-B")
    best = result.x if result.fun < negative_mean_log_det(start.ravel()) else start.ravel()
    return np.linalg.qr(best.reshape(n_constants, l))[0]


def _constant_count(spreads: np.ndarray, min_gap: float = MIN_SPECTRAL_GAP) -> int:
    """How many of the (increasing) spreads lie below the largest ratio of consecutive spreads, if that
    ratio is at least ``min_gap``; 0 if none is. Spreads below :data:`RESIDUAL_FLOOR` of the largest
    count as that floor: among exact constants, the ratios of rounding errors mean nothing."""
    floor = RESIDUAL_FLOOR * max(spreads[-1], np.finfo(float).tiny)
    floored = np.maximum(spreads, floor)
    ratios = floored[1:] / floored[:-1]
    best = int(np.argmax(ratios))
    return best + 1 if ratios[best] >= min_gap else 0


def _rank(values: np.ndarray) -> int:
    """The number of values before the first drop by :data:`MIN_RANK_GAP` (0 if there is none)."""
    floor = np.finfo(float).eps * max(values[0], np.finfo(float).tiny) if values.size else 0.0
    padded = np.append(values, 0.0)
    drops = np.flatnonzero(padded[:-1] >= MIN_RANK_GAP * np.maximum(padded[1:], floor))
    return int(drops[0] + 1) if drops.size else 0


def _heldout_ratio(
    features: np.ndarray,
    feature_jacobians: np.ndarray,
    groups: np.ndarray,
    inliers: np.ndarray,
    codim: int,
    n_constant: int,
) -> float:
    """RMS residual of held-out demonstrations over that of the fitted ones, over group folds.

    With fewer than two demonstrations, the folds are contiguous blocks of the samples instead.
    """
    labels = groups[inliers]
    n_groups = len(np.unique(labels))
    indices = np.flatnonzero(inliers)
    if n_groups < 2:
        labels = np.arange(len(indices)) * N_FOLDS // max(len(indices), 1)
        n_groups = N_FOLDS
    n_folds = min(N_FOLDS, n_groups)
    fold_of_group = np.arange(n_groups) % n_folds
    unique = np.unique(labels)
    folds = fold_of_group[np.searchsorted(unique, labels)]
    heldout, fitted = [], []
    for fold in range(n_folds):
        test = folds == fold
        train = np.zeros(len(features), dtype=bool)
        train[indices[~test]] = True
        if train.sum() < 2 or not test.any():
            continue
        fit = _fit_once(features, feature_jacobians, train, codim, n_constant=n_constant)
        heldout.append(fit.residuals(features[indices[test]]) ** 2)
        fitted.append(fit.residuals(features[train]) ** 2)
    if not heldout:
        raise InvalidData("Too few samples to check the constraint on held-out demonstrations; provide more.")
    rms_fitted = np.sqrt(np.mean(np.concatenate(fitted)))
    return float(np.sqrt(np.mean(np.concatenate(heldout))) / max(rms_fitted, np.finfo(float).tiny))


def _format(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{value:.2g}" for value in values) + "]"
