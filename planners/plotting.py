"""Pictures of plans in 3-D configuration spaces: the manifolds, the obstacles and the path (matplotlib)."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import ompl.base as ob
from matplotlib.figure import Figure

from learned_constraints.atomic_files import atomic_write
from learned_constraints.exceptions import InvalidOption
from problems.analytic import Paraboloid, Sphere
from problems.problem import Problem

from .constraint_stack import StackedConstraint
from .smp import PlanResult

STAGE_COLORS = ("tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")


def _surface(ax, manifold, problem: Problem, color: str) -> None:
    """Draw an analytic surface as a wireframe, clipped to the problem's bounds."""
    if isinstance(manifold, Sphere):
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, np.pi, 20))
        c, r = manifold.center, manifold.radius
        ax.plot_wireframe(
            c[0] + r * np.cos(u) * np.sin(v),
            c[1] + r * np.sin(u) * np.sin(v),
            c[2] + r * np.cos(v),
            color=color,
            linewidth=0.3,
            alpha=0.5,
        )
    elif isinstance(manifold, Paraboloid):
        x, y = np.meshgrid(
            np.linspace(problem.lower[0], problem.upper[0], 25), np.linspace(problem.lower[1], problem.upper[1], 25)
        )
        z = manifold.curvature * (x**2 + y**2) + manifold.offset
        z = np.where((z >= problem.lower[2]) & (z <= problem.upper[2]), z, np.nan)
        ax.plot_wireframe(x, y, z, color=color, linewidth=0.3, alpha=0.5)


def _sampled_surface(ax, constraint: ob.Constraint, problem: Problem, color: str, rng: np.random.Generator) -> None:
    """Draw any constraint's zero set as projected random points (e.g. a learned manifold)."""
    X = rng.uniform(problem.lower, problem.upper, size=(3000, 3))
    X, converged = StackedConstraint([constraint]).project_points(X, tol=1e-6, max_iter=50)
    X = X[converged & np.all((X >= problem.lower) & (X <= problem.upper), axis=1)]
    ax.scatter(X[:, 0], X[:, 1], X[:, 2], s=1, color=color, alpha=0.25, label="learned manifold")


def _box(ax, box) -> None:
    center, half = np.asarray(box.center), np.asarray(box.half_size)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half + center
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(np.abs(corners[i] - corners[j]) > 1e-12) == 1:
                ax.plot(*zip(corners[i], corners[j]), color="tab:red", linewidth=0.8)


def plot_plan_3d(
    problem: Problem,
    result: PlanResult,
    out: str | os.PathLike,
    constraints: Sequence[ob.Constraint] | None = None,
    title: str | None = None,
) -> None:
    """Write a PNG of a 3-D problem's manifolds, obstacles and planned path.

    Args:
        problem: A problem with d = 3.
        result: The plan (its path may be empty when unsolved).
        out: PNG file, written atomically.
        constraints: The constraints planned on; a learned one is drawn from samples.
        title: Figure title.
    """
    if problem.ambient_dim != 3:
        raise InvalidOption(f"plot_plan_3d draws 3-D problems; '{problem.name}' has d={problem.ambient_dim}.")
    rng = np.random.default_rng(0)
    figure = Figure(figsize=(7, 7))  # no pyplot: no backend to choose, no global figure state
    ax = figure.add_subplot(projection="3d")
    constraints = list(problem.stage_constraints() if constraints is None else constraints)
    for index, (manifold, constraint) in enumerate(zip(problem.manifolds, constraints)):
        color = STAGE_COLORS[index % len(STAGE_COLORS)]
        if constraint is None:
            continue
        if constraint is manifold:
            _surface(ax, manifold, problem, color)
        else:
            _sampled_surface(ax, constraint, problem, color, rng)
    for box in getattr(problem.validity[0], "obstacles", ()):
        _box(ax, box)
    if len(result.path):
        for index in range(problem.n_stages):
            points = result.path[result.stage_index == index]
            ax.plot(points[:, 0], points[:, 1], points[:, 2], color="k", linewidth=2.0)
    ax.scatter(*problem.start, color="tab:blue", s=40, label="start")
    ax.scatter(*problem.goal, color="tab:red", s=40, label="goal")
    ax.set_xlim(problem.lower[0], problem.upper[0])
    ax.set_ylim(problem.lower[1], problem.upper[1])
    ax.set_zlim(problem.lower[2], problem.upper[2])
    ax.set_box_aspect(problem.upper - problem.lower)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    status = (
        f"length {result.path_length:.3f}, {result.time_s:.1f} s"
        if result.solved
        else f"failed at {result.failed_stage}"
    )
    ax.set_title(title or f"{problem.name}: {status}")
    ax.legend(loc="upper left")
    with atomic_write(out, "wb") as handle:
        figure.savefig(handle, format="png", dpi=110, bbox_inches="tight")
