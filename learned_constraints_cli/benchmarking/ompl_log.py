"""Benchmark results in OMPL's benchmark log format (``ompl::tools::Benchmark::saveResultsToFile``).

``ompl_benchmark_statistics results.log -d results.db`` turns such a log into a Planner Arena
database. One log holds one experiment; each "planner" is one constraint kind, each run one
line of ``; ``-separated values with a trailing ``; `` (the parser drops the last field). Layout,
as ``ompl/_benchmark_statistics.py`` (``readBenchmarkLog``) reads it::

    OMPL version 2.0.1
    Experiment <name: one token>
    <K> experiment properties
    <name> <TYPE> = <value>                      (K lines)
    Running on <hostname: one token>
    Starting at <date>
    <<<|
    <setup text>
    |>>>
    <<<|
    <cpu info>
    |>>>
    <seed> is the random seed
    <T> seconds per run
    <M> MB per run
    <R> runs per planner
    <S> seconds spent to collect the data
    0 enum types
    <P> planners
    <planner name: whole line>                   (then, per planner:)
    <C> common properties
    <name> <TYPE> = <value>                      (C lines: the planner's settings)
    <F> properties for each run
    <name words> <TYPE>                          (F lines; the words become name_with_underscores)
    <N> runs
    <v1>; <v2>; ...; <vF>;                       (N lines; empty, nan or inf -> NULL)
    .

The post-run event of ``ot.Benchmark`` hands Python a copy of the run's properties, so custom
fields set there never reach OMPL's own log; writing the log here avoids that.
"""

from __future__ import annotations

import math
import os
import platform
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version

from learned_constraints.atomic_files import atomic_write
from learned_constraints.exceptions import InvalidOption


@dataclass(frozen=True)
class RunField:
    """A per-run property: its column in the database and where its value comes from.

    Attributes:
        name: Property name; spaces become underscores in the database (``path length`` -> ``path_length``).
        sql_type: ``REAL``, ``INTEGER``, ``BOOLEAN`` or ``VARCHAR(n)``.
        key: Key of the value in a result row.
    """

    name: str
    sql_type: str
    key: str


@dataclass(frozen=True)
class Planner:
    """One "planner" of the log: a constraint kind and its runs.

    Attributes:
        name: Planner name shown by Planner Arena (one line).
        settings: Its common properties, ``(name, TYPE, value)`` each.
        fields: The per-run properties, in column order.
        rows: One result row (a mapping from ``RunField.key`` to a value) per run.
    """

    name: str
    settings: Sequence[tuple[str, str, object]]
    fields: Sequence[RunField]
    rows: Sequence[Mapping[str, object]]


@dataclass(frozen=True)
class Experiment:
    """The experiment of a log.

    Attributes:
        name: Experiment name (one token: the parser keeps only the last word).
        planners: Its planners.
        time_limit: Planning-time cap per run [s].
        total_time: Wall time spent collecting the data [s].
        seed: The benchmark's base seed.
        setup: Free text describing the setup (stored in the ``experiments.setup`` column).
        properties: Experiment properties, ``(name, TYPE, value)`` each.
        date: Start of the benchmark, as text.
        version: OMPL version written on the first line.
    """

    name: str
    planners: Sequence[Planner]
    time_limit: float
    total_time: float
    seed: int
    setup: str
    properties: Sequence[tuple[str, str, object]] = ()
    date: str = ""
    version: str = field(default_factory=lambda: _ompl_version())


def _ompl_version() -> str:
    try:
        return version("ompl")
    except PackageNotFoundError:
        return "0.0.0"


def _one_token(text: str, what: str) -> str:
    if not text or any(c.isspace() for c in text):
        raise InvalidOption(f"The OMPL log's {what} must be one word without spaces, got {text!r}.")
    return text


def _value(value: object) -> str:
    """A run value as the parser wants it: numbers as text, booleans as 0/1, missing as empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return "nan" if not math.isfinite(value) else repr(value)
    text = str(value)
    if "; " in text or "\n" in text:
        raise InvalidOption(f"An OMPL log value may not contain '; ' or a newline, got {text!r}.")
    return text


def _block(text: str) -> list[str]:
    lines = text.rstrip("\n").split("\n") if text else []
    return ["<<<|", *(" " + line if line.startswith("|>>>") else line for line in lines), "|>>>"]


def _cpu_info() -> str:
    try:
        with open("/proc/cpuinfo") as handle:
            models = [line.split(":", 1)[1].strip() for line in handle if line.startswith("model name")]
    except OSError:
        models = []
    return (
        f"{platform.processor() or platform.machine()}; {len(models)} x {models[0]}" if models else platform.machine()
    )


def format_log(experiment: Experiment) -> str:
    """The text of the log of ``experiment``."""
    lines = [
        f"OMPL version {experiment.version}",
        f"Experiment {_one_token(experiment.name, 'experiment name')}",
        f"{len(experiment.properties)} experiment properties",
        *(
            f"{_one_token(name, 'property name')} {sql_type} = {_value(value)}"
            for name, sql_type, value in experiment.properties
        ),
        f"Running on {_one_token(platform.node() or 'localhost', 'host name')}",
        f"Starting at {experiment.date}",
        *_block(experiment.setup),
        *_block(_cpu_info()),
        f"{int(experiment.seed)} is the random seed",
        f"{float(experiment.time_limit)!r} seconds per run",
        "0 MB per run",
        f"{max((len(p.rows) for p in experiment.planners), default=0)} runs per planner",
        f"{float(experiment.total_time)!r} seconds spent to collect the data",
        "0 enum types",
        f"{len(experiment.planners)} planners",
    ]
    for planner in experiment.planners:
        if not planner.name or "\n" in planner.name:
            raise InvalidOption(f"A planner name must be one non-empty line, got {planner.name!r}.")
        lines.append(planner.name)
        lines.append(f"{len(planner.settings)} common properties")
        lines += [f"{name} {sql_type} = {_value(value)}" for name, sql_type, value in planner.settings]
        lines.append(f"{len(planner.fields)} properties for each run")
        lines += [f"{f.name} {f.sql_type}" for f in planner.fields]
        lines.append(f"{len(planner.rows)} runs")
        for row in planner.rows:
            lines.append("".join(f"{_value(row.get(f.key))}; " for f in planner.fields))
        lines.append(".")
    return "\n".join(lines) + "\n"


def write_log(path: str | os.PathLike, experiment: Experiment) -> None:
    """Write ``experiment`` to ``path`` in OMPL's log format (atomically)."""
    with atomic_write(path, "w") as handle:
        handle.write(format_log(experiment))


# -- benchmark rows as experiments ---------------------------------------------------------
RUN_FIELDS = (
    RunField("seed", "INTEGER", "seed"),
    RunField("run", "INTEGER", "run"),
    RunField("solved", "BOOLEAN", "solved"),
    RunField("time", "REAL", "time_s"),
    RunField("wall time", "REAL", "wall_s"),
    RunField("path length", "REAL", "path_length"),
    RunField("max constraint error", "REAL", "max_error"),
    RunField("mean constraint error", "REAL", "mean_error"),
    RunField("projections", "INTEGER", "projections"),
    RunField("projection failures", "INTEGER", "projection_failures"),
    RunField("learned projection failures", "INTEGER", "learned_projection_failures"),
    RunField("collision checks", "INTEGER", "collision_checks"),
    RunField("hit time cap", "BOOLEAN", "hit_time_cap"),
)
"""Per-run properties; ``time`` and ``solved`` are the ones Planner Arena's views use."""


def _stage_fields(n_stages: int) -> list[RunField]:
    return [
        RunField(f"stage{i} {what}", "REAL", f"stage{i}_{key}")
        for i in range(n_stages)
        for what, key in (("time", "time_s"), ("path length", "path_length"))
    ]


def benchmark_experiments(
    rows: Sequence[Mapping[str, object]],
    problems: Sequence[str],
    constraints: Sequence[tuple[str, str]],
    time_limits: Mapping[str, float],
    total_time: float,
    seed: int,
    date: str,
    setup: str,
) -> dict[str, Experiment]:
    """The OMPL experiments of a benchmark, by the log file they go to.

    ``results.log`` holds everything as one experiment; its planners are the constraint labels
    (``<problem>/<label>`` when there are several problems). ``ompl/<problem>.log`` holds one
    problem each, planners named by label. Rows with an ``error`` (crashed runs) are left out.

    Args:
        rows: Result rows (keys as in ``RUN_FIELDS`` and ``stage<i>_time_s``/``_path_length``).
        problems: Problem names, in order.
        constraints: ``(spec, label)`` per constraint, in order.
        time_limits: Time cap per problem [s].
        total_time: Wall time of the benchmark [s].
        seed: Base seed.
        date: Start time, as text.
        setup: Setup description.
    """
    good = [r for r in rows if not r.get("error")]

    def planners_of(problem: str, prefix: str) -> list[Planner]:
        planners = []
        for spec, label in constraints:
            runs = sorted(
                (r for r in good if r["problem"] == problem and r["constraint"] == spec), key=lambda r: r["run"]
            )
            n_stages = max((int(r.get("n_stages") or 0) for r in runs), default=0)
            model = next((r.get("model") for r in runs if r.get("model")), "")
            settings = [
                ("problem", "VARCHAR(128)", problem),
                ("constraint", "VARCHAR(128)", spec),
                ("model", "VARCHAR(1024)", model or "none"),
                ("time_limit", "REAL", float(time_limits[problem])),
            ]
            planners.append(Planner(prefix + label, settings, [*RUN_FIELDS, *_stage_fields(n_stages)], runs))
        return planners

    several = len(problems) > 1
    combined = [p for problem in problems for p in planners_of(problem, f"{problem}/" if several else "")]
    common = dict(total_time=total_time, seed=seed, setup=setup, date=date)
    logs = {
        "results.log": Experiment(
            name="learned-constraints" if several else problems[0],
            planners=combined,
            time_limit=max(time_limits.values()),
            properties=[("problems", "VARCHAR(1024)", ",".join(problems))],
            **common,
        )
    }
    for problem in problems:
        logs[f"ompl/{problem}.log"] = Experiment(
            name=problem,
            planners=planners_of(problem, ""),
            time_limit=time_limits[problem],
            properties=[("problems", "VARCHAR(1024)", problem)],
            **common,
        )
    return logs
