"""The learned model a benchmark plans with: a given checkpoint, or one trained once and cached.

``--constraint ecomann`` / ``vae`` without a model: generate the scenario's dataset, train the
model with the learnable stage's co-dimension, and cache it under ``cache_dir`` with a name
built from the kind, the dataset and the hash of the training points. Every run (in every worker
process) then loads that same file, so all runs plan on one model. On a robot's dataset ECoMaNN
sees the poses of the dataset's sites (:func:`problems.datasets.site_features`).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import torch

import learned_constraints
from learned_constraints.data_files import data_hash
from learned_constraints.ecomann.estimator import ECoMaNN
from learned_constraints.exceptions import InvalidOption
from learned_constraints.kinematic_features import KinematicFeatures
from learned_constraints.vae.estimator import VAE
from problems.datasets import generate_dataset, site_features
from problems.registry import get_problem

from .constraint_specs import LEARNED_KINDS
from .registry import Scenario

PLANNING_VAE_HIDDEN_SIZES = (64, 64, 64)
"""The widths of the VAE a benchmark trains."""


def _estimator(kind: str, q, scenario: Scenario, codim: int, progress: bool):
    """The unfitted model that ``kind`` trains on the scenario's points q (N, d)."""
    if kind == "ecomann":
        features = site_features(scenario.dataset)
        return ECoMaNN(codim=codim, features=features, seed=scenario.training_seed, progress=progress)
    # Not the paper's presets: their small networks with a fixed decoder variance decode too far from
    # the truth to plan on (the sphere preset a median 0.115 off). Narrower layers than the VAE's
    # default (128, 128, 128): the constraint evaluates the encoder and two decoder passes per call.
    return VAE(
        latent_dim=q.shape[1] - codim,
        hidden_sizes=PLANNING_VAE_HIDDEN_SIZES,
        seed=scenario.training_seed,
        progress=progress,
    )


def _settings_hash(estimator) -> str:
    """Hash of the estimator's settings and of the library's source: new defaults mean a new model.

    The settings alone miss defaults that live in the code (``loss_weights=None`` stands for
    whatever the library's default weights are), so every ``.py`` file of the package counts.
    """
    settings = {name: value for name, value in vars(estimator).items() if name != "progress"}
    text = json.dumps(
        [type(estimator).__name__, settings, _source_hash(Path(learned_constraints.__file__).parent)],
        sort_keys=True,
        default=_setting_text,
    )
    return hashlib.sha256(text.encode()).hexdigest()


def _setting_text(value) -> str:
    """A text that stands for a setting JSON cannot hold, the same in every process.

    Kinematic features stand for their names and the hashes of their chain arrays (their default
    ``repr`` holds a memory address); anything else for its ``repr``.
    """
    if isinstance(value, KinematicFeatures):
        meta, arrays = value.to_checkpoint()
        return json.dumps([meta, {name: data_hash(array) for name, array in arrays.items()}], sort_keys=True)
    return repr(value)


def _source_hash(package: Path) -> str:
    """SHA-256 over the relative paths and bytes of every ``.py`` file under ``package``."""
    digest = hashlib.sha256()
    for source in sorted(package.rglob("*.py")):
        digest.update(source.relative_to(package).as_posix().encode())
        digest.update(source.read_bytes())
    return digest.hexdigest()


def cached_model_path(kind: str, scenario: Scenario, cache_dir: str | os.PathLike, progress: bool = True) -> Path:
    """The checkpoint of a ``kind`` model for ``scenario``: trained and saved on first use.

    Args:
        kind: ``ecomann`` or ``vae``.
        scenario: Names the problem (for d and l) and the dataset, its size and seed.
        cache_dir: Folder of cached models (created if missing).
        progress: Show the dataset and training progress bars.

    Returns:
        Path of the ``.npz`` checkpoint, ``<kind>-<dataset>-n<N>-s<seed>-<data hash>-<settings hash>.npz``.
    """
    if kind not in LEARNED_KINDS:
        raise InvalidOption(f"Can only train {' or '.join(LEARNED_KINDS)} models, got '{kind}'.")
    problem = get_problem(scenario.problem)
    codim = problem.manifolds[problem.learnable].codim
    # The hashes of the data and of the training settings name the model, so a changed generator,
    # size, default or library version retrains.
    q, _ = generate_dataset(scenario.dataset, scenario.training_points, seed=scenario.training_seed, progress=progress)
    estimator = _estimator(kind, q, scenario, codim, progress)
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    name = f"{kind}-{scenario.dataset}-n{len(q)}-s{scenario.training_seed}"
    path = cache_dir / f"{name}-{data_hash(q)[:12]}-{_settings_hash(estimator)[:8]}.npz"
    if not path.is_file():
        torch.set_num_threads(1)
        estimator.fit(q)
        estimator.save(path)
    return path
