"""One benchmark run: the job a worker process receives and what it does with it.

A job runs in a fresh process (see ``learned_constraints_cli.benchmarking.run``): it builds the problem, swaps in the
learned model if any, counts OMPL projections, plans with SMP seeded by the job's seed, and
returns a row of plain values (OMPL objects cannot cross processes).
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version

import numpy as np
import ompl.base as ob
import ompl.util as ou

from planners import SMPOptions, constraints_with_model, plan
from problems.registry import get_problem


@dataclass(frozen=True)
class Job:
    """One run: what a worker process plans.

    Attributes:
        problem: Problem name.
        constraint: The ``--constraint`` value.
        label: Its planner name.
        model_path: Checkpoint replacing the learnable manifold; ``None`` for analytic.
        run: Run index.
        seed: Seed of the planner.
        time_limit: Planning-time cap [s].
        count_projections: See :class:`BenchmarkOptions`.
        model_bytes: The checkpoint's content, for workers that cannot read ``model_path`` (Ray).
    """

    problem: str
    constraint: str
    label: str
    model_path: str | None
    run: int
    seed: int
    time_limit: float
    count_projections: bool = True
    model_bytes: bytes | None = field(default=None, repr=False)

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.problem, self.constraint, self.run)


class _ProjectionCounter:
    """Counts OMPL's projections onto one constraint and how many did not converge.

    These are the projections of the planner (sampling, interpolation along motions); the
    transition points between stages are sampled with batched Gauss-Newton and are not counted.
    """

    def __init__(self, constraint) -> None:
        self.calls = 0
        self.failures = 0
        self._constraint = constraint
        # LearnedConstraint's project is a property returning its _project; a robot constraint
        # overrides project in Python; the analytic ones inherit OMPL's C++ Newton. Wrap whichever it is.
        self._learned = isinstance(getattr(type(constraint), "project", None), property)
        self._inner = constraint._project if self._learned else constraint.project
        self._base_project = ob.Constraint.project
        self._active = False

    def install(self) -> None:
        # OMPL calls project(state), whose C++ base maps the state to an array and calls project(array).
        if self._learned:
            self._constraint._project = self
        else:
            self._constraint.project = self

    def __call__(self, x) -> bool:
        if not isinstance(x, np.ndarray):
            return bool(self._base_project(self._constraint, x))
        if self._active:  # OMPL's C++ Newton dispatches back to this override once: count the projection once
            return bool(self._inner(x))
        self._active = True
        try:
            converged = bool(self._inner(x))
        finally:
            self._active = False
        self.calls += 1
        self.failures += not converged
        return converged


def _versions() -> str:
    found = []
    for name in ("learned-constraints", "ompl", "torch", "mujoco", "numpy"):
        try:
            found.append(f"{name}=={version(name)}")
        except PackageNotFoundError:
            pass
    return " ".join(found) + f" python=={platform.python_version()}"


def run_job(job: Job) -> dict:
    """Plan one run and return its result row (meant for a fresh process: it seeds OMPL)."""
    started = time.perf_counter()
    ou.setLogLevel(ou.LOG_ERROR)
    problem = get_problem(job.problem)
    target = problem.manifolds[problem.learnable]
    row: dict = {
        "problem": job.problem,
        "constraint": job.constraint,
        "label": job.label,
        "run": job.run,
        "seed": job.seed,
        "n_stages": problem.n_stages,
        "d": problem.ambient_dim,
        "l": target.codim,
        "model": job.model_path or "",
        "versions": _versions(),
    }
    model = job.model_path
    with tempfile.TemporaryDirectory() as scratch:
        if job.model_bytes is not None:
            model = os.path.join(scratch, "model.npz")
            with open(model, "wb") as handle:
                handle.write(job.model_bytes)
        constraints = list(problem.manifolds) if model is None else constraints_with_model(problem, model)
    counters = [_ProjectionCounter(c) for c in constraints] if job.count_projections else []
    for counter in counters:
        counter.install()
    # A learned first or last stage misses the problem's endpoints by its own error: the benchmark
    # plans from their projections, and scores the whole path, the step from the true endpoint included.
    options = SMPOptions(seed=job.seed, time_limit=job.time_limit, project_endpoints=True)
    result = plan(problem, options, constraints)
    row.update(
        ompl_seed=int(ou.RNG.getSeed()),  # differs from seed if OMPL's random numbers had started before
        solved=bool(result.solved),
        time_s=float(result.time_s),
        collision_checks=int(result.n_collision_checks),
        hit_time_cap=bool(result.hit_time_cap),
        failed_stage=result.failed_stage or "",
    )
    if counters:
        row["projections"] = sum(c.calls for c in counters)
        row["projection_failures"] = sum(c.failures for c in counters)
        row["learned_projection_failures"] = counters[problem.learnable].failures if model is not None else 0
    for i, stage in enumerate(result.stages):
        row[f"stage{i}_time_s"] = float(stage.time_s)
        row[f"stage{i}_path_length"] = float(stage.path_length)
    if result.solved:
        errors = np.empty(len(result.path))
        for i, manifold in enumerate(problem.manifolds):
            on_stage = result.stage_index == i
            if on_stage.any():
                errors[on_stage] = manifold.error(result.path[on_stage])
        row.update(
            path_length=float(result.path_length), max_error=float(errors.max()), mean_error=float(errors.mean())
        )
    row["wall_s"] = time.perf_counter() - started
    return row


def failed_row(job: Job, error: BaseException) -> dict:
    """The row of a run whose worker raised or died (``error`` set; resume runs it again)."""
    message = f"{type(error).__name__}: {error}".replace("\n", " ")
    return {
        "problem": job.problem,
        "constraint": job.constraint,
        "label": job.label,
        "run": job.run,
        "seed": job.seed,
        "solved": False,
        "model": job.model_path or "",
        "error": message[:500],
    }
