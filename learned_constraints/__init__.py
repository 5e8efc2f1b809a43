"""learned-constraints: learn equality constraints h(q) = 0 from demonstrations, plan on them with OMPL.

Typical use::

    import learned_constraints as lc
    model = lc.ECoMaNN(seed=0).fit(X)          # X: on-manifold points, shape (N, d)
    constraint = lc.LearnedConstraint(model)   # an ompl.base.Constraint

    planning_model = lc.load_for_planning("model.npz")  # the same constraint, read without torch

The models import torch, which takes seconds, and the compiled constraints numba; they are imported
on first use (PEP 562), so that the analytic planners, the command line's ``--help`` and the
exceptions below start without them. ``lc.load`` rebuilds the estimator (torch and scikit-learn);
``lc.load_for_planning`` reads the same file with numpy and numba only, for planning.
"""

from importlib import import_module
from typing import TYPE_CHECKING

from .exceptions import (
    CheckpointError,
    DimensionMismatch,
    InvalidData,
    InvalidOption,
    LearnedConstraintsError,
    NotFitted,
    UnknownName,
)

_LAZY_NAMES = {
    "ECoMaNN": "ecomann",
    "LearnedConstraint": "constraint",
    "LearnedManifold": "learned_manifold",
    "VAE": "vae",
    "constrained_state_space": "constraint",
    "load": "checkpoints",
    "load_for_planning": "constraint",
}
"""Public names imported on first use (they need torch, or numba), and the module or sub-package of
this package that exports each."""

if TYPE_CHECKING:
    from .checkpoints import load
    from .constraint import LearnedConstraint, constrained_state_space, load_for_planning
    from .ecomann import ECoMaNN
    from .learned_manifold import LearnedManifold
    from .vae import VAE


def __getattr__(name: str):
    if name in _LAZY_NAMES:
        value = getattr(import_module(f".{_LAZY_NAMES[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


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
    "load_for_planning",
]
