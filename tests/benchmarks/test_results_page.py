"""docs/results.md is written by the measuring scripts: sections replaced in place, with provenance."""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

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
    # planning with a learned model starts numba only to build the kernels, on a machine's first model
    planning = r"\| lc.load_for_planning\(model\) \+ LearnedConstraint, "
    assert re.search(planning + r"warm kernel cache \| [\d.]+ s \| no \| no \|", text)
    assert re.search(planning + r"empty kernel cache .* \| no \| yes \|", text)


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


def test_the_gauss_newton_step_script_writes_its_tables(tmp_path):
    arguments = ("--sizes", "30", "--repeats", "1", "--fresh-repeats", "1")
    text = _write_in_small_form("benchmarks.gauss_newton_step", *arguments, page=tmp_path / "results.md")
    assert "## The minimum-norm Gauss-Newton step over a batch" in text
    assert "| 30 | 1 | 3 |" in text and "| 30 | 5 | 8 |" in text and "| 30 | 5 | 3 |" not in text
    assert "| numba loop |" in text


def test_the_hourglass_benchmark_writes_its_table(tmp_path):
    arguments = ("--seeds", "1", "--problem", "hourglass")
    text = _write_in_small_form("benchmarks.smp_hourglass", *arguments, page=tmp_path / "results.md")
    assert "## Sequential manifold planning: the hourglass, analytic constraints" in text
    assert "| hourglass | 1/1 |" in text


needs_the_panda = pytest.mark.skipif(
    importlib.util.find_spec("gymnasium_robotics") is None,
    reason="the Panda of examples/own_robot needs gymnasium-robotics (pip install '.[example]')",
)


def _rows(text: str, pattern: str) -> list[str]:
    """The lines of ``text`` that match ``pattern`` whole."""
    return re.findall(rf"^{pattern}$", text, flags=re.MULTILINE)


@needs_the_panda
def test_the_feature_inputs_benchmark_writes_its_table(tmp_path):
    arguments = (
        "--n",
        "100",
        "--epochs",
        "1",
        "--mining-rounds",
        "0",
        "--refinement-iterations",
        "0",
        "--probes",
        "50",
    )
    text = _write_in_small_form("benchmarks.feature_inputs", *arguments, page=tmp_path / "results.md")
    assert "## ECoMaNN on site poses against joint angles" in text
    assert (
        "100 points per dataset, 1 epochs, 0 mining rounds and 0 refinement iterations, seed 0, 50 box probes." in text
    )
    assert "| dataset | input | success | median true error | training time |" in text
    cells = r" \| \d+\.\d % \| (?:\d\.\d{4}|-) \| \d+ s \|"
    for dataset, site in (
        ("plane", "ee"),
        ("orient", "ee"),
        (r"Panda pointing down \(examples/own_robot\)", "end_effector"),
    ):
        assert len(_rows(text, rf"\| {dataset} \| joint angles{cells}")) == 1, dataset
        assert len(_rows(text, rf"\| {dataset} \| site poses \({site}\){cells}")) == 1, dataset
    assert (
        "Measured by `python -m benchmarks.feature_inputs --n 100 --epochs 1 --mining-rounds 0 "
        "--refinement-iterations 0 --probes 50 --write` on " in text
    )


def test_the_exact_constraints_benchmark_writes_its_tables(tmp_path):
    arguments = ("--n", "100", "--epochs", "1", "--mining-rounds", "0", "--refinement-iterations", "0")
    arguments += ("--probes", "50", "--runs", "1", "--demo-time", "0.5", "--workers", "1")
    text = _write_in_small_form("benchmarks.exact_constraints", *arguments, page=tmp_path / "results.md")
    assert "## Learned constraints exact to OMPL's tolerance" in text
    assert "1 epochs, 0 mining rounds, 0 refinement iterations (one training at a time" in text
    assert "at 100 fresh points, drawn as the training data was" in text and "50 box probes" in text
    number = r"\d\.\de[+-]\d\d"
    for manifold in ("sphere", "torus", "circle", "plane"):  # no refinement: "-"
        pattern = (
            rf"\| {manifold} \| 100 \| \d+ s \| - \| {number} \| {number} \| {number} \| \d+\.\d % \| (?:{number}|-) \|"
        )
        assert len(_rows(text, pattern)) == 1, manifold
    assert "RRTConnect, 0.5 s; 1 runs (OMPL seeds 0-0) per space." in text
    # The analytic sphere, then the learned one: exact, passes check(), median time. A model this small
    # may make OMPL hand the learned constraint a NaN state: the run counts as raised, not as solved.
    analytic = r"\d/1 \| \d/1 \| \d+\.\d\d s"
    learned = r"\d/1(?: \(1 raised\))? \| \d/1 \| (?:\d+\.\d\d s|-)"
    for space in ("PJ", "AT", "TB"):
        assert len(_rows(text, rf"\| {space} \| {analytic} \| {learned} \|")) == 1, space
    assert (
        "Measured by `python -m benchmarks.exact_constraints --epochs 1 --mining-rounds 0 --refinement-iterations 0 "
        "--runs 1 --n 100 --probes 50 --demo-time 0.5 --workers 1 --write` on " in text
    )


@needs_the_panda
def test_the_own_robot_benchmark_writes_its_table_and_picture(tmp_path):
    repository_figure = REPO / "docs" / "figures" / "own-robot.png"
    before = repository_figure.stat().st_mtime_ns if repository_figure.exists() else None
    arguments = ("--n", "100", "--epochs", "1", "--mining-rounds", "0", "--refinement-iterations", "0")
    arguments += ("--hidden", "8", "--seeds", "1", "--plan-time", "1")
    text = _write_in_small_form("benchmarks.own_robot", *arguments, page=tmp_path / "results.md")
    assert "## Plan with your own robot (examples/own_robot)" in text
    assert 'The Franka Panda, 100 demonstrations of "gripper pointing down at 0.5 m" (uniform, exact: ' in text
    assert "(1 epochs, 0 mining rounds, 0 refinement iterations, hidden widths 8), `plan task.toml " in text
    assert "--project-endpoints --time 1` per seed." in text
    assert "| seed | solved | plan time | wall time | length | max height error | median height error |" in text
    # A model this small may not solve: seed 0 has a row either way, with the scores only if solved.
    unsolved = _rows(text, r"\| 0 \| no \| \d+\.\d s \| \d+\.\d s \| \| \| \| \| \| \| \|")
    errors = r"\d+\.\d\d mm \| \d+\.\d\d mm \| \d+\.\d\d deg \| \d+\.\d\d deg"
    solved = _rows(text, rf"\| 0 \| yes \| \d+\.\d s \| \d+\.\d s \| \d+\.\d\d \| {errors} \| \d+ \| \d\.\d{{3}} \|")
    assert len(unsolved) + len(solved) == 1
    assert ("1 of 1 solved; median plan time " in text) == bool(solved)
    assert (
        "Measured by `python -m benchmarks.own_robot --n 100 --epochs 1 --seeds 1 --mining-rounds 0 "
        "--refinement-iterations 0 --hidden 8 --plan-time 1 --write` on " in text
    )
    # The picture of seed 0 goes beside the page, not into the repository's docs/figures.
    assert (tmp_path / "figures" / "own-robot.png").stat().st_size > 10_000
    assert (repository_figure.stat().st_mtime_ns if repository_figure.exists() else None) == before


def test_the_planning_benchmark_writes_its_table_and_picture(tmp_path):
    arguments = ("--problems", "hourglass", "--constraints", "analytic", "--runs", "1", "--time", "5")
    readme = tmp_path / "README.md"
    readme.write_text("# Project\n\n<!-- results: planning -->\nold\n<!-- end: planning -->\n\n## After\n")
    arguments += ("--workers", "1", "--readme", str(readme))
    text = _write_in_small_form("benchmarks.planning", *arguments, page=tmp_path / "results.md")
    assert "## Planning benchmark: the built-in problems, analytic and learned" in text
    assert len(_rows(text, r"\| hourglass \| analytic \| [01]/1 \| .* \|")) == 1  # solved or not, one row
    assert (
        "Measured by `python -m benchmarks.planning --problems hourglass --constraints analytic --runs 1 --time 5 "
        "--workers 1 --write` on " in text
    )
    assert (tmp_path / "figures" / "planning.png").stat().st_size > 10_000
    short = readme.read_text()
    assert "old" not in short and short.endswith("<!-- end: planning -->\n\n## After\n")
    assert len(_rows(short, r"\| hourglass \| analytic \| [01]/1 \| .* s \| .* \|")) == 1


def test_the_accuracy_benchmark_writes_its_table(tmp_path):
    arguments = ("--datasets", "sphere", "plane", "--n", "100", "--epochs", "1", "--mining-rounds", "0")
    arguments += ("--refinement-iterations", "0", "--probes", "50")
    text = _write_in_small_form("benchmarks.ecomann_accuracy", *arguments, page=tmp_path / "results.md")
    assert "## ECoMaNN's accuracy on the datasets" in text
    assert "with its defaults except epochs 1, mining_rounds 0, refinement_iterations 0, one torch thread" in text
    scores = r"\d+\.\d % \| .* \| \d+ s \| 1 \|"
    assert len(_rows(text, r"\| sphere \| 100 \| 3 \| 1 \(\d\) \| coordinates \| " + scores)) == 1
    # The plane is affine in the site's position: ECoMaNN's affine h, trained in no epochs.
    affine = r"100\.0 % \| .* \| \d+ s \| 0 \|"
    assert len(_rows(text, r"\| plane \| 100 \| 3 \| 1 \(\d\) \| site poses \(ee\) \| " + affine)) == 1
    assert (
        "Measured by `python -m benchmarks.ecomann_accuracy --datasets sphere plane --n 100 --epochs 1 "
        "--mining-rounds 0 --refinement-iterations 0 --probes 50 --write` on " in text
    )


def test_the_training_scaling_benchmark_writes_its_table(tmp_path):
    arguments = ("--cases", "sphere-2000", "clifford-torus", "--scale", "0.05", "--epochs", "1", "--mining-rounds", "0")
    arguments += ("--refinement-iterations", "0", "--probes", "50")
    text = _write_in_small_form("benchmarks.training_scaling", *arguments, page=tmp_path / "results.md")
    assert "## How ECoMaNN's training grows with the data" in text
    assert "defaults except epochs 1, mining_rounds 0, refinement_iterations 0," in text
    scores = r"\d+ s \| \d+\.\d s \| 1 \| \d+\.\d % \| .* \|"
    assert len(_rows(text, r"\| sphere-2000 \| 100 \| 3 \| 1 \| " + scores)) == 1
    assert len(_rows(text, r"\| clifford-torus \| 150 \| 4 \| \d \| " + scores)) == 1
    assert (
        "`python -m benchmarks.training_scaling --cases sphere-2000 clifford-torus --scale 0.05 --epochs 1 "
        "--mining-rounds 0 --refinement-iterations 0 --probes 50 --write` on " in text
    )
