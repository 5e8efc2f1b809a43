"""LearnedConstraint: a fitted model as an ``ompl.base.Constraint``, fast enough to plan with.

Any OMPL user can hand it to ``ProjectedStateSpace``, ``AtlasStateSpace`` or
``TangentBundleStateSpace`` exactly like a hand-written constraint; from a saved model to a
solved path::

    constraint = lc.LearnedConstraint(lc.load("sphere.npz"))       # an ob.Constraint (d=3, l=1)
    start, goal = np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0])
    assert constraint.project(start) and constraint.project(goal)  # onto the learned manifold
    ambient = ob.RealVectorStateSpace(3); ambient.setBounds(-2.0, 2.0)
    space = ob.ProjectedStateSpace(ambient, constraint)  # or lc.constrained_state_space(...)
    si = ob.ConstrainedSpaceInformation(space)
    setup = og.SimpleSetup(si)
    setup.setStateValidityChecker(lambda state: bool(abs(state[2]) > 0.1 or state[0] > 0.9))
    s, g = si.allocState(), si.allocState(); s.copy(start.tolist()); g.copy(goal.tolist())
    setup.setStartAndGoalStates(s, g, 1e-3)
    solved = setup.solve(5.0)                    # setup.getSolutionPath() lies on h = 0

What each space needs (OMPL 2's Python bindings, ``ompl==2.0.1``):

* ``"projected"``: ``ob.ProjectedStateSpace`` + ``ob.ConstrainedSpaceInformation``. OMPL calls
  this class's ``project(x)``, which runs the whole Newton loop in one callback.
* ``"atlas"``: ``ob.AtlasStateSpace`` + ``ob.ConstrainedSpaceInformation``. Call
  ``space.anchorChart(state)`` on the start and the goal (``anchors=`` does it), and give the
  planner ``planner.setRange(space.getRho_s())``. OMPL calls ``function``/``jacobian`` only.
* ``"tangent_bundle"``: ``ob.TangentBundleStateSpace`` + ``ob.TangentBundleSpaceInformation``
  (with ``ConstrainedSpaceInformation`` its paths leave the manifold), anchored charts and
  ``setRange(space.getRho_s())`` as for Atlas.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import ompl.base as ob

from ..batched_constraint import data_support
from ..exceptions import DimensionMismatch, InvalidData, InvalidOption, unknown_name_error
from ..newton import project_points
from . import compiled_mlp
from .compiled_mlp import NONFINITE_INPUT, NONFINITE_OUTPUT, NOT_CONVERGED, OK, WRONG_SHAPE
from .fitted_model import EvaluatorModel, FittedModel, TanhMLPModel, TrainingDataModel, mlp_features

EVALUATIONS = ("compiled", "autograd")
"""How ``function``/``jacobian``/``project`` evaluate the model."""

SPACE_KINDS = ("projected", "atlas", "tangent_bundle")
"""The constrained state spaces :func:`constrained_state_space` builds."""


class _AutogradKernels:
    """The callbacks of :class:`ConstraintKernels <learned_constraints.constraint.compiled_mlp.ConstraintKernels>`
    with the model's torch path (``model.value_and_jacobian``) and the same status codes; the
    model's packed arrays (``floats``, ``ints``) are not read: the model itself is."""

    def __init__(self, model, ambient_dim: int, codim: int) -> None:
        self.model = model
        self.ambient_dim = ambient_dim
        self.codim = codim

    def _load(self, x, cache_x, cache_h, cache_J) -> int:
        x = np.array(x, dtype=np.float64)  # a writable copy: OMPL's x is a read-only view
        if x.shape != (self.ambient_dim,):
            return WRONG_SHAPE
        if np.array_equal(x, cache_x):
            return OK
        if not np.isfinite(x).all():
            cache_x[0] = np.nan
            return NONFINITE_INPUT
        values, jacobians = self.model.value_and_jacobian(x[None, :])
        if not np.isfinite(values).all():
            cache_x[0] = np.nan
            return NONFINITE_OUTPUT
        cache_x[:] = x
        cache_h[:] = values[0]
        cache_J[:, :] = jacobians[0]
        return OK

    @staticmethod
    def within_bounds(x, lower, upper) -> int:
        return int((lower <= x).all() and (x <= upper).all())

    def function(self, x, out, cache_x, cache_h, cache_J, floats, ints) -> int:
        if out.shape != (self.codim,):
            return WRONG_SHAPE
        status = self._load(x, cache_x, cache_h, cache_J)
        if status == OK:
            out[:] = cache_h
        return status

    def jacobian(self, x, out, cache_x, cache_h, cache_J, floats, ints) -> int:
        if out.shape != (self.codim, self.ambient_dim):
            return WRONG_SHAPE
        status = self._load(x, cache_x, cache_h, cache_J)
        if status == OK:
            out[:, :] = cache_J
        return status

    def evaluate_many(self, X, H, J, floats, ints) -> int:
        """h and J at every row, NaN rows for NaN or inf ones, as the compiled ``evaluate_many`` kernel."""
        finite = np.isfinite(X).all(axis=1)
        H[~finite], J[~finite] = np.nan, np.nan
        if finite.any():
            H[finite], J[finite] = self.model.value_and_jacobian(X[finite])
        bad = np.flatnonzero(finite & ~np.isfinite(H).all(axis=1))
        return int(bad[0]) if bad.size else -1

    def project(self, x, tolerance, max_iterations, cache_x, cache_h, cache_J, floats, ints) -> int:
        """The Newton projection as the compiled ``project`` kernel, by the batched routine
        (:func:`~learned_constraints.newton.batched.project_points`) on this one point."""
        status = self._load(x, cache_x, cache_h, cache_J)
        if status != OK:
            return status
        at_start = [(cache_h[None].copy(), cache_J[None].copy())]

        def value_and_jacobian(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return at_start.pop() if at_start else self.model.value_and_jacobian(X)  # the start: loaded

        landed, converged = project_points(value_and_jacobian, cache_x[None], tol=tolerance, max_iter=max_iterations)
        x[:] = landed[0]
        cache_x[0] = np.nan  # the cache holds the start: empty it
        return OK if converged[0] else NOT_CONVERGED


def _model_dimensions(model) -> tuple[int, int]:
    """d and l of a :class:`~learned_constraints.constraint.fitted_model.FittedModel`."""
    try:
        dimensions = int(model.ambient_dim), int(model.codim)
    except AttributeError:
        dimensions = None
    if dimensions is None or not isinstance(model, FittedModel):
        raise InvalidOption(
            f"LearnedConstraint needs a fitted model with ambient_dim, codim and value_and_jacobian(X) (e.g. "
            f"lc.ECoMaNN(...).fit(X) or lc.load(path)); got {type(model).__name__}."
        )
    return dimensions


class LearnedConstraint(ob.Constraint):
    """A learned h(q) = 0 as an OMPL constraint (ambient dimension d, co-dimension l).

    ``function(x, out)`` writes h(x), shape (l,), and ``jacobian(x, out)`` writes dh/dx, shape
    (l, d); both evaluate value and Jacobian together and cache them for the last x (OMPL's
    Newton asks for J at the x of the preceding ``function`` call). ``project(x)`` (with
    ``project_override=True``) runs OMPL's Newton iteration ``x <- x - J^+ h`` in one callback:
    at most ``getMaxIterations()`` steps while ||h||^2 > ``getTolerance()``^2, x modified in
    place, ``True`` iff converged; a step that does not reduce ||h|| is halved (up to
    :data:`~learned_constraints.newton.rule.MAX_HALVINGS` times) and Newton stops when no halving
    helps, so far from the data, where a learned h flattens out, it converges or gives up early
    instead of diverging (the project's one Newton rule, :mod:`learned_constraints.newton.rule`). Every
    boolean returned is a Python ``bool``.

    Evaluation paths:

    * ``"compiled"`` (default): numba kernels. A
      :class:`~learned_constraints.constraint.fitted_model.TanhMLPModel` (ECoMaNN) runs the kernels
      of every tanh MLP (of its kinematic features, if any) on its packed layers; an
      :class:`~learned_constraints.constraint.fitted_model.EvaluatorModel` (VAE) runs its own
      evaluator; any other model falls back to ``"autograd"`` with a warning. The kernels of a kind
      are compiled ahead of time on a machine's first use of it (seconds) and imported as an
      extension module after, without starting numba; a new model compiles nothing
      (:mod:`~learned_constraints.constraint.compiled_mlp`).
    * ``"autograd"``: the model's torch ``value_and_jacobian`` (far slower per call;
      ``python -m benchmarks.constraint_speed`` measures both paths).

    It is a :class:`~learned_constraints.batched_constraint.BatchedConstraint` (``value_and_jacobian``,
    ``project_points``) with :class:`~learned_constraints.batched_constraint.DataSupport`
    (``set_bounds``, ``near_data``, ``toward_data``, ``distance_to_data``), from the model's
    :class:`~learned_constraints.constraint.fitted_model.TrainingDataModel` if it is one.

    Args:
        model: A :class:`~learned_constraints.constraint.fitted_model.FittedModel` (``ambient_dim``,
            ``codim`` and ``value_and_jacobian(X)``): the estimator (``lc.ECoMaNN``, ``lc.VAE``,
            ``lc.load(path)``), or the same model read for planning without torch
            (``lc.load_for_planning(path)``), which gives the same kernels.
        evaluation: ``"compiled"`` or ``"autograd"``.
        tolerance: OMPL's projection tolerance on ||h|| [units of h].
        max_iterations: OMPL's Newton iteration limit.
        project_override: Run Newton in one callback (``True``), or leave ``project`` to OMPL's
            C++ Newton calling ``function``/``jacobian`` once per step (``False``).

    Raises:
        InvalidOption: Unknown ``evaluation``, a tolerance that is not > 0, max_iterations < 1,
            a model without dimensions.
        NotFitted: The model is not fitted.
        InvalidData, DimensionMismatch: Broken layers from ``mlp_layers()``.

    Callbacks raise :class:`.InvalidData` for a state with NaN or inf (and for a model returning
    NaN), and :class:`.DimensionMismatch` for a state of the wrong size; inside ``solve`` the
    exception propagates out of it.
    """

    def __init__(
        self,
        model,
        evaluation: str = "compiled",
        tolerance: float = ob.CONSTRAINT_PROJECTION_TOLERANCE,
        max_iterations: int = ob.CONSTRAINT_PROJECTION_MAX_ITERATIONS,
        project_override: bool = True,
    ) -> None:
        if evaluation not in EVALUATIONS:
            raise unknown_name_error("evaluation", evaluation, EVALUATIONS)
        if not (np.isfinite(tolerance) and tolerance > 0):
            raise InvalidOption(f"tolerance must be a finite number > 0, got {tolerance}.")
        if int(max_iterations) != max_iterations or max_iterations < 1:
            raise InvalidOption(f"max_iterations must be an integer >= 1, got {max_iterations}.")
        ambient_dim, codim = _model_dimensions(model)
        super().__init__(ambient_dim, codim, float(tolerance))
        self.setMaxIterations(int(max_iterations))
        self.model = model
        self.ambient_dim = ambient_dim
        self.codim = codim
        self.project_override = bool(project_override)
        self.evaluation = evaluation
        compiled = self._compiled_kernels(model, ambient_dim, codim) if evaluation == "compiled" else None
        if compiled is None:
            self.evaluation = "autograd"
            self._kernels = _AutogradKernels(model, ambient_dim, codim)
            self._floats, self._ints = np.zeros(0), np.zeros(0, dtype=np.int64)
        else:
            evaluator, self._kernels = compiled
            self._floats, self._ints = evaluator.floats, evaluator.ints
        self._cache_x = np.full(ambient_dim, np.nan)
        self._cache_h = np.zeros(codim)
        self._cache_J = np.zeros((codim, ambient_dim))
        self._lower = np.full(ambient_dim, -np.inf)
        self._upper = np.full(ambient_dim, np.inf)
        self._data_model = model if isinstance(model, TrainingDataModel) else None
        self._retry_starts = None if self._data_model is None else self._data_model.retry_starts
        self._retry_start = None if self._data_model is None else self._data_model.retry_start

    def set_bounds(self, lower: npt.ArrayLike, upper: npt.ArrayLike) -> None:
        """The box of the state space that plans on this constraint, each shape (d,).

        ``project`` then retries a projection that did not converge, or that converged outside the
        box, from the start the model suggests (its ``retry_starts``: ECoMaNN pulls it towards its
        nearest training sample), and keeps the retry if it converged inside. OMPL's sampler
        projects uniform points of the box, most of which a learned h, taught near its data,
        takes outside it or nowhere; the retries make them samples of the manifold.
        :func:`constrained_state_space` and the planners call it.
        """
        lower, upper = (np.asarray(side, dtype=np.float64) for side in (lower, upper))
        if lower.shape != (self.ambient_dim,) or upper.shape != (self.ambient_dim,):
            raise DimensionMismatch(
                f"Bounds of shapes {lower.shape} and {upper.shape} do not fit this constraint's d={self.ambient_dim}."
            )
        self._lower, self._upper = lower.copy(), upper.copy()

    @staticmethod
    def _compiled_kernels(model, ambient_dim: int, codim: int):
        """``(packed model, kernels)`` of the model, or ``None`` where it offers nothing to compile."""
        if isinstance(model, TanhMLPModel):
            evaluator, kernels = compiled_mlp.mlp_kernels(model.mlp_layers(), mlp_features(model))
            source = f"{type(model).__name__}.mlp_layers()"
        elif isinstance(model, EvaluatorModel):
            evaluator = model.compiled_evaluator()
            kernels = compiled_mlp.evaluator_kernels(evaluator)
            source = f"{type(model).__name__}.compiled_evaluator()"
        else:
            evaluator = None
        if evaluator is not None:
            if (evaluator.ambient_dim, evaluator.codim) != (ambient_dim, codim):
                raise DimensionMismatch(
                    f"{source} maps d={evaluator.ambient_dim} to l={evaluator.codim}, but the model reports "
                    f"d={ambient_dim}, l={codim}. The model is inconsistent; retrain it."
                )
            return evaluator, kernels
        warnings.warn(
            f"{type(model).__name__} has neither mlp_layers() nor compiled_evaluator(); LearnedConstraint "
            "falls back to evaluation='autograd' (torch per call, much slower than the compiled kernels).",
            RuntimeWarning,
            stacklevel=3,
        )
        return None

    # -- OMPL callbacks --------------------------------------------------------------------
    def function(self, x: np.ndarray, out: np.ndarray) -> None:
        """h(x). x: state, shape (d,); out: written in place, shape (l,)."""
        status = self._kernels.function(x, out, self._cache_x, self._cache_h, self._cache_J, self._floats, self._ints)
        if status:
            self._raise(status, x, out)

    def jacobian(self, x: np.ndarray, out: np.ndarray) -> None:
        """dh/dx. x: state, shape (d,); out: written in place, shape (l, d) (any memory order)."""
        status = self._kernels.jacobian(x, out, self._cache_x, self._cache_h, self._cache_J, self._floats, self._ints)
        if status:
            self._raise(status, x, out)

    @property
    def project(self):
        """``project(x) -> bool``: Newton onto h = 0 in place (x: shape (d,), float64, writable).

        With ``project_override=False`` this is OMPL's own ``Constraint.project``.
        """
        if self.project_override:
            return self._project
        return ob.Constraint.project.__get__(self)

    def _project(self, x) -> bool:
        if not isinstance(x, np.ndarray):  # an OMPL state: OMPL maps it to an array and calls back
            return bool(ob.Constraint.project(self, x))
        start = x.copy() if self._retry_start is not None else None
        status = self._project_once(x)
        if start is None or (status == OK and self._inside(x)):
            return status == OK
        first = x.copy()
        x[:] = self._retry_start(start)
        if self._project_once(x) == OK and self._inside(x):
            return True
        x[:] = first
        return status == OK

    def _project_once(self, x: np.ndarray) -> int:
        status = self._kernels.project(
            x,
            self.getTolerance(),
            self.getMaxIterations(),
            self._cache_x,
            self._cache_h,
            self._cache_J,
            self._floats,
            self._ints,
        )
        if status > NOT_CONVERGED:
            self._raise(status, x, None)
        return status

    def _inside(self, x: np.ndarray) -> bool:
        return bool(self._kernels.within_bounds(x, self._lower, self._upper))

    def _raise(self, status: int, x, out) -> None:
        values = np.asarray(x, dtype=np.float64).ravel().tolist()
        if status == NONFINITE_INPUT:
            raise InvalidData(
                f"LearnedConstraint got a state with NaN or inf: {values}. Check the start and goal states, "
                "the sampler and the validity checker for invalid configurations."
            )
        if status == NONFINITE_OUTPUT:
            raise InvalidData(
                f"The model returned NaN or inf at the finite state {values}; the model is broken "
                "(NaN weights?). Retrain it."
            )
        if status == WRONG_SHAPE:
            expected = "" if out is None else f" and an output buffer of shape {self._out_shape(out)}"
            got = "" if out is None else f" and an output of shape {np.shape(out)}"
            raise DimensionMismatch(
                f"Model was trained with d={self.ambient_dim} (l={self.codim}), but got a state of shape "
                f"{np.shape(x)}{got}; expected ({self.ambient_dim},){expected}. Use a state space of "
                "dimension d (lc.constrained_state_space checks it)."
            )
        raise InvalidData(f"Constraint evaluation failed with status {status} at {values}.")

    def _out_shape(self, out) -> tuple[int, ...]:
        return (self.codim,) if np.ndim(out) == 1 else (self.codim, self.ambient_dim)

    # -- batched evaluation (the same kernels, point by point) ----------------------------------
    def h(self, X: npt.ArrayLike) -> np.ndarray:
        """The learned constraint. X: shape (N, d) -> shape (N, l)."""
        return self.value_and_jacobian(X)[0]

    def jacobians(self, X: npt.ArrayLike) -> np.ndarray:
        """dh/dq. X: shape (N, d) -> shape (N, l, d)."""
        return self.value_and_jacobian(X)[1]

    def value_and_jacobian(self, X: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """X: shape (N, d) -> (h (N, l), J (N, l, d)), by the callbacks' own kernels.

        The planner's batched uses (goal regions, transition points) get the compiled network,
        not the model's torch autograd, which costs l backward passes per batch. A row of X with
        NaN or inf (a batched Gauss-Newton step that diverged) gets NaN rows, as numpy would give.

        Raises:
            DimensionMismatch: X is not of shape (N, d).
        """
        X = np.ascontiguousarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.ambient_dim:
            raise DimensionMismatch(
                f"Expected points of shape (N, {self.ambient_dim}) for this constraint (d={self.ambient_dim}), "
                f"got {X.shape}."
            )
        values = np.empty((len(X), self.codim))
        jacobians = np.empty((len(X), self.codim, self.ambient_dim))
        row = self._kernels.evaluate_many(X, values, jacobians, self._floats, self._ints)
        if row >= 0:
            self._raise(NONFINITE_OUTPUT, X[row], None)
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
        (``(lower (d,), upper (d,))``) if given; no retries towards the data (``model.project`` has them).
        X: (N, d) -> (X_projected (N, d), converged (N,))."""
        return project_points(self.value_and_jacobian, X, tol=tol, max_iter=max_iter, bounds=bounds)

    def near_data(self, X: npt.ArrayLike) -> np.ndarray:
        """Whether each point of X (N, d) lies where the model was taught (the model's ``near_data``;
        all ``True`` for a model that is no ``TrainingDataModel``), shape (N,) bool. A planner should
        not pick goals elsewhere: a learned h far from its data may have spurious zeros."""
        X = np.asarray(X, dtype=np.float64)
        if self._data_model is None:
            return np.ones(len(X), dtype=bool)
        return np.asarray(self._data_model.near_data(X), dtype=bool)

    def toward_data(self, X: np.ndarray) -> np.ndarray:
        """Starts X (N, d) pulled towards the model's training data (its ``retry_starts``; X itself for
        a model without), for projections meant to land where the model was taught, shape (N, d)."""
        return X if self._retry_starts is None else self._retry_starts(np.asarray(X, dtype=np.float64))

    def distance_to_data(self, x: npt.ArrayLike) -> tuple[float, float] | None:
        """How far x (d,) lies from the model's training samples, in joint space: ``(distance to the
        nearest sample, extrapolation radius)``, the radius being the widest gap inside the data
        (:attr:`~learned_constraints.data_coverage.DataCoverage.extrapolation_radius`); beyond it h
        is an extrapolation. ``None`` for a model without stored samples (its ``coverage`` is
        ``None``, or it is no ``TrainingDataModel``)."""
        coverage = None if self._data_model is None else self._data_model.coverage
        if coverage is None:
            return None
        point = np.asarray(x, dtype=np.float64).reshape(1, self.ambient_dim)
        return float(coverage.distance(point)[0]), coverage.extrapolation_radius

    @property
    def model_file(self) -> str | None:
        """The file the model was read from (``lc.load_for_planning``), or ``None``."""
        path = getattr(self.model, "path", None)
        return None if path is None else str(path)

    def check_ambient_dim(self, ambient_dim: int) -> None:
        """Raise :class:`.DimensionMismatch` unless a state space of dimension ``ambient_dim`` fits."""
        if int(ambient_dim) != self.ambient_dim:
            raise DimensionMismatch(
                f"Model was trained with d={self.ambient_dim} but the state space has d={int(ambient_dim)}. "
                f"Use bounds of dimension {self.ambient_dim}, or load the model trained for this problem."
            )

    def __repr__(self) -> str:
        return (
            f"LearnedConstraint({type(self.model).__name__}, d={self.ambient_dim}, l={self.codim}, "
            f"evaluation={self.evaluation!r}, project_override={self.project_override})"
        )


def constrained_state_space(
    bounds_lower: npt.ArrayLike,
    bounds_upper: npt.ArrayLike,
    constraint: ob.Constraint,
    kind: str = "projected",
    anchors: Sequence[npt.ArrayLike] = (),
) -> tuple[ob.ConstrainedStateSpace, ob.SpaceInformation]:
    """A constrained state space of ``constraint`` in a box, with the space information it needs.

    Args:
        bounds_lower: Lower bounds of the ambient box, shape (d,).
        bounds_upper: Upper bounds, shape (d,).
        constraint: Any ``ob.Constraint`` of ambient dimension d (e.g. a :class:`LearnedConstraint`).
        kind: ``"projected"`` (ProjectedStateSpace + ConstrainedSpaceInformation), ``"atlas"``
            (AtlasStateSpace + ConstrainedSpaceInformation) or ``"tangent_bundle"``
            (TangentBundleStateSpace + TangentBundleSpaceInformation).
        anchors: Configurations on the manifold, each shape (d,), to anchor Atlas/TangentBundle
            charts at (pass the start and the goal; ignored for ``"projected"``). Atlas and TB
            planners also want ``planner.setRange(space.getRho_s())``.

    Returns:
        ``(space, space_information)``.

    Raises:
        DimensionMismatch: The bounds' d differs from the constraint's (or an anchor's size does).
        InvalidData: Bounds not finite or lower >= upper; an anchor with NaN, or off the manifold
            (||h|| > the constraint's tolerance).
        UnknownName: Unknown ``kind``.
    """
    if kind not in SPACE_KINDS:
        raise unknown_name_error("constrained state space kind", kind, SPACE_KINDS)
    lower = np.atleast_1d(np.asarray(bounds_lower, dtype=np.float64))
    upper = np.atleast_1d(np.asarray(bounds_upper, dtype=np.float64))
    if lower.ndim != 1 or lower.shape != upper.shape:
        raise InvalidData(f"bounds must be two vectors of shape (d,); got {lower.shape} and {upper.shape}.")
    if not (np.isfinite(lower).all() and np.isfinite(upper).all() and (lower < upper).all()):
        raise InvalidData("bounds must be finite with every lower bound below its upper bound.")
    ambient_dim = lower.size
    if isinstance(constraint, LearnedConstraint):
        constraint.check_ambient_dim(ambient_dim)
    elif int(constraint.getAmbientDimension()) != ambient_dim:
        raise DimensionMismatch(
            f"The constraint has d={constraint.getAmbientDimension()} but the state space has d={ambient_dim}. "
            "Use bounds of the constraint's dimension."
        )
    ambient = ob.RealVectorStateSpace(ambient_dim)
    bounds = ob.RealVectorBounds(ambient_dim)
    for i in range(ambient_dim):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    ambient.setBounds(bounds)
    data_support(constraint).set_bounds(lower, upper)
    if kind == "projected":
        space = ob.ProjectedStateSpace(ambient, constraint)
        return space, ob.ConstrainedSpaceInformation(space)
    if kind == "atlas":
        space = ob.AtlasStateSpace(ambient, constraint)
        space_information = ob.ConstrainedSpaceInformation(space)
    else:
        space = ob.TangentBundleStateSpace(ambient, constraint)
        space_information = ob.TangentBundleSpaceInformation(space)
    values = np.empty(int(constraint.getCoDimension()))
    for index, anchor in enumerate(anchors):
        point = np.asarray(anchor, dtype=np.float64)
        if point.shape != (ambient_dim,):
            raise DimensionMismatch(f"anchors[{index}] has shape {point.shape}; expected ({ambient_dim},).")
        if not np.isfinite(point).all():
            raise InvalidData(f"anchors[{index}] contains NaN or inf: {point.tolist()}.")
        constraint.function(point, values)
        violation = float(np.linalg.norm(values))
        if violation > constraint.getTolerance():
            raise InvalidData(
                f"anchors[{index}] = {point.tolist()} is off the manifold (||h|| = {violation:.3g} > tolerance "
                f"{constraint.getTolerance():.3g}). Project it first, e.g. constraint.project(x)."
            )
        state = space_information.allocState()
        state.copy(point.tolist())
        space.anchorChart(state)
    return space, space_information
