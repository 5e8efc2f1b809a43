"""A fitted model as an ``ompl.base.Constraint``, and what planning reads of it without torch.

:mod:`.learned_constraint` is the OMPL constraint, and :mod:`.fitted_model` the protocols of what it
reads of a model; its numba kernels are in :mod:`.compiled_mlp` (tanh networks, on q or on site-pose
features) and :mod:`.compiled_vae`, compiled ahead of time by :mod:`.ahead_of_time`;
:mod:`.planning_model` reads a saved model for planning without torch; :mod:`.affine` is the affine h
that ECoMaNN fits first.
"""

from .learned_constraint import LearnedConstraint, constrained_state_space
from .planning_model import load_for_planning

__all__ = ["LearnedConstraint", "constrained_state_space", "load_for_planning"]
