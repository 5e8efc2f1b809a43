"""The sphere with a narrow passage (OMPL's constrained-planning demo), shared by the speed benchmarks.

Start (0, 0, -1), goal (0, 0, 1) on the unit sphere; the band |z| < 0.1 is blocked except the gap
|atan2(y, x)| < 0.15; bounds +-2. Also the learned sphere those benchmarks plan with, trained once
and cached.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import learned_constraints as lc

BOUND = 2.0
BAND_HALF_WIDTH = 0.1
GAP_HALF_ANGLE = 0.15  # [rad]


def is_state_valid(state) -> bool:
    """Free unless in the band |z| < 0.1 outside the gap |atan2(y, x)| < 0.15."""
    if abs(state[2]) >= BAND_HALF_WIDTH:
        return True
    return bool(abs(np.arctan2(state[1], state[0])) < GAP_HALF_ANGLE)


def cached_learned_sphere(path: Path, n_train: int, seed: int, progress: bool, **ecomann_options):
    """The ECoMaNN of the unit sphere at ``path``, trained on ``n_train`` uniform points and saved on first use."""
    if path.is_file():
        print(f"learned sphere: {path} (cached)")
        return lc.load(path)
    points = np.random.default_rng(seed).standard_normal((n_train, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    started = time.perf_counter()
    model = lc.ECoMaNN(progress=progress, seed=seed, **ecomann_options).fit(points)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    print(
        f"learned sphere: ECoMaNN trained on {n_train} points in {time.perf_counter() - started:.0f} s, saved to {path}"
    )
    return model
