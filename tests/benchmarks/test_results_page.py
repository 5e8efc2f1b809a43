"""docs/results.md is written by the measuring scripts: sections replaced in place, with provenance."""

import subprocess
import sys
from pathlib import Path

from benchmarks.results_page import write_section

REPO = Path(__file__).resolve().parents[2]


def test_a_section_is_replaced_and_the_others_are_kept(tmp_path):
    page = tmp_path / "results.md"
    write_section("first", "python -m benchmarks.first", "## First\n\n| a |\n|---|\n| 1 |", page)
    write_section("second", "python -m benchmarks.second", "## Second\n\nold", page)
    write_section("first", "python -m benchmarks.first", "## First\n\n| a |\n|---|\n| 2 |", page)
    text = page.read_text()
    assert text.startswith("# Measured results")
    assert text.count("<!-- results: first -->") == 1 and "| 2 |" in text and "| 1 |" not in text
    assert "## Second\n\nold" in text and text.index("## First") < text.index("## Second")
    assert "Measured by `python -m benchmarks.first` on " in text and "commit " in text and " cores, " in text


def test_the_startup_script_writes_its_table(tmp_path):
    page = tmp_path / "results.md"
    command = [sys.executable, "-m", "benchmarks.startup", "--repeats", "1", "--write", "--page", str(page)]
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    text = page.read_text()
    assert "| learned-constraints --help |" in text and "| no |" in text  # the CLI starts without torch
    assert "| import learned_constraints; lc.ECoMaNN (torch) |" in text and "| yes |" in text


def _write_in_small_form(module: str, *arguments: str, page: Path) -> str:
    command = [sys.executable, "-m", module, *arguments, "--write", "--page", str(page)]
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return page.read_text()


def test_the_dataset_and_validity_scripts_write_their_tables(tmp_path):
    page = tmp_path / "results.md"
    text = _write_in_small_form("benchmarks.dataset_speed", "sphere", "plane", "--n", "40", page=page)
    assert "## Dataset generation" in text and "| sphere | 40 | 3, 1 |" in text and "| plane | 40 | 3, 1 |" in text
    text = _write_in_small_form("benchmarks.validity_speed", "--n", "200", "--repeats", "1", page=page)
    assert "## Dataset generation" in text  # the other section is kept
    assert "## Validity checks (6-DOF cup-carry scene)" in text and "| is_valid (single) |" in text
    assert "Measured by `python -m benchmarks.validity_speed --n 200 --repeats 1 --write`" in text


def test_the_hourglass_benchmark_writes_its_table(tmp_path):
    arguments = ("--seeds", "1", "--problem", "hourglass")
    text = _write_in_small_form("benchmarks.smp_hourglass", *arguments, page=tmp_path / "results.md")
    assert "## Sequential manifold planning: the hourglass, analytic constraints" in text
    assert "| hourglass | 1/1 |" in text
