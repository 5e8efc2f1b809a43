"""The benchmark runner: every (problem, constraint, run) planned in a fresh process, results kept as they come.

OMPL's random numbers can be seeded only before their first use in a process, and forked
workers share one stream (OMPL notes, section 6), so each run is a job for a *spawned* process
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

import csv
import json
import multiprocessing
import os
import platform
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from learned_constraints.exceptions import InvalidOption, unknown_name_error

from .learned_models import LEARNED_KINDS, cached_model_path, check_constraint_spec, constraint_label
from .registry import Scenario, get_scenario

START_METHODS = ("spawn", "forkserver")
FORKSERVER_PRELOAD = ["benchmarks.run", "planners", "problems.registry", "problems.hourglass", "learned_constraints.constraint",
                      "learned_constraints.ecomann", "learned_constraints.vae"]
"""Modules the fork server imports once (importing OMPL does not start its random numbers)."""
CONFIG_FILE = "benchmark.json"
RESULTS_FILE = "results.csv"
BASE_COLUMNS = (
    "problem", "constraint", "label", "run", "seed", "solved", "time_s", "wall_s", "path_length",
    "ompl_seed", "max_error", "mean_error", "projections", "projection_failures", "learned_projection_failures",
    "collision_checks", "hit_time_cap", "failed_stage", "n_stages", "d", "l", "model", "error", "versions",
)
"""CSV columns before the per-stage ones (``stage<i>_time_s``, ``stage<i>_path_length``)."""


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


# -- one run, in a worker process ---------------------------------------------------------
class _ProjectionCounter:
    """Counts OMPL projections onto one constraint and how many did not converge."""

    def __init__(self, constraint) -> None:
        import ompl.base as ob

        self.calls = 0
        self.failures = 0
        self._constraint = constraint
        self._learned = hasattr(type(constraint), "_project")  # LearnedConstraint: project is a property
        inner = constraint._project if self._learned else (lambda x: ob.Constraint.project(constraint, x))
        self._inner = inner
        self._base_project = ob.Constraint.project

    def install(self) -> None:
        # OMPL calls project(state), whose C++ base maps the state to an array and calls project(array).
        if self._learned:
            self._constraint._project = self
        else:
            self._constraint.project = self

    def __call__(self, x) -> bool:
        import numpy as np

        if not isinstance(x, np.ndarray):
            return bool(self._base_project(self._constraint, x))
        converged = bool(self._inner(x))
        self.calls += 1
        self.failures += not converged
        return converged


def _versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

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
    import numpy as np
    import ompl.util as ou
    import torch

    torch.set_num_threads(1)
    ou.setLogLevel(ou.LOG_ERROR)
    import learned_constraints.ecomann  # noqa: F401  (registers the checkpoint kinds)
    import learned_constraints.vae  # noqa: F401
    from planners import SMPOptions, constraints_with_model, plan
    from problems.registry import get_problem

    problem = get_problem(job.problem)
    target = problem.manifolds[problem.learnable]
    row: dict = {
        "problem": job.problem, "constraint": job.constraint, "label": job.label, "run": job.run,
        "seed": job.seed, "n_stages": problem.n_stages, "d": problem.ambient_dim, "l": target.codim,
        "model": job.model_path or "", "versions": _versions(),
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
    result = plan(problem, SMPOptions(seed=job.seed, time_limit=job.time_limit), constraints)
    row.update(
        ompl_seed=int(ou.RNG.getSeed()),  # differs from seed if OMPL's random numbers had started before
        solved=bool(result.solved), time_s=float(result.time_s), collision_checks=int(result.n_collision_checks),
        hit_time_cap=bool(result.hit_time_cap), failed_stage=result.failed_stage or "",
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
        row.update(path_length=float(result.path_length), max_error=float(errors.max()), mean_error=float(errors.mean()))
    row["wall_s"] = time.perf_counter() - started
    return row


def _failed_row(job: Job, error: BaseException) -> dict:
    message = f"{type(error).__name__}: {error}".replace("\n", " ")
    return {"problem": job.problem, "constraint": job.constraint, "label": job.label, "run": job.run,
            "seed": job.seed, "solved": False, "model": job.model_path or "", "error": message[:500]}


# -- the results folder ---------------------------------------------------------------------
def _columns(max_stages: int) -> list[str]:
    stages = [f"stage{i}_{what}" for i in range(max_stages) for what in ("time_s", "path_length")]
    return [*BASE_COLUMNS, *stages]


def _parse(value: str):
    if value == "":
        return None
    if value in ("True", "False"):
        return value == "True"
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return value


def read_results(path: str | os.PathLike) -> list[dict]:
    """The rows of a ``results.csv`` (numbers and booleans parsed, empty cells None)."""
    with open(path, newline="") as handle:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def write_results(path: str | os.PathLike, rows: Sequence[dict], columns: Sequence[str]) -> None:
    """Write ``rows`` to a CSV with ``columns`` (atomically; missing values as empty cells)."""
    from learned_constraints.atomic_files import atomic_write

    ordered = sorted(rows, key=lambda r: (str(r["problem"]), str(r["constraint"]), int(r["run"])))
    with atomic_write(path, "w") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        for row in ordered:
            writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})


def _config(options: BenchmarkOptions, scenarios: Sequence[Scenario], time_limits: dict[str, float]) -> dict:
    return {
        "problems": list(options.problems),
        "constraints": list(options.constraints),
        "time_limits": time_limits,
        "seed": options.seed,
        "training": {s.problem: {"dataset": s.dataset, "n": s.training_points, "seed": s.training_seed} for s in scenarios},
    }


def _prepare_folder(options: BenchmarkOptions, config: dict) -> list[dict]:
    """Check ``out`` against ``config``; return the finished rows to keep (resume) or []."""
    from learned_constraints.atomic_files import atomic_write

    out = Path(options.out)
    if out.exists() and not out.is_dir():
        raise InvalidOption(f"--out '{out}' is a file; give a folder.")
    config_path, results_path = out / CONFIG_FILE, out / RESULTS_FILE
    existing = config_path.is_file() or results_path.is_file()
    if existing and not options.resume:
        raise InvalidOption(
            f"'{out}' already holds benchmark results; pass --resume to continue them, or choose a new --out folder."
        )
    if existing:
        try:
            previous = json.loads(config_path.read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise InvalidOption(f"Cannot read '{config_path}' ({error}); choose a new --out folder.") from None
        if previous != config:
            differs = sorted(k for k in set(previous) | set(config) if previous.get(k) != config.get(k))
            raise InvalidOption(
                f"'{out}' holds another benchmark (its {', '.join(differs)} differ); --resume continues only "
                "the same problems, constraints and time limits: choose a new --out folder."
            )
        rows = read_results(results_path) if results_path.is_file() else []
        return [r for r in rows if not r.get("error")]
    out.mkdir(parents=True, exist_ok=True)
    with atomic_write(config_path, "w") as handle:
        json.dump(config, handle, indent=2)
    return []


# -- executors -----------------------------------------------------------------------------
def _run_local(jobs: Sequence[Job], workers: int, start_method: str) -> Iterable[tuple[Job, dict]]:
    context = multiprocessing.get_context(start_method)
    if start_method == "forkserver":
        context.set_forkserver_preload(FORKSERVER_PRELOAD)
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, max_tasks_per_child=1) as pool:
        futures: dict[Future, Job] = {pool.submit(run_job, job): job for job in jobs}
        try:
            for future in as_completed(futures):
                job = futures[future]
                try:
                    yield job, future.result()
                except Exception as error:  # a crashed or failing run is recorded, and retried on resume
                    yield job, _failed_row(job, error)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _run_ray(jobs: Sequence[Job], address: str | None) -> Iterable[tuple[Job, dict]]:
    try:
        import ray
    except ImportError:
        raise InvalidOption(
            "--ray needs Ray, which is not installed: pip install 'learned-constraints[ray]'."
        ) from None
    if not ray.is_initialized():
        ray.init(address=None if address in (None, "local") else address, log_to_driver=False)
    import sys

    from ray import cloudpickle

    # A fresh worker process per run (max_calls=1), so that each run seeds OMPL. This module
    # travels by value (the cluster needs only the installed packages, not the repo's benchmarks/).
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    remote = ray.remote(num_cpus=1, max_calls=1, max_retries=0)(run_job)
    pending = {}
    for job in jobs:
        if job.model_path is not None:
            job = Job(**{**asdict(job), "model_bytes": Path(job.model_path).read_bytes()})
        pending[remote.remote(job)] = job
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        job = pending.pop(done[0])
        try:
            yield job, ray.get(done[0])
        except Exception as error:
            yield job, _failed_row(job, error)


# -- the benchmark -------------------------------------------------------------------------
def plan_jobs(options: BenchmarkOptions, scenarios: Sequence[Scenario], models: dict[tuple[str, str], str | None]) -> list[Job]:
    """Every run of the benchmark, problem by problem, run-major (so partial results stay balanced)."""
    jobs = []
    for scenario in scenarios:
        runs = options.runs or scenario.runs
        time_limit = options.time_limit or scenario.time_limit
        for run in range(runs):
            for constraint in options.constraints:
                jobs.append(Job(scenario.problem, constraint, constraint_label(constraint), models[(scenario.problem, constraint)],
                                run, options.seed + run, time_limit, options.count_projections))
    return jobs


def _check_model(problem_name: str, path: str) -> None:
    import learned_constraints.ecomann  # noqa: F401  (registers the checkpoint kinds)
    import learned_constraints.vae  # noqa: F401
    from learned_constraints.checkpoints import load
    from learned_constraints.exceptions import DimensionMismatch
    from problems.registry import get_problem

    problem = get_problem(problem_name)
    model = load(path)
    target = problem.manifolds[problem.learnable]
    if (model.ambient_dim, model.codim) != (problem.ambient_dim, target.codim):
        raise DimensionMismatch(
            f"Model '{path}' has d={model.ambient_dim}, l={model.codim}, but problem '{problem_name}' needs "
            f"d={problem.ambient_dim}, l={target.codim}; train one on the '{problem.dataset}' dataset."
        )


def _setup_text(options: BenchmarkOptions, scenarios: Sequence[Scenario], models: dict) -> str:
    from planners import SMPOptions
    from problems.registry import get_problem

    lines = ["learned-constraints benchmark: sequential manifold planning (SMP) on OMPL",
             f"SMP options: {SMPOptions()} (seed and time_limit set per run)",
             f"seeds: run r uses {options.seed} + r; each run in a fresh spawned process"]
    for scenario in scenarios:
        problem = get_problem(scenario.problem)
        lines.append(f"problem {problem.name}: {problem.description}; d={problem.ambient_dim}; learnable stage "
                     f"{problem.learnable} ({problem.names_of_stages()[problem.learnable]}), dataset {scenario.dataset}")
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
    from tqdm import tqdm

    from .ompl_log import benchmark_experiments, write_log
    from .summary import write_summary

    started = time.perf_counter()
    date = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    scenarios = [get_scenario(name) for name in options.problems]
    for spec in options.constraints:
        check_constraint_spec(spec)
    time_limits = {s.problem: float(options.time_limit or s.time_limit) for s in scenarios}
    config = _config(options, scenarios, time_limits)
    finished = _prepare_folder(options, config)
    out = Path(options.out)
    cache_dir = Path(options.cache_dir) if options.cache_dir is not None else out / "models"
    models: dict[tuple[str, str], str | None] = {}
    for scenario in scenarios:
        for spec in options.constraints:
            if spec == "analytic":
                models[(scenario.problem, spec)] = None
            elif spec in LEARNED_KINDS:
                models[(scenario.problem, spec)] = str(cached_model_path(spec, scenario, cache_dir, options.progress))
            else:
                _check_model(scenario.problem, spec)
                models[(scenario.problem, spec)] = str(Path(spec).resolve())
    jobs = plan_jobs(options, scenarios, models)
    done = {(r["problem"], r["constraint"], int(r["run"])) for r in finished}
    todo = [job for job in jobs if job.key not in done]
    wanted = {job.key for job in jobs}
    rows = [r for r in finished if (r["problem"], r["constraint"], int(r["run"])) in wanted]
    from problems.registry import get_problem

    columns = _columns(max(get_problem(s.problem).n_stages for s in scenarios))
    write_results(out / RESULTS_FILE, rows, columns)
    if options.use_ray or options.ray_address is not None:
        results = _run_ray(todo, options.ray_address)
    else:
        results = _run_local(todo, min(options.workers, max(len(todo), 1)), options.start_method)
    with tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc="benchmark", unit="run",
              disable=not options.progress) as bar:
        for _, row in results:
            rows.append(row)
            write_results(out / RESULTS_FILE, rows, columns)
            bar.update(1)
            bar.set_postfix_str(f"{row['problem']} {row['label']} run {row['run']}: "
                                f"{'error' if row.get('error') else 'solved' if row['solved'] else 'unsolved'}")
            if on_row is not None:
                on_row(row)
    wall = time.perf_counter() - started
    labelled = [(spec, constraint_label(spec)) for spec in options.constraints]
    logs = benchmark_experiments(rows, list(options.problems), labelled, time_limits, wall, options.seed, date,
                                 _setup_text(options, scenarios, models))
    for name, experiment in logs.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        write_log(out / name, experiment)
    write_summary(out, rows, list(options.problems), [constraint_label(c) for c in options.constraints])
    return BenchmarkReport(rows=rows, wall_s=wall, n_ran=len(todo), out=out)
