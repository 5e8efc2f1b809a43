"""``learned-constraints benchmark``: outputs, exit statuses and one-line errors."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from learned_constraints_cli.cli import main


def test_benchmark_writes_every_output_from_any_folder(tmp_path):
    # Run from outside the repository: the command finds the repo's benchmarks/ folder itself.
    completed = subprocess.run(
        [
            sys.executable,
            "-m",
            "learned_constraints",
            "benchmark",
            "--problem",
            "hourglass",
            "--constraint",
            "analytic",
            "--runs",
            "1",
            "--time",
            "1",
            "--out",
            "out",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert completed.returncode == 0, completed.stderr
    assert "1 runs (1 run now, 0 resumed)" in completed.stdout
    assert "| hourglass | analytic |" in completed.stdout
    out = tmp_path / "out"
    for name in ("results.csv", "results.log", "summary.md", "summary.png", "benchmark.json", "ompl/hourglass.log"):
        assert (out / name).is_file(), name
    assert (out / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "benchmark.json").read_text())["problems"] == ["hourglass"]
    statistics = Path(sys.executable).with_name("ompl_benchmark_statistics")
    db = tmp_path / "x.db"
    done = subprocess.run([str(statistics), str(out / "results.log"), "-d", str(db)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with sqlite3.connect(db) as connection:
        assert connection.execute("SELECT COUNT(*) FROM runs").fetchone() == (1,)


def test_a_bad_problem_exits_2_with_one_line_in_a_fresh_process(tmp_path):
    completed = subprocess.run(
        [
            sys.executable,
            "-m",
            "learned_constraints",
            "benchmark",
            "--problem",
            "nowhere",
            "--constraint",
            "analytic",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
    )
    assert completed.returncode == 2
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and "Unknown problem 'nowhere'. Available: " in lines[0], completed.stderr
    assert not (tmp_path / "o").exists()


def _status(argv: list[str]) -> int:
    """The exit status of the command line (argparse exits, the commands return)."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return int(exit_.code)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--problem", "hourglass", "--constraint", "gp"], "Unknown constraint 'gp'"),
        (["--problem", "hourglass", "--constraint", "analytic", "--runs", "0"], "runs must be an integer >= 1"),
        (["--problem", "hourglass", "--constraint", "analytic", "--workers", "0"], "workers must be an integer >= 1"),
        (["--problem", "hourglass", "--constraint", "analytic", "--time", "-1"], "time limit must be > 0"),
        (["--problem", "hourglass", "--constraint", "analytic", "--runs", "two"], "invalid int value"),
        (["--constraint", "analytic"], "the following arguments are required: --problem"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, args, message):
    assert _status(["benchmark", *args, "--out", str(tmp_path / "o")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines
    assert not (tmp_path / "o").exists()


def test_a_folder_with_another_benchmark_exits_2(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "benchmark.json").write_text(json.dumps({"problems": ["hourglass-obstacles"], "constraints": ["vae"]}))
    (out / "results.csv").write_text("problem\n")
    args = ["benchmark", "--problem", "hourglass", "--constraint", "analytic", "--out", str(out)]
    assert main(args) == 2
    assert "already holds benchmark results; pass --resume" in capsys.readouterr().err
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds another benchmark" in err[0] and "choose a new --out folder" in err[0]
    assert (out / "results.csv").read_text() == "problem\n"
