"""What the planners ask of a constraint: OMPL's ``ob.Constraint``, and the same h on batches of points.

:class:`BatchedConstraint` is the protocol every stage constraint of a plan meets: the learned
constraint (``lc.LearnedConstraint``), the analytic and robot manifolds of ``problems`` and the
planners' ``StackedConstraint`` implement it. A plain ``ob.Constraint`` with only ``function`` and
``jacobian``, as OMPL's ``demos/constraint/ConstrainedPlanningSphere.py`` writes one, becomes one
through :func:`as_batched_constraint`, which wraps it in a :class:`PointwiseConstraint`.

:class:`DataSupport` is the optional part: what a constraint learned from data tells about where its
zeros can be trusted. :func:`data_support` is the one place that asks whether a constraint has it.
"""

from __future__ import annotations

import warnings
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt
import ompl.base as ob

from .exceptions import InvalidOption
from .newton import project_points


@runtime_checkable
class BatchedConstraint(Protocol):
    """h: R^d -> R^l, h(q) = 0 on the manifold, for OMPL one state at a time and for the planners in batches.

    An implementation is an ``ompl.base.Constraint`` (``super().__init__(d, l)``), so that OMPL's
    constrained state spaces take it; the planners call these members:

    * ``getAmbientDimension() -> d``, ``getCoDimension() -> l``, ``getTolerance()``: OMPL's.
    * ``function(x, out)``: h(x); x shape (d,), out shape (l,), written in place.
    * ``jacobian(x, out)``: dh/dx; x shape (d,), out shape (l, d) (any memory order), written in place.
    * ``project(x) -> bool``: x (d,) moved onto h = 0 in place; whether it converged to ``getTolerance()``.
    * ``isSatisfied(x) -> bool``: whether ||h(x)|| <= ``getTolerance()``.
    * :meth:`value_and_jacobian` and :meth:`project_points`: the batched evaluation and projection below.
    """

    def getAmbientDimension(self) -> int: ...

    def getCoDimension(self) -> int: ...

    def getTolerance(self) -> float: ...

    def function(self, x: np.ndarray, out: np.ndarray) -> None: ...

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None: ...

    def project(self, x: np.ndarray) -> bool: ...

    def isSatisfied(self, x: np.ndarray) -> bool: ...

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """h and dh/dq at every point. X: shape (N, d) -> (h (N, l), J (N, l, d)); a row of X with
        NaN or inf gets NaN rows."""
        ...

    def project_points(
        self,
        X: npt.ArrayLike,
        tol: float = ...,
        max_iter: int = ...,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Batched Gauss-Newton onto h = 0 (:func:`~learned_constraints.newton.batched.project_points` on
        :meth:`value_and_jacobian`), kept inside ``bounds`` (``(lower (d,), upper (d,))``) if given.
        X: shape (N, d) -> (X_projected (N, d), converged (N,) bool)."""
        ...


@runtime_checkable
class DataSupport(Protocol):
    """Where a constraint learned from data can be trusted (``lc.LearnedConstraint`` has these members).

    Far from its training data a learned h is an extrapolation and may have spurious zeros; the
    planners use these to keep their goals and transition points near the data.
    """

    def set_bounds(self, lower: npt.ArrayLike, upper: npt.ArrayLike) -> None:
        """The box of the state space planning on the constraint, each shape (d,): its ``project``
        retries a projection that lands outside it from a start nearer the data."""
        ...

    def near_data(self, X: npt.ArrayLike) -> np.ndarray:
        """Whether each point of X, shape (N, d), lies where the constraint was taught, shape (N,) bool."""
        ...

    def toward_data(self, X: np.ndarray) -> np.ndarray:
        """Starts X, shape (N, d), pulled towards the training data, shape (N, d)."""
        ...

    def distance_to_data(self, x: npt.ArrayLike) -> tuple[float, float] | None:
        """``(distance of x (d,) to the nearest training sample, extrapolation radius)``, or ``None``
        without stored samples."""
        ...


class _NoDataSupport:
    """:class:`DataSupport` of a constraint that holds everywhere (analytic, hand-written): trusted at every point."""

    def set_bounds(self, lower: npt.ArrayLike, upper: npt.ArrayLike) -> None:
        return None

    def near_data(self, X: npt.ArrayLike) -> np.ndarray:
        return np.ones(len(X), dtype=bool)

    def toward_data(self, X: np.ndarray) -> np.ndarray:
        return X

    def distance_to_data(self, x: npt.ArrayLike) -> tuple[float, float] | None:
        return None


_EVERYWHERE = _NoDataSupport()


def data_support(constraint: BatchedConstraint) -> DataSupport:
    """The constraint's own :class:`DataSupport` if its class has one, else one that trusts every point
    (``near_data`` all ``True``, ``toward_data`` the identity, ``distance_to_data`` ``None``,
    ``set_bounds`` nothing)."""
    # Both protocols have methods only, so their classes tell; issubclass is cached per class,
    # where isinstance would look up every member of the protocol on each call.
    return constraint if issubclass(type(constraint), DataSupport) else _EVERYWHERE


def check_constraint(constraint: object, label: str, free: bool = False) -> None:
    """Raise unless ``constraint`` is an initialised ``ompl.base.Constraint`` that defines ``function``.

    Args:
        constraint: The object to check.
        label: What it is, for the message, e.g. ``"The constraint of stage 'sphere'"``.
        free: Whether ``None`` (free motion) would have been accepted there, for the message.

    Raises:
        InvalidOption: It is not an ``ob.Constraint``, was never initialised
            (``super().__init__(d, l)`` missing), or does not define ``function``.
    """
    if not isinstance(constraint, ob.Constraint):
        hint = (
            " It looks like a fitted model: wrap it with lc.LearnedConstraint(model)."
            if hasattr(constraint, "value_and_jacobian")
            else ""
        )
        raise InvalidOption(
            f"{label} is {constraint!r}, not an ompl.base.Constraint{' (or None: free)' if free else ''}.{hint} "
            "A constraint of your own subclasses ob.Constraint: super().__init__(d, l), function(x, out) writing "
            "h(x) (l,) and jacobian(x, out) writing dh/dx (l, d) in place, as OMPL's "
            "demos/constraint/ConstrainedPlanningSphere.py does."
        )
    with warnings.catch_warnings():  # nanobind warns before it raises
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            constraint.getAmbientDimension()
        except TypeError:
            raise InvalidOption(
                f"{label} ({type(constraint).__name__}) was never initialised as an ob.Constraint: call "
                "super().__init__(d, l) first in its __init__."
            ) from None
    if not callable(getattr(constraint, "function", None)):  # OMPL's pure virtual: not bound on ob.Constraint
        raise InvalidOption(
            f"{label} ({type(constraint).__name__}) defines no function(x, out): write h(x), shape (l,), "
            "into out in place (and dh/dx, shape (l, d), in jacobian(x, out))."
        )


def as_batched_constraint(
    constraint: ob.Constraint, label: str = "The constraint", free: bool = False
) -> BatchedConstraint:
    """``constraint`` itself if its class is a :class:`BatchedConstraint`, else in a :class:`PointwiseConstraint`.

    Args:
        constraint: Any ``ompl.base.Constraint``.
        label, free: For the error message (see :func:`check_constraint`).

    Raises:
        InvalidOption: See :func:`check_constraint`.
    """
    check_constraint(constraint, label, free)
    if issubclass(type(constraint), BatchedConstraint):
        return constraint
    return PointwiseConstraint(constraint)


class PointwiseConstraint(ob.Constraint):
    """A plain ``ob.Constraint`` (``function`` and ``jacobian``) as a :class:`BatchedConstraint`.

    OMPL's callbacks go to the wrapped constraint (``function``, ``jacobian``, and ``project``: its own
    if it defines one, else OMPL's Newton on its ``function`` and ``jacobian``); the batched methods
    loop over the points. Ambient dimension, co-dimension, tolerance and iteration limit are the
    wrapped constraint's at the time of wrapping.

    Args:
        constraint: An initialised ``ob.Constraint`` that defines ``function`` (see :func:`check_constraint`).
    """

    def __init__(self, constraint: ob.Constraint) -> None:
        check_constraint(constraint, "The wrapped constraint")
        self.constraint = constraint
        self.ambient_dim = int(constraint.getAmbientDimension())
        self.codim = int(constraint.getCoDimension())
        super().__init__(self.ambient_dim, self.codim, float(constraint.getTolerance()))
        self.setMaxIterations(int(constraint.getMaxIterations()))

    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        """h(x). x: shape (d,); out: written in place, shape (l,)."""
        self.constraint.function(x, out)

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        """dh/dx. x: shape (d,); out: written in place, shape (l, d)."""
        self.constraint.jacobian(x, out)

    def project(self, x) -> bool:
        """The wrapped constraint's ``project(x)``: x (d,) onto h = 0 in place; whether it converged."""
        if not isinstance(x, np.ndarray):  # an OMPL state: OMPL maps it to an array and calls back
            return bool(ob.Constraint.project(self, x))
        return bool(self.constraint.project(x))

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """h and dh/dq by ``function`` and ``jacobian`` at each point, each given a read-only row as
        OMPL gives its states. X: shape (N, d) -> (h (N, l), J (N, l, d)); NaN rows for rows of X
        with NaN or inf, and NaN wherever the wrapped constraint leaves an entry unwritten.

        Raises:
            InvalidOption: X is not of shape (N, d).
        """
        X = np.array(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.ambient_dim:
            raise InvalidOption(
                f"Expected points of shape (N, {self.ambient_dim}) for this constraint (d={self.ambient_dim}), "
                f"got {X.shape}."
            )
        X.flags.writeable = False
        values = np.full((len(X), self.codim), np.nan)
        jacobians = np.full((len(X), self.codim, self.ambient_dim), np.nan)
        for row in np.flatnonzero(np.isfinite(X).all(axis=1)):
            self.constraint.function(X[row], values[row])
            self.constraint.jacobian(X[row], jacobians[row])
        return values, jacobians

    def project_points(
        self,
        X: npt.ArrayLike,
        tol: float = 1e-8,
        max_iter: int = 100,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Batched Gauss-Newton on :meth:`value_and_jacobian` (see
        :func:`~learned_constraints.newton.batched.project_points`), inside ``bounds``
        (``(lower (d,), upper (d,))``) if given. X: (N, d) -> (X_projected (N, d), converged (N,))."""
        return project_points(self.value_and_jacobian, X, tol=tol, max_iter=max_iter, bounds=bounds)

    def __repr__(self) -> str:
        return f"PointwiseConstraint({type(self.constraint).__name__}, d={self.ambient_dim}, l={self.codim})"
