"""Newton projection onto h(x) = 0: one rule (:mod:`.rule`), batched in numpy (:mod:`.batched`) and
for one point in numba (:mod:`.point`, imported on its own: it needs numba)."""

from .batched import ValueAndJacobian, gauss_newton_step, project_points, project_with_options
from .rule import FLOAT32_RIDGE, MAX_HALVINGS, RIDGE

__all__ = [
    "FLOAT32_RIDGE",
    "MAX_HALVINGS",
    "RIDGE",
    "ValueAndJacobian",
    "gauss_newton_step",
    "project_points",
    "project_with_options",
]
