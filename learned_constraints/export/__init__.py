"""Exports of a fitted model for use outside Python: a self-contained C++ ``ompl::base::Constraint``."""

from .cpp import export_cpp

__all__ = ["export_cpp"]
