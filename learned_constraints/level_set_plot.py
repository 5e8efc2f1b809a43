"""Pictures of a learned 3-D manifold: level sets of h and its normal field on axis planes (the paper's Fig. 1a)."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from .atomic_files import atomic_write
from .exceptions import InvalidOption

AXES = {"x": 0, "y": 1, "z": 2}


def plot_level_sets(
    model,
    out: str | os.PathLike,
    planes: Sequence[tuple[str, float]] = (("y", 0.0), ("z", 0.0)),
    extent: float = 1.6,
    resolution: int = 121,
    data: np.ndarray | None = None,
) -> None:
    """Write a PNG with, per plane, the contours of the learned h and its normalised gradient field.

    Args:
        model: A fitted model with ``ambient_dim == 3`` (``h`` and ``jacobian`` on (N, 3) arrays).
        out: PNG path, written atomically.
        planes: ``(axis, value)`` pairs, e.g. ``("y", 0.0)`` is the plane y = 0.
        extent: Half width of the square window around the origin [configuration units].
        resolution: Grid points per side.
        data: Optional training points, shape (N, 3); those near each plane are drawn.
    """
    if model.ambient_dim != 3:
        raise InvalidOption(f"Level-set pictures need a model with d=3; this one has d={model.ambient_dim}.")
    figure = Figure(figsize=(6.0 * len(planes), 5), layout="constrained")  # no pyplot, no backend to choose
    axes = figure.subplots(1, len(planes))
    axes = np.atleast_1d(axes)
    ticks = np.linspace(-extent, extent, resolution)
    for ax, (axis, value) in zip(axes, planes):
        fixed = AXES[axis]
        free = [k for k in range(3) if k != fixed]
        U, V = np.meshgrid(ticks, ticks)
        X = np.empty((U.size, 3))
        X[:, fixed] = value
        X[:, free[0]], X[:, free[1]] = U.ravel(), V.ravel()
        H = model.h(X)
        level = (H[:, 0] if H.shape[1] == 1 else np.linalg.norm(H, axis=1)).reshape(U.shape)
        filled = ax.contourf(U, V, level, levels=30, cmap="coolwarm")
        ax.contour(U, V, level, levels=[0.0], colors="k", linewidths=2.0)
        figure.colorbar(filled, ax=ax, label="h(q)" if H.shape[1] == 1 else "||h(q)||")
        coarse = X.reshape(resolution, resolution, 3)[::10, ::10].reshape(-1, 3)
        J = model.jacobian(coarse)[:, 0, :]
        J = J / np.maximum(np.linalg.norm(J, axis=1, keepdims=True), 1e-12)
        ax.quiver(
            coarse[:, free[0]], coarse[:, free[1]], J[:, free[0]], J[:, free[1]], color="k", alpha=0.6, width=0.003
        )
        if data is not None:
            near = np.abs(data[:, fixed] - value) < 0.05
            ax.scatter(data[near, free[0]], data[near, free[1]], s=3, color="yellow", label="data near the plane")
            ax.legend(loc="lower right")
        names = "xyz"
        ax.set_xlabel(names[free[0]])
        ax.set_ylabel(names[free[1]])
        ax.set_title(f"{axis} = {value:g}; black: learned h = 0")
        ax.set_aspect("equal")
    with atomic_write(out, "wb") as handle:
        figure.suptitle("Level sets and normals of the learned constraint")
        figure.savefig(handle, format="png", dpi=100)
