"""The benchmark runner: every (problem, constraint, run) planned in a fresh process, results kept as they come.

OMPL's random numbers can be seeded only before their first use in a process, and forked
workers share one stream, so each run is a job for a *spawned* process
that serves exactly one job (``max_tasks_per_child=1``, or Ray's ``max_calls=1``) with its own
seed. Run ``r`` of every problem and constraint uses seed ``seed + r`` (``seed`` >= 1: OMPL
replaces 0 by 1): the constraints face the same random draws.

Each finished run is added to ``DIR/results.csv`` at once (the file is rewritten atomically), so
an interrupted benchmark keeps its finished runs and ``resume=True`` skips them. ``DIR/benchmark.json``
records what the folder benchmarks; a folder holding another benchmark is refused. At the end the
runner writes ``DIR/results.log`` (OMPL's log format), ``DIR/ompl/<problem>.log`` (one experiment
per problem), ``DIR/summary.md`` and ``DIR/summary.png``.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from tqdm import tqdm

from learned_constraints.constraint.planning_model import load_for_planning
from learned_constraints.exceptions import DimensionMismatch, InvalidOption, unknown_name_error
from planners import SMPOptions
from problems.registry import get_problem

from .constraint_specs import LEARNED_KINDS, check_constraint_spec, constraint_label
from .executors import START_METHODS, run_local, run_ray
from .jobs import Job, run_job
from .ompl_log import benchmark_experiments, write_log
from .registry import Scenario, get_scenario
from .results import RESULTS_FILE, prepare_folder, read_results, result_columns, write_results
from .summary import write_summary

__all__ = [
    "BenchmarkOptions",
    "BenchmarkReport",
    "Job",
    "plan_jobs",
    "read_results",
    "run_benchmark",
    "run_job",
    "write_results",
]


@dataclass(frozen=True)
class BenchmarkOptions:
    """What to benchmark and where.

    Attributes:
        problems: Problem names.
        constraints: ``analytic``, ``ecomann``, ``vae`` or model files; a learned one replaces each
            problem's learnable manifold.
        out: Output folder (created if missing).
        runs: Runs per problem and constraint; ``None``: each scenario's default.
        time_limit: Planning-time cap per run [s]; ``None``: each scenario's default.
        workers: Runs at once (local processes).
        resume: Continue the benchmark already in ``out``, skipping its finished runs.
        ray_address: Run the jobs on this Ray cluster (``"local"`` starts one here) instead of a
            local process pool; ``None``: local pool (or an already initialised Ray, see ``use_ray``).
        use_ray: Use Ray (the one already initialised in this process, else ``ray_address``).
        seed: Run r has seed ``seed + r``; at least 1, because OMPL replaces a seed of 0 by 1
            (then runs 0 and 1 would share OMPL's random numbers).
        cache_dir: Folder of trained models; ``None``: ``out/models``.
        count_projections: Count OMPL projections and their failures per run (a thin Python
            wrapper around each stage's ``project``; set False to time the bare planner).
        start_method: ``"spawn"`` (default: each run a new interpreter) or ``"forkserver"``
            (each run forked from a server that has imported the libraries but never drawn a
            random number, so OMPL's seed still takes; saves the imports per run).
        progress: Show progress bars on stderr.
    """

    problems: tuple[str, ...]
    constraints: tuple[str, ...]
    out: Path
    runs: int | None = None
    time_limit: float | None = None
    workers: int = 1
    resume: bool = False
    ray_address: str | None = None
    use_ray: bool = False
    seed: int = 1
    cache_dir: Path | None = None
    count_projections: bool = True
    start_method: str = "spawn"
    progress: bool = True

    def __post_init__(self) -> None:
        if not self.problems:
            raise InvalidOption("Give at least one --problem.")
        if not self.constraints:
            raise InvalidOption("Give at least one --constraint (analytic, ecomann, vae or a model file).")
        for kind, names in (("problem", self.problems), ("constraint", self.constraints)):
            if len(set(names)) != len(names):
                raise InvalidOption(f"A {kind} is given twice in {list(names)}; give each once.")
        if self.runs is not None and (isinstance(self.runs, bool) or int(self.runs) != self.runs or self.runs < 1):
            raise InvalidOption(f"runs must be an integer >= 1, got {self.runs}.")
        if self.time_limit is not None and not self.time_limit > 0:
            raise InvalidOption(f"The time limit must be > 0 seconds, got {self.time_limit}.")
        if int(self.workers) != self.workers or self.workers < 1:
            raise InvalidOption(f"workers must be an integer >= 1, got {self.workers}.")
        if int(self.seed) != self.seed or self.seed < 1:
            raise InvalidOption(f"The seed must be an integer >= 1 (OMPL replaces 0 by 1), got {self.seed}.")
        if self.start_method not in START_METHODS:
            raise unknown_name_error("start method", self.start_method, START_METHODS)
        labels = [constraint_label(c) for c in self.constraints]
        if len(set(labels)) != len(labels):
            raise InvalidOption(f"Two constraints share a name in {labels}; rename a model file.")


@dataclass
class BenchmarkReport:
    """What a benchmark produced.

    Attributes:
        rows: One result row per run (all runs of the folder, resumed ones included).
        wall_s: Wall time of this call [s].
        n_ran: Runs executed by this call (the others were resumed).
        out: The output folder.
    """

    rows: list[dict]
    wall_s: float
    n_ran: int
    out: Path


def _config(options: BenchmarkOptions, scenarios: Sequence[Scenario], time_limits: dict[str, float]) -> dict:
    return {
        "problems": list(options.problems),
        "constraints": list(options.constraints),
        "time_limits": time_limits,
        "seed": options.seed,
        "training": {
            s.problem: {"dataset": s.dataset, "n": s.training_points, "seed": s.training_seed} for s in scenarios
        },
    }


def plan_jobs(
    options: BenchmarkOptions, scenarios: Sequence[Scenario], models: dict[tuple[str, str], str | None]
) -> list[Job]:
    """Every run of the benchmark, problem by problem, run-major (so partial results stay balanced)."""
    jobs = []
    for scenario in scenarios:
        runs = options.runs or scenario.runs
        time_limit = options.time_limit or scenario.time_limit
        for run in range(runs):
            for constraint in options.constraints:
                jobs.append(
                    Job(
                        scenario.problem,
                        constraint,
                        constraint_label(constraint),
                        models[(scenario.problem, constraint)],
                        run,
                        options.seed + run,
                        time_limit,
                        options.count_projections,
                    )
                )
    return jobs


def _check_model(problem_name: str, path: str) -> None:
    problem = get_problem(problem_name)
    model = load_for_planning(path)
    target = problem.manifolds[problem.learnable]
    if (model.ambient_dim, model.codim) != (problem.ambient_dim, target.codim):
        raise DimensionMismatch(
            f"Model '{path}' has d={model.ambient_dim}, l={model.codim}, but problem '{problem_name}' needs "
            f"d={problem.ambient_dim}, l={target.codim}; train one on the '{problem.dataset}' dataset."
        )


def _setup_text(options: BenchmarkOptions, scenarios: Sequence[Scenario], models: dict) -> str:
    lines = [
        "learned-constraints benchmark: sequential manifold planning (SMP) on OMPL",
        f"SMP options: {SMPOptions()} (seed and time_limit set per run)",
        f"seeds: run r uses {options.seed} + r; each run in a fresh spawned process",
    ]
    for scenario in scenarios:
        problem = get_problem(scenario.problem)
        lines.append(
            f"problem {problem.name}: {problem.description}; d={problem.ambient_dim}; learnable stage "
            f"{problem.learnable} ({problem.names_of_stages()[problem.learnable]}), dataset {scenario.dataset}"
        )
        for spec in options.constraints:
            lines.append(f"  {constraint_label(spec)}: {models[(scenario.problem, spec)] or 'analytic manifolds'}")
    return "\n".join(lines)


def run_benchmark(options: BenchmarkOptions, on_row: Callable[[dict], None] | None = None) -> BenchmarkReport:
    """Run (or resume) a benchmark and write every output to ``options.out``.

    Args:
        options: What to run.
        on_row: Called with each finished run's row (after it is saved).

    Returns:
        The report; its rows hold every run of the folder.

    Raises:
        UnknownName: An unknown problem.
        InvalidOption: An unknown constraint, runs < 1, or a folder holding another benchmark.
        DimensionMismatch: A model file that does not fit a problem.
    """
    started = time.perf_counter()
    date = datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    scenarios = [get_scenario(name) for name in options.problems]
    for spec in options.constraints:
        check_constraint_spec(spec)
    time_limits = {s.problem: float(options.time_limit or s.time_limit) for s in scenarios}
    config = _config(options, scenarios, time_limits)
    for scenario in scenarios:  # before the folder is touched: a wrong model leaves no results folder behind
        for spec in options.constraints:
            if spec != "analytic" and spec not in LEARNED_KINDS:
                _check_model(scenario.problem, spec)
    finished = prepare_folder(options.out, config, options.resume)
    out = Path(options.out)
    cache_dir = Path(options.cache_dir) if options.cache_dir is not None else out / "models"
    models: dict[tuple[str, str], str | None] = {}
    for scenario in scenarios:
        for spec in options.constraints:
            if spec == "analytic":
                models[(scenario.problem, spec)] = None
            elif spec in LEARNED_KINDS:
                # Training needs torch; a benchmark of analytic and saved models (and its workers,
                # which import this module) does without it.
                from .learned_models import cached_model_path

                models[(scenario.problem, spec)] = str(cached_model_path(spec, scenario, cache_dir, options.progress))
            else:
                models[(scenario.problem, spec)] = str(Path(spec).resolve())
    jobs = plan_jobs(options, scenarios, models)
    done = {(r["problem"], r["constraint"], int(r["run"])) for r in finished}
    todo = [job for job in jobs if job.key not in done]
    wanted = {job.key for job in jobs}
    rows = [r for r in finished if (r["problem"], r["constraint"], int(r["run"])) in wanted]
    columns = result_columns(max(get_problem(s.problem).n_stages for s in scenarios))
    write_results(out / RESULTS_FILE, rows, columns)
    if options.use_ray or options.ray_address is not None:
        results = run_ray(todo, options.ray_address)
    else:
        results = run_local(todo, min(options.workers, max(len(todo), 1)), options.start_method)
    with tqdm(
        total=len(jobs), initial=len(jobs) - len(todo), desc="benchmark", unit="run", disable=not options.progress
    ) as bar:
        for _, row in results:
            rows.append(row)
            write_results(out / RESULTS_FILE, rows, columns)
            bar.update(1)
            bar.set_postfix_str(
                f"{row['problem']} {row['label']} run {row['run']}: "
                f"{'error' if row.get('error') else 'solved' if row['solved'] else 'unsolved'}"
            )
            if on_row is not None:
                on_row(row)
    wall = time.perf_counter() - started
    labelled = [(spec, constraint_label(spec)) for spec in options.constraints]
    logs = benchmark_experiments(
        rows,
        list(options.problems),
        labelled,
        time_limits,
        wall,
        options.seed,
        date,
        _setup_text(options, scenarios, models),
    )
    for name, experiment in logs.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        write_log(out / name, experiment)
    how = (
        "Ray"
        if options.use_ray or options.ray_address is not None
        else f"{options.workers} worker(s), {options.start_method}"
    )
    note = (
        f"{len(rows)} runs ({len(todo)} in this call: wall time {wall:.0f} s with {how}; {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.1f} at the end); started {date} on {platform.node()}."
    )
    write_summary(out, rows, list(options.problems), [constraint_label(c) for c in options.constraints], note)
    return BenchmarkReport(rows=rows, wall_s=wall, n_ran=len(todo), out=out)
