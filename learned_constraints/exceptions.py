"""The project's exceptions: one base class, a few subclasses that say what kind of input was wrong.

Every exception derives from :class:`LearnedConstraintsError`, so a caller can catch all of the
project's errors at once. The CLI turns any of them into exit status 2 and a one-line message.
"""

from __future__ import annotations


class LearnedConstraintsError(Exception):
    """Base class of every error this project raises on bad input."""


class InvalidData(LearnedConstraintsError, ValueError):
    """Samples with the wrong shape, NaN or inf, or too few points."""


class InvalidOption(LearnedConstraintsError, ValueError):
    """A setting out of its range (a negative time, a co-dimension >= d, ...)."""


class DimensionMismatch(LearnedConstraintsError, ValueError):
    """A model, a state space or a problem disagree on the ambient dimension or co-dimension."""


class CheckpointError(LearnedConstraintsError):
    """A model or dataset file that is missing, corrupt, or not written by this project."""


class UnknownName(LearnedConstraintsError, KeyError):
    """A problem, planner, dataset or model kind that is not registered."""

    def __str__(self) -> str:  # KeyError would quote the message.
        return str(self.args[0]) if self.args else ""


class NotFitted(LearnedConstraintsError, RuntimeError):
    """A model used before ``fit``."""


def unknown_name_error(kind: str, name: str, available) -> UnknownName:
    """An :class:`UnknownName` listing what is available, e.g. for an unknown problem."""
    names = ", ".join(sorted(available))
    return UnknownName(f"Unknown {kind} '{name}'. Available: {names}.")
