"""The same benchmark on a (local) Ray instance: ``--ray ADDRESS`` sends the runs to a cluster."""

from __future__ import annotations

import pytest

ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")

from learned_constraints_cli.benchmarking.run import BenchmarkOptions, read_results, run_benchmark  # noqa: E402


@pytest.fixture
def local_ray():
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        yield
    finally:
        ray.shutdown()


def test_a_tiny_benchmark_runs_on_local_ray(tmp_path, local_ray):
    out = tmp_path / "bench"
    options = BenchmarkOptions(
        problems=("hourglass",),
        constraints=("analytic",),
        out=out,
        runs=2,
        time_limit=1.0,
        use_ray=True,
        progress=False,
    )
    report = run_benchmark(options)
    assert report.n_ran == 2
    rows = read_results(out / "results.csv")
    assert sorted((r["run"], r["seed"]) for r in rows) == [(0, 1), (1, 2)]
    assert all(r["ompl_seed"] == r["seed"] for r in rows)  # each run in a fresh Ray worker process
    assert all(r["error"] is None for r in rows), [r["error"] for r in rows]
    assert all(r["collision_checks"] > 0 and r["stage0_time_s"] > 0 for r in rows)
    assert (out / "results.log").is_file() and (out / "summary.png").is_file()
