"""The level-set picture of a learned 3-D constraint."""

import numpy as np
import pytest

import learned_constraints as lc
from learned_constraints.level_set_plot import plot_level_sets


@pytest.fixture(scope="module")
def tiny_sphere_model():
    X = np.random.default_rng(0).normal(size=(400, 3))
    X /= np.linalg.norm(X, axis=1, keepdims=True)
    return lc.ECoMaNN(refinement_iterations=0, epochs=2, seed=0, progress=False).fit(X), X


def test_writes_a_png(tmp_path, tiny_sphere_model):
    model, X = tiny_sphere_model
    out = tmp_path / "levels.png"
    plot_level_sets(model, out, data=X, resolution=41)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rejects_models_that_are_not_3d(tmp_path):
    X = np.random.default_rng(0).normal(size=(300, 4))
    X /= np.linalg.norm(X, axis=1, keepdims=True)
    model = lc.ECoMaNN(refinement_iterations=0, epochs=1, seed=0, progress=False).fit(X)
    with pytest.raises(lc.InvalidOption, match="need a model with d=3; this one has d=4"):
        plot_level_sets(model, tmp_path / "levels.png")
    assert not (tmp_path / "levels.png").exists()
