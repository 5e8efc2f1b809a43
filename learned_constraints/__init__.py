"""learned-constraints: learn equality constraints h(q) = 0 from demonstrations, plan on them with OMPL.

Typical use::

    import learned_constraints as lc
    model = lc.ECoMaNN(seed=0).fit(X)          # X: on-manifold points, shape (N, d)
    constraint = lc.LearnedConstraint(model)   # an ompl.base.Constraint
"""

from .checkpoints import load
from .constraint import LearnedConstraint, constrained_state_space
from .ecomann import ECoMaNN
from .exceptions import (
    CheckpointError,
    DimensionMismatch,
    InvalidData,
    InvalidOption,
    LearnedConstraintsError,
    NotFitted,
    UnknownName,
)
from .learned_manifold import LearnedManifold
from .vae import VAE

__all__ = [
    "CheckpointError",
    "DimensionMismatch",
    "ECoMaNN",
    "InvalidData",
    "InvalidOption",
    "LearnedConstraint",
    "LearnedConstraintsError",
    "LearnedManifold",
    "NotFitted",
    "UnknownName",
    "VAE",
    "constrained_state_space",
    "load",
]
