"""Summaries of benchmark rows: a Markdown table (``summary.md``) and a picture (``summary.png``).

Per problem and constraint: success rate, planning time, path length and the ground-truth
constraint error along the path (its largest value per run), over the solved runs.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from learned_constraints.atomic_files import atomic_write


def _values(rows: Sequence[Mapping], key: str, solved_only: bool = True) -> np.ndarray:
    picked = [r.get(key) for r in rows if (r.get("solved") or not solved_only)]
    return np.array([float(v) for v in picked if v is not None and v != ""], dtype=np.float64)


def _median(values: np.ndarray) -> float:
    return float(np.median(values)) if len(values) else float("nan")


def summary_table(rows: Sequence[Mapping], problems: Sequence[str], labels: Sequence[str]) -> list[dict]:
    """One summary entry per (problem, constraint label) that has runs.

    Each holds ``problem, constraint, runs, solved, success, time_median, time_mean, length_median,
    max_error_median, max_error_worst, mean_error_median, collision_checks_median,
    projection_failures_mean, errors`` (crashed runs); times [s], medians over solved runs.
    """
    entries = []
    for problem in problems:
        for label in labels:
            runs = [r for r in rows if r["problem"] == problem and r.get("label") == label]
            if not runs:
                continue
            good = [r for r in runs if not r.get("error")]
            n_solved = sum(bool(r.get("solved")) for r in good)
            times = _values(good, "time_s")
            max_errors = _values(good, "max_error")
            entries.append(
                {
                    "problem": problem,
                    "constraint": label,
                    "runs": len(good),
                    "solved": n_solved,
                    "success": n_solved / len(good) if good else float("nan"),
                    "time_median": _median(times),
                    "time_mean": float(times.mean()) if len(times) else float("nan"),
                    "length_median": _median(_values(good, "path_length")),
                    "max_error_median": _median(max_errors),
                    "max_error_worst": float(max_errors.max()) if len(max_errors) else float("nan"),
                    "mean_error_median": _median(_values(good, "mean_error")),
                    "collision_checks_median": _median(_values(good, "collision_checks", solved_only=False)),
                    "projection_failures_mean": float(np.mean(_values(good, "projection_failures", solved_only=False)))
                    if len(_values(good, "projection_failures", solved_only=False))
                    else float("nan"),
                    "errors": len(runs) - len(good),
                }
            )
    return entries


def _fmt(value: float, spec: str) -> str:
    return "–" if not np.isfinite(value) else format(value, spec)


def format_markdown(entries: Sequence[Mapping]) -> str:
    """The summary entries as a Markdown table."""
    header = (
        "| problem | constraint | solved | time [s] median (mean) | path length median | "
        "max error median (worst) | mean error median | collision checks median | projection failures mean |"
    )
    lines = [header, "|" + "---|" * 9]
    for e in entries:
        crashed = f", {e['errors']} crashed" if e["errors"] else ""
        lines.append(
            f"| {e['problem']} | {e['constraint']} | {e['solved']}/{e['runs']}{crashed} | "
            f"{_fmt(e['time_median'], '.2f')} ({_fmt(e['time_mean'], '.2f')}) | {_fmt(e['length_median'], '.3f')} | "
            f"{_fmt(e['max_error_median'], '.1e')} ({_fmt(e['max_error_worst'], '.1e')}) | "
            f"{_fmt(e['mean_error_median'], '.1e')} | {_fmt(e['collision_checks_median'], '.0f')} | "
            f"{_fmt(e['projection_failures_mean'], '.1f')} |"
        )
    notes = (
        "\nTimes, path lengths and errors over solved runs. Error: ground-truth ||h|| of each interpolated "
        "path point on its own stage's manifold; per run its largest (max) and average (mean) value.\n"
    )
    return "\n".join(lines) + "\n" + notes


def plot_summary(
    path: str | os.PathLike, rows: Sequence[Mapping], problems: Sequence[str], labels: Sequence[str]
) -> None:
    """Success rate, planning time and largest constraint error per problem and constraint (a PNG)."""
    entries = summary_table(rows, problems, labels)
    figure = Figure(figsize=(14, 4.2))  # no pyplot, no backend to choose
    axes = figure.subplots(1, 3)
    width = 0.8 / max(len(labels), 1)
    colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, label in enumerate(labels):
        positions = np.arange(len(problems)) + (j - (len(labels) - 1) / 2) * width
        color = colors[j % len(colors)]
        success = [
            next((e["success"] for e in entries if e["problem"] == p and e["constraint"] == label), np.nan)
            for p in problems
        ]
        axes[0].bar(positions, success, width, label=label, color=color)
        for i, problem in enumerate(problems):
            runs = [r for r in rows if r["problem"] == problem and r.get("label") == label and not r.get("error")]
            for ax, key in ((axes[1], "time_s"), (axes[2], "max_error")):
                values = _values(runs, key)
                if len(values):
                    ax.boxplot(
                        values,
                        positions=[positions[i]],
                        widths=width * 0.8,
                        patch_artist=True,
                        boxprops={"facecolor": color, "alpha": 0.6},
                        medianprops={"color": "black"},
                        showfliers=True,
                        manage_ticks=False,
                    )
    titles = ("success rate", "planning time [s] (solved runs)", "max ground-truth ||h|| along path (solved runs)")
    for ax, title in zip(axes, titles):
        ax.set_title(title, fontsize=10)
        ax.set_xticks(np.arange(len(problems)), problems, rotation=15, fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylim(0, 1.05)
    axes[0].legend(fontsize=8)
    if any(len(_values([r], "max_error")) and float(r["max_error"]) > 0 for r in rows):
        axes[2].set_yscale("log")
    figure.tight_layout()
    with atomic_write(path, "wb") as handle:
        figure.savefig(handle, format="png", dpi=110)


def write_summary(
    out: str | os.PathLike, rows: Sequence[Mapping], problems: Sequence[str], labels: Sequence[str], note: str = ""
) -> None:
    """Write ``out/summary.md`` (``note`` first, e.g. how and where it was measured) and ``out/summary.png``."""
    out = Path(out)
    with atomic_write(out / "summary.md", "w") as handle:
        handle.write((note.rstrip() + "\n\n" if note else "") + format_markdown(summary_table(rows, problems, labels)))
    plot_summary(out / "summary.png", rows, problems, labels)
