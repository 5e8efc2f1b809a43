"""Where runs execute: a local pool of fresh processes, or a Ray cluster.

Both start a new process per run (``max_tasks_per_child=1`` / ``max_calls=1``): OMPL's random
numbers can be seeded only before their first use in a process, and forked copies of a process
that used them would share one stream (OMPL's ``RNG::setSeed`` warns and has no effect after
the first draw).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import asdict
from pathlib import Path

from learned_constraints.exceptions import InvalidOption

from . import jobs as jobs_module
from .jobs import Job, failed_row, run_job

START_METHODS = ("spawn", "forkserver")
FORKSERVER_PRELOAD = [
    "learned_constraints_cli.benchmarking.jobs",
    "planners",
    "problems.registry",
    "problems.hourglass",
    "learned_constraints.constraint.learned_constraint",
    "learned_constraints.ecomann.estimator",
    "learned_constraints.vae.estimator",
]
"""Modules the fork server imports once (importing OMPL does not start its random numbers)."""


def run_local(jobs: Sequence[Job], workers: int, start_method: str = "spawn") -> Iterable[tuple[Job, dict]]:
    """Run ``jobs`` in a local pool, a fresh ``start_method`` process per job; yields (job, row) as each ends.

    A job that raises, or whose process dies, yields a :func:`~learned_constraints_cli.benchmarking.jobs.failed_row`.
    """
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
                    yield job, failed_row(job, error)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def run_ray(jobs: Sequence[Job], address: str | None) -> Iterable[tuple[Job, dict]]:
    """Run ``jobs`` as Ray tasks (the Ray of this process, else ``ray.init(address)``); yields (job, row).

    Model files travel inside the jobs, so the cluster's nodes need not share a file system.

    Raises:
        InvalidOption: Ray is not installed.
    """
    try:  # deferred: Ray is an optional extra (learned-constraints[ray])
        import ray
    except ImportError:
        raise InvalidOption(
            "--ray needs Ray, which is not installed: pip install 'learned-constraints[ray]'."
        ) from None
    if not ray.is_initialized():
        ray.init(address=None if address in (None, "local") else address, log_to_driver=False)
    from ray import cloudpickle

    # A fresh worker process per run (max_calls=1), so that each run seeds OMPL. The jobs module
    # travels by value, so that workers with another version of this package run this one's jobs.
    cloudpickle.register_pickle_by_value(jobs_module)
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
            yield job, failed_row(job, error)
