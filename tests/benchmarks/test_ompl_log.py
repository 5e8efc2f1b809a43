"""The OMPL benchmark log: OMPL's own ompl_benchmark_statistics must read every run of it."""

from __future__ import annotations

import math
import sqlite3
import subprocess
import sys

import pytest

from learned_constraints.exceptions import InvalidOption
from learned_constraints_cli.benchmarking.ompl_log import (
    Experiment,
    Planner,
    RunField,
    benchmark_experiments,
    format_log,
    write_log,
)

FIELDS = [
    RunField("seed", "INTEGER", "seed"),
    RunField("solved", "BOOLEAN", "solved"),
    RunField("time", "REAL", "time_s"),
    RunField("path length", "REAL", "path_length"),
    RunField("max constraint error", "REAL", "max_error"),
]


def _row(problem: str, constraint: str, run: int, solved: bool) -> dict:
    return {
        "problem": problem,
        "constraint": constraint,
        "label": constraint,
        "run": run,
        "seed": 10 + run,
        "solved": solved,
        "time_s": 0.5 + run,
        "path_length": 7.5 + run if solved else float("nan"),
        "max_error": 1e-5 * (run + 1) if solved else None,
        "n_stages": 3,
        "stage0_time_s": 0.1,
        "stage1_time_s": 0.2,
        "stage2_time_s": 0.3,
        "stage0_path_length": 1.0,
        "stage1_path_length": 2.0,
        "stage2_path_length": float("nan"),
        "collision_checks": 100 * run,
        "model": "",
    }


def _statistics(log, database) -> None:
    completed = subprocess.run(
        [sys.executable, "-m", "ompl.ompl_benchmark_statistics", str(log), "-d", str(database)],
        capture_output=True,
        text=True,
    )
    assert completed.returncode == 0, completed.stderr


def test_ompl_benchmark_statistics_reads_every_run(tmp_path):
    planners = [
        Planner("analytic", [("time_limit", "REAL", 5.0)], FIELDS, [_row("p", "analytic", r, True) for r in range(3)]),
        Planner(
            "ecomann",
            [("model", "VARCHAR(128)", "m.npz")],
            FIELDS,
            [_row("p", "ecomann", 0, True), _row("p", "ecomann", 1, False)],
        ),
    ]
    experiment = Experiment(
        "hourglass",
        planners,
        time_limit=5.0,
        total_time=12.5,
        seed=3,
        setup="line one\n|>>> tricky",
        properties=[("problems", "VARCHAR(64)", "hourglass")],
        date="2026-01-01 00:00:00 UTC",
    )
    log = tmp_path / "results.log"
    write_log(log, experiment)
    database = tmp_path / "x.db"
    _statistics(log, database)
    with sqlite3.connect(database) as db:
        runs = db.execute(
            "SELECT plannerConfigs.name, seed, solved, time, path_length, max_constraint_error FROM runs "
            "JOIN plannerConfigs ON plannerConfigs.id = runs.plannerid ORDER BY runs.id"
        ).fetchall()
        experiments = db.execute(
            "SELECT name, totaltime, timelimit, runcount, seed, setup, problems FROM experiments"
        ).fetchall()
        views = [name for (name,) in db.execute("SELECT name FROM sqlite_master WHERE type='view'")]
    assert [r[:3] for r in runs] == [
        ("analytic", 10, 1),
        ("analytic", 11, 1),
        ("analytic", 12, 1),
        ("ecomann", 10, 1),
        ("ecomann", 11, 0),
    ]
    assert runs[1][3:] == pytest.approx((1.5, 8.5, 2e-5))
    assert runs[4][4] is None and runs[4][5] is None  # nan and missing become NULL
    name, total, limit, count, seed, setup, problems = experiments[0]
    assert (name, total, limit, count, seed, problems) == ("hourglass", 12.5, 5.0, 3, "3", "hourglass")
    assert "line one" in setup and "tricky" in setup
    assert "bestPlannerConfigs" in views


def test_benchmark_experiments_combined_and_per_problem(tmp_path):
    rows = [
        _row(p, c, r, r != 1)
        for p in ("hourglass", "hourglass-obstacles")
        for c in ("analytic", "vae")
        for r in range(2)
    ]
    rows.append({**_row("hourglass", "vae", 2, False), "error": "RuntimeError: crashed"})
    logs = benchmark_experiments(
        rows,
        ["hourglass", "hourglass-obstacles"],
        [("analytic", "analytic"), ("vae", "vae")],
        {"hourglass": 5.0, "hourglass-obstacles": 6.0},
        30.0,
        0,
        "today",
        "setup",
    )
    assert sorted(logs) == ["ompl/hourglass-obstacles.log", "ompl/hourglass.log", "results.log"]
    (tmp_path / "ompl").mkdir()
    for name, experiment in logs.items():
        write_log(tmp_path / name, experiment)
    _statistics(tmp_path / "results.log", tmp_path / "all.db")
    with sqlite3.connect(tmp_path / "all.db") as db:
        counts = dict(
            db.execute(
                "SELECT plannerConfigs.name, COUNT(*) FROM runs JOIN plannerConfigs "
                "ON plannerConfigs.id = runs.plannerid GROUP BY plannerConfigs.name"
            )
        )
        stage = db.execute("SELECT stage2_time, stage2_path_length FROM runs LIMIT 1").fetchone()
    assert counts == {
        "hourglass/analytic": 2,
        "hourglass/vae": 2,
        "hourglass-obstacles/analytic": 2,
        "hourglass-obstacles/vae": 2,
    }  # the crashed run is left out
    assert stage == (0.3, None)
    _statistics(tmp_path / "ompl" / "hourglass-obstacles.log", tmp_path / "one.db")
    with sqlite3.connect(tmp_path / "one.db") as db:
        names = sorted(n for (n,) in db.execute("SELECT name FROM plannerConfigs"))
        (limit,) = db.execute("SELECT timelimit FROM experiments").fetchone()
    assert names == ["analytic", "vae"] and limit == 6.0


def test_values_are_formatted_as_the_parser_expects():
    text = format_log(Experiment("e", [Planner("p", [], FIELDS, [_row("p", "p", 0, False)])], 1.0, 1.0, 0, ""))
    run_line = text.split("1 runs\n")[1].split("\n")[0]
    assert run_line == "10; 0; 0.5; nan; ; "
    assert math.isnan(float(run_line.split("; ")[3]))


@pytest.mark.parametrize(
    ("experiment", "match"),
    [
        (Experiment("two words", [], 1.0, 1.0, 0, ""), "experiment name must be one word"),
        (
            Experiment("e", [Planner("p", [], [RunField("x", "VARCHAR(8)", "x")], [{"x": "a; b"}])], 1.0, 1.0, 0, ""),
            "may not contain",
        ),
        (Experiment("e", [Planner("", [], [], [])], 1.0, 1.0, 0, ""), "planner name must be one non-empty line"),
    ],
)
def test_unwritable_logs_are_refused(tmp_path, experiment, match):
    with pytest.raises(InvalidOption, match=match):
        write_log(tmp_path / "x.log", experiment)
    assert not (tmp_path / "x.log").exists()
