"""What a benchmark's ``--constraint`` value names: the analytic manifolds, a kind of model to
train (:mod:`.learned_models`), or a saved model file."""

from __future__ import annotations

from pathlib import Path

from learned_constraints.exceptions import InvalidOption

LEARNED_KINDS = ("ecomann", "vae")


def constraint_label(spec: str) -> str:
    """Planner name of a ``--constraint`` value: ``analytic``, ``ecomann``, ``vae`` or a model file's stem."""
    if spec in ("analytic", *LEARNED_KINDS):
        return spec
    return Path(spec).name.removesuffix(".npz")


def check_constraint_spec(spec: str) -> None:
    """Raise InvalidOption unless ``spec`` is ``analytic``, a learned kind or an existing model file."""
    if spec in ("analytic", *LEARNED_KINDS):
        return
    if not Path(spec).is_file():
        raise InvalidOption(
            f"Unknown constraint '{spec}': give analytic, ecomann, vae or the path of a saved model "
            "(learned-constraints train ...)."
        )
