"""Swapping a problem's analytic manifold for a learned model: the constraints SMP plans on."""

from __future__ import annotations

import os

import ompl.base as ob

from learned_constraints.exceptions import DimensionMismatch, InvalidOption
from problems.problem import Problem


def constraints_with_model(problem: Problem, model) -> list[ob.Constraint]:
    """The problem's stage constraints, with the learnable stage replaced by ``model``.

    Args:
        problem: The task.
        model: A fitted learned model (``lc.ECoMaNN``, ``lc.VAE``, ...) or a path to one, read with
            :func:`~learned_constraints.constraint.planning_model.load_for_planning` (no torch).

    Raises:
        DimensionMismatch: The model's d or l differs from the learnable stage's manifold.
        InvalidOption: The problem has no learnable stage (a task file names each stage's constraint).
    """
    from learned_constraints.constraint.learned_constraint import LearnedConstraint
    from learned_constraints.constraint.planning_model import load_for_planning

    if problem.learnable is None:
        raise InvalidOption(
            f"Problem '{problem.name}' has no stage a model can replace: its stages name their own constraints."
        )
    if isinstance(model, (str, os.PathLike)):
        model = load_for_planning(model)
    target = problem.manifolds[problem.learnable]
    if model.ambient_dim != problem.ambient_dim:
        raise DimensionMismatch(
            f"The model was trained with d={model.ambient_dim}, but problem '{problem.name}' has "
            f"d={problem.ambient_dim}. Train on the '{problem.dataset}' dataset for this problem."
        )
    if model.codim != target.codim:
        raise DimensionMismatch(
            f"The model has l={model.codim} constraints, but stage '{problem.names_of_stages()[problem.learnable]}' "
            f"of '{problem.name}' has l={target.codim}. Train with --codim {target.codim}."
        )
    constraints: list[ob.Constraint | None] = list(problem.stage_constraints())
    constraints[problem.learnable] = LearnedConstraint(model)
    return constraints
