"""The results folder: ``results.csv`` (a row per run, rewritten atomically) and ``benchmark.json``.

``benchmark.json`` records what the folder benchmarks (problems, constraints, time limits, seed,
training data); a folder holding another benchmark is refused, the same one is resumed.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence
from pathlib import Path

from learned_constraints.atomic_files import atomic_write
from learned_constraints.exceptions import InvalidOption

CONFIG_FILE = "benchmark.json"
RESULTS_FILE = "results.csv"
BASE_COLUMNS = (
    "problem",
    "constraint",
    "label",
    "run",
    "seed",
    "solved",
    "time_s",
    "wall_s",
    "path_length",
    "ompl_seed",
    "max_error",
    "mean_error",
    "projections",
    "projection_failures",
    "learned_projection_failures",
    "collision_checks",
    "hit_time_cap",
    "failed_stage",
    "n_stages",
    "d",
    "l",
    "model",
    "error",
    "versions",
)
"""CSV columns before the per-stage ones (``stage<i>_time_s``, ``stage<i>_path_length``)."""


def result_columns(max_stages: int) -> list[str]:
    stages = [f"stage{i}_{what}" for i in range(max_stages) for what in ("time_s", "path_length")]
    return [*BASE_COLUMNS, *stages]


TEXT_COLUMNS = frozenset({"problem", "constraint", "label", "failed_stage", "model", "error", "versions"})


def _parse(column: str, value: str):
    if value == "":
        return None
    if column in TEXT_COLUMNS:
        return value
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
        return [{k: _parse(k, v) for k, v in row.items()} for row in csv.DictReader(handle)]


def write_results(path: str | os.PathLike, rows: Sequence[dict], columns: Sequence[str]) -> None:
    """Write ``rows`` to a CSV with ``columns`` (atomically; missing values as empty cells)."""

    ordered = sorted(rows, key=lambda r: (str(r["problem"]), str(r["constraint"]), int(r["run"])))
    with atomic_write(path, "w") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        for row in ordered:
            writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in columns})


def prepare_folder(out: str | os.PathLike, config: dict, resume: bool) -> list[dict]:
    """Check ``out`` against ``config``; return the finished rows to keep (resume) or [].

    Raises:
        InvalidOption: ``out`` is a file, holds results without ``resume``, or holds another benchmark.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidOption(f"--out '{out}' is a file; give a folder.")
    config_path, results_path = out / CONFIG_FILE, out / RESULTS_FILE
    existing = config_path.is_file() or results_path.is_file()
    if existing and not resume:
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
