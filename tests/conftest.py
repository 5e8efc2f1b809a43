"""Suite-wide set-up: one BLAS and torch thread per test process, and the models several files share.

``make test`` runs two pytest-xdist workers on two cores. With OpenBLAS's default of one thread per
core, each worker's small linear algebra (scikit-learn's 2 x 2 ``solve_triangular`` in
``GaussianMixture``, for one) waits on a thread that the other worker keeps busy: a 2 x 2 solve
measured 16 ms instead of 0.04 ms, and one latent-mixture test 178 s instead of 10 s. The variables
are set for the subprocesses the tests start too (the command line, the benchmarks); a value already
in the environment is kept.
"""

from __future__ import annotations

import os

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
for _name in THREAD_VARIABLES:
    os.environ.setdefault(_name, "1")

# ruff: noqa: E402  (the imports below come after the variables: a BLAS loaded from here on reads them)
import pickle
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import threadpoolctl
import torch
from filelock import FileLock  # a dependency of torch

import learned_constraints as lc

threadpoolctl.threadpool_limits(int(os.environ["OPENBLAS_NUM_THREADS"]))  # numpy may be loaded already
torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))


def unit_sphere_points(n: int, seed: int) -> np.ndarray:
    """``n`` points on the unit sphere, shape (n, 3), as the tests draw them (normal draws, normalised)."""
    points = np.random.default_rng(seed).normal(size=(n, 3))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


def _train_sphere_ecomann() -> lc.ECoMaNN:
    return lc.ECoMaNN(refinement_iterations=0, epochs=3, progress=False, seed=0).fit(unit_sphere_points(2000, 0))


def _train_cap_ecomann() -> lc.ECoMaNN:
    """Taught only the cap z > 0.3 of the unit sphere: beyond it h is an extrapolation."""
    points = unit_sphere_points(4000, 0)
    cap = points[points[:, 2] > 0.3]
    return lc.ECoMaNN(codim=1, epochs=3, refinement_iterations=5, progress=False, seed=0).fit(cap)


SHARED_MODELS: dict[str, Callable[[], object]] = {
    "sphere_ecomann": _train_sphere_ecomann,
    "cap_ecomann": _train_cap_ecomann,
}
"""Models that several test files train with the same data and parameters, each trained once per run."""


@pytest.fixture(scope="session")
def shared_model(tmp_path_factory) -> Callable[[str], object]:
    """``shared_model(name)``: a fresh copy of the fitted model ``SHARED_MODELS[name]``.

    The first process to ask trains it and pickles it (the whole fitted object) into the folder that
    all pytest-xdist workers of this run share, under a file lock, so that the other worker waits
    and loads it instead of training it again. Every caller, the trainer included, gets an unpickled
    copy of its own: no test sees another's changes, and all see the same object.
    """
    base = tmp_path_factory.getbasetemp()
    folder = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared_models"
    folder.mkdir(exist_ok=True)

    def load(name: str) -> object:
        path: Path = folder / f"{name}.pickle"
        with FileLock(str(path) + ".lock"):
            if not path.is_file():
                data = pickle.dumps(SHARED_MODELS[name]())
                path.with_suffix(".partial").write_bytes(data)
                path.with_suffix(".partial").replace(path)
        return pickle.loads(path.read_bytes())

    return load
