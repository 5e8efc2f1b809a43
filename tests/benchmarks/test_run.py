"""The benchmark runner: spawned seeded runs, results kept as runs finish, resume, refused folders."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

from learned_constraints.exceptions import InvalidOption, UnknownName
from learned_constraints_cli.benchmarking.constraint_specs import check_constraint_spec, constraint_label
from learned_constraints_cli.benchmarking.registry import SCENARIOS, Scenario, get_scenario
from learned_constraints_cli.benchmarking.run import (
    BenchmarkOptions,
    Job,
    plan_jobs,
    read_results,
    run_benchmark,
    write_results,
)

TINY = {"problems": ("hourglass",), "constraints": ("analytic",), "time_limit": 1.0, "progress": False}


def test_runs_are_kept_as_they_finish_and_resume_reruns_only_the_missing(tmp_path):
    out = tmp_path / "bench"
    saved_when_reported = []

    def on_row(row):  # each run is in results.csv as soon as it finishes
        saved_when_reported.append(any(r["run"] == row["run"] for r in read_results(out / "results.csv")))

    report = run_benchmark(BenchmarkOptions(out=out, runs=2, workers=2, **TINY), on_row=on_row)
    assert report.n_ran == 2 and saved_when_reported == [True, True]
    rows = read_results(out / "results.csv")
    assert sorted((r["run"], r["seed"]) for r in rows) == [(0, 1), (1, 2)]
    for row in rows:
        assert row["error"] is None, row["error"]
        assert row["problem"] == "hourglass" and row["constraint"] == "analytic" and row["d"] == 3 and row["l"] == 1
        assert row["n_stages"] == 3 and row["stage0_time_s"] > 0 and row["collision_checks"] > 0
        assert row["projections"] > 0 and row["projection_failures"] >= 0 and "ompl==2.0.1" in row["versions"]
        assert row["ompl_seed"] == row["seed"]  # the seed took: OMPL's random numbers had not started
        if row["solved"]:
            assert 0 <= row["mean_error"] <= row["max_error"] < 1e-3 and row["path_length"] > 7.0
    for name in ("results.log", "ompl/hourglass.log", "summary.md", "summary.png", "benchmark.json"):
        assert (out / name).is_file(), name
    # Run 1 crashed (its worker died): resume keeps run 0 and runs run 1 again (forked from a
    # server that imported OMPL: the seed must still take).
    with open(out / "results.csv", newline="") as handle:
        header = next(csv.reader(handle))
    rows = [r if r["run"] == 0 else {**r, "error": "BrokenProcessPool: the worker died"} for r in rows]
    write_results(out / "results.csv", rows, header)
    again = run_benchmark(BenchmarkOptions(out=out, runs=2, resume=True, start_method="forkserver", **TINY))
    assert again.n_ran == 1
    resumed = read_results(out / "results.csv")
    assert sorted(r["run"] for r in resumed) == [0, 1] and all(r["error"] is None for r in resumed)
    assert all(r["ompl_seed"] == r["seed"] for r in resumed)
    assert next(r for r in resumed if r["run"] == 0)["wall_s"] == rows[0]["wall_s"]
    assert "| hourglass | analytic | " in (out / "summary.md").read_text()
    # Nothing left to do: no process is started.
    assert run_benchmark(BenchmarkOptions(out=out, runs=2, resume=True, **TINY)).n_ran == 0


def test_folders_holding_results_are_refused(tmp_path):
    out = tmp_path / "bench"
    out.mkdir()
    (out / "benchmark.json").write_text(json.dumps({"problems": ["hourglass-obstacles"]}))
    (out / "results.csv").write_text("problem\n")
    with pytest.raises(InvalidOption, match="already holds benchmark results; pass --resume"):
        run_benchmark(BenchmarkOptions(out=out, runs=1, **TINY))
    with pytest.raises(InvalidOption, match="holds another benchmark .*constraints, problems"):
        run_benchmark(BenchmarkOptions(out=out, runs=1, resume=True, **TINY))
    assert (out / "results.csv").read_text() == "problem\n"
    afile = tmp_path / "file"
    afile.write_text("")
    with pytest.raises(InvalidOption, match="is a file; give a folder"):
        run_benchmark(BenchmarkOptions(out=afile, runs=1, **TINY))


@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"runs": 0}, InvalidOption, "runs must be an integer >= 1"),
        ({"workers": 0}, InvalidOption, "workers must be an integer >= 1"),
        ({"time_limit": 0.0}, InvalidOption, "time limit must be > 0"),
        ({"problems": ()}, InvalidOption, "at least one --problem"),
        ({"constraints": ()}, InvalidOption, "at least one --constraint"),
        ({"constraints": ("analytic", "analytic")}, InvalidOption, "given twice"),
        ({"constraints": ("a/m.npz", "b/m.npz")}, InvalidOption, "share a name"),
        ({"seed": 0}, InvalidOption, "seed must be an integer >= 1"),
        ({"start_method": "fork"}, UnknownName, "Unknown start method 'fork'. Available: forkserver, spawn"),
    ],
)
def test_bad_options_are_refused(tmp_path, options, error, match):
    with pytest.raises(error, match=match):
        BenchmarkOptions(**{"problems": ("hourglass",), "constraints": ("analytic",), "out": tmp_path, **options})


def test_unknown_problem_and_constraint_are_refused_before_anything_is_written(tmp_path):
    with pytest.raises(UnknownName, match="Unknown problem 'nowhere'. Available: .*hourglass"):
        run_benchmark(BenchmarkOptions(out=tmp_path / "a", problems=("nowhere",), constraints=("analytic",)))
    with pytest.raises(InvalidOption, match="Unknown constraint 'gp': give analytic, ecomann, vae or the path"):
        run_benchmark(BenchmarkOptions(out=tmp_path / "b", problems=("hourglass",), constraints=("gp",)))
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_scenarios_and_jobs(tmp_path):
    assert get_scenario("hourglass").dataset == "sphere"  # the problem's own dataset
    assert SCENARIOS["hourglass"].runs == 20
    with pytest.raises(InvalidOption, match="runs must be >= 1"):
        Scenario("x", runs=0)
    model = tmp_path / "sphere-model.npz"
    model.write_bytes(b"")
    check_constraint_spec(str(model))
    assert constraint_label(str(model)) == "sphere-model" and constraint_label("vae") == "vae"
    options = BenchmarkOptions(
        problems=("hourglass",), constraints=("analytic", str(model)), out=tmp_path, runs=3, seed=5
    )
    jobs = plan_jobs(
        options, [get_scenario("hourglass")], {("hourglass", "analytic"): None, ("hourglass", str(model)): str(model)}
    )
    assert len(jobs) == 6 and all(isinstance(j, Job) for j in jobs)
    # Run r of every constraint shares seed 5 + r; the runs of one constraint have distinct seeds.
    assert [(j.label, j.seed) for j in jobs[:4]] == [
        ("analytic", 5),
        ("sphere-model", 5),
        ("analytic", 6),
        ("sphere-model", 6),
    ]
    assert len({j.seed for j in jobs if j.label == "analytic"}) == 3


@pytest.mark.parametrize("problem_name", ["hourglass", "cup-carry"])
def test_projection_counter_counts_each_projection_once(problem_name):
    import numpy as np

    from learned_constraints_cli.benchmarking.jobs import _ProjectionCounter
    from problems.registry import get_problem

    problem = get_problem(problem_name)
    manifold = problem.manifolds[0]  # hourglass: OMPL's C++ Newton; cup-carry: its own project()
    counter = _ProjectionCounter(manifold)
    counter.install()
    x = np.array(problem.start, dtype=np.float64) + 0.05
    assert manifold.project(x) is True
    assert (counter.calls, counter.failures) == (1, 0)
    assert manifold.error(x[None])[0] < 1e-3
    manifold.setMaxIterations(1)
    far = np.array(problem.start, dtype=np.float64) + 0.5
    assert manifold.project(far) is False
    assert (counter.calls, counter.failures) == (2, 1)


def test_cached_models_are_named_by_their_training_settings():
    from learned_constraints import VAE, ECoMaNN
    from learned_constraints_cli.benchmarking.learned_models import _settings_hash

    reference = _settings_hash(ECoMaNN(seed=0))
    assert _settings_hash(ECoMaNN(seed=0, progress=False)) == reference  # the progress bar trains nothing
    assert _settings_hash(ECoMaNN(seed=1)) != reference
    assert _settings_hash(ECoMaNN(seed=0, hidden_sizes=(8, 8))) != reference
    assert _settings_hash(VAE(2, seed=0)) != _settings_hash(VAE(2, seed=0, beta=0.01))


def test_the_source_hash_follows_every_edit_of_the_library(tmp_path):
    from learned_constraints_cli.benchmarking.learned_models import _source_hash

    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("WEIGHT = 1.0\n")
    (tmp_path / "sub" / "b.py").write_text("x = 1\n")
    reference = _source_hash(tmp_path)
    assert _source_hash(tmp_path) == reference
    (tmp_path / "a.py").write_text("WEIGHT = 3.0\n")  # a default changed in the code
    assert _source_hash(tmp_path) != reference


def test_a_robot_scenarios_ecomann_sees_its_datasets_sites_and_keeps_one_name():
    import numpy as np

    from learned_constraints_cli.benchmarking.learned_models import _estimator, _settings_hash

    scenario = get_scenario("handover")
    q = np.zeros((10, 8))
    estimator = _estimator("ecomann", q, scenario, 5, progress=False)
    assert estimator.features.site_names == ("ee", "tray")
    # The features' hash is their content, not where they sit in memory: a second process names it alike.
    assert _settings_hash(_estimator("ecomann", q, scenario, 5, progress=False)) == _settings_hash(estimator)
    assert _estimator("ecomann", np.zeros((10, 3)), get_scenario("hourglass"), 1, progress=False).features is None


def test_a_benchmark_of_analytic_manifolds_plans_without_torch(tmp_path):
    """Its spawned workers import the runner's modules: training (and torch) only for a learned kind."""
    code = (
        "import sys\n"
        "from learned_constraints_cli.benchmarking.jobs import run_job\n"
        "from learned_constraints_cli.benchmarking.registry import get_scenario\n"
        "from learned_constraints_cli.benchmarking.run import BenchmarkOptions, plan_jobs\n"
        f"options = BenchmarkOptions(**{TINY!r}, out={str(tmp_path)!r}, runs=1)\n"
        "jobs = plan_jobs(options, [get_scenario('hourglass')], {('hourglass', 'analytic'): None})\n"
        "row = run_job(jobs[0])\n"
        "print(row['solved'] in (True, False), 'torch' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "False"]
