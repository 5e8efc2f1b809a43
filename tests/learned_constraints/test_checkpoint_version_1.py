"""Files of checkpoint format version 1 (as users saved them before the declared fitted state) still load,
by lc.load and lc.load_for_planning, to the same numbers.

The files are written here the way version 1 wrote them: ``_version_1_ecomann`` and ``_version_1_vae``
are the metadata and arrays of that version's ``ECoMaNN._checkpoint_meta``/``_checkpoint_arrays`` and
``VAE._checkpoint_meta``/``_checkpoint_arrays``, with ``LearnedManifold.save``'s header."""

import json
from dataclasses import asdict

import numpy as np
import pytest

import learned_constraints as lc
from learned_constraints import CheckpointError
from learned_constraints.checkpoints import package_versions, read_checkpoint
from learned_constraints.ecomann.losses import ECoMaNNLossWeights
from learned_constraints.kinematic_features import KinematicFeatures
from problems.datasets import generate_dataset
from problems.robots import load_model


def _version_1_header(model) -> dict:
    lower, upper = model.domain_
    return {
        "format": "learned-constraints-model",
        "format_version": 1,
        "versions": package_versions(),
        "kind": model.checkpoint_kind,
        "ambient_dim": model.ambient_dim_,
        "codim": model.codim_,
        "domain": {"lower": lower.tolist(), "upper": upper.tolist()},
    }


def _version_1_ecomann(model) -> tuple[dict, dict]:
    params = model.get_params()
    params["hidden_sizes"] = None if params["hidden_sizes"] is None else list(params["hidden_sizes"])
    params["loss_weights"] = None if params["loss_weights"] is None else asdict(params["loss_weights"])
    params.pop("features")
    meta = _version_1_header(model) | {
        "hyperparameters": params,
        "network_hidden_sizes": list(model.hidden_sizes_),
        "mined_points": list(model.mined_points_),
        "refinement": None if model.refinement_ is None else asdict(model.refinement_),
        "normalisation": {
            "offset": model.input_offset_.tolist(),
            "scale": model.input_scale_,
            "output_scale": model.output_scale_,
        },
        "n_neighbors": model.n_neighbors_,
        "epsilon": model.epsilon_,
        "n_levels": model.n_levels_,
        "n_samples": model.n_samples_,
        "data_hash": model.data_hash_,
        "best_epoch": model.best_epoch_,
        "interrupted": model.interrupted_,
        "training_seconds": model.training_seconds_,
        "history": model.history_,
        "demonstration_names": list(model.demonstration_names_),
        "n_set_aside": int(model.set_aside_.sum()),
        "affine_fit": None if model.affine_fit_ is None else model.affine_fit_.to_json(),
    }
    arrays = {"input_offset": model.input_offset_}
    if model.features_ is not None:
        features_meta, features_arrays = model.features_.to_checkpoint()
        meta |= {"features": features_meta, "feature_scale": model.feature_scale_}
        arrays["feature_offset"] = model.feature_offset_
        arrays |= {f"features_{name}": value for name, value in features_arrays.items()}
    arrays |= {"samples": model.samples_, "set_aside": model.set_aside_}
    for index, (weight, bias) in enumerate(model.network_.numpy_weights()):
        arrays[f"layer{index}_weight"], arrays[f"layer{index}_bias"] = weight, bias
    return meta, arrays


def _version_1_vae(model) -> tuple[dict, dict]:
    meta = _version_1_header(model) | {
        "latent_dim": model.latent_dim,
        "hidden_sizes": [layer.out_features for layer in model.encoder_.layers[:-1]],
        **{name: getattr(model, name) for name in ("beta", "epochs", "batch_size", "learning_rate", "lr_patience")},
        **{name: getattr(model, name) for name in ("validation_fraction", "seed")},
        "refinement_steps": 50,  # version 1's bound on the foot-point search, which foot_steps replaced
        **{name: getattr(model, name) for name in ("allow_full_latent", "decoder_variance", "latent_prior")},
        **{name: getattr(model, name) for name in ("mixture_components", "round_trips", "average_decay")},
        "sample_in_box": model.sample_in_box,
        "decoder_std": model.decoder_std_,
        "best_epoch": model.best_epoch_,
        "best_validation_loss": model.best_validation_loss_,
        "data_hash": model.data_hash_,
        "demonstration_names": list(model.demonstration_names_),
    }
    arrays = {"mean": model.mean_, "scale": model.scale_, "reference_normals": model.reference_normals_}
    for part, network in (("encoder", model.encoder_), ("decoder", model.decoder_)):
        for index, (weight, bias) in enumerate(network.numpy_weights()):
            arrays[f"{part}/{index}/weight"], arrays[f"{part}/{index}/bias"] = weight, bias
    if model.latent_mixture_ is not None:
        mixture = model.latent_mixture_
        arrays |= {"latent_mixture/weights": mixture.weights, "latent_mixture/means": mixture.means}
        arrays["latent_mixture/covariances"] = mixture.covariances
    return meta, arrays


def _write_version_1(path, meta: dict, arrays: dict) -> None:
    np.savez(path, meta=np.array(json.dumps(meta)), **{f"array/{name}": value for name, value in arrays.items()})


def _sphere_points(n: int, seed: int) -> np.ndarray:
    points = np.random.default_rng(seed).standard_normal((n, 3))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def models(shared_model):
    """A network ECoMaNN on q, one on site poses, and a VAE (with its latent mixture), small and quick."""
    plane, _ = generate_dataset("plane", 300, seed=0, progress=False)
    features = KinematicFeatures.from_model(load_model("arm3"), ["j1", "j2", "j3"], ["ee"])
    quick = dict(refinement_iterations=0, codim=1, mining_rounds=0, progress=False, seed=0, epochs=2)
    on_features = lc.ECoMaNN(hidden_sizes=(16, 16), features=features, **quick).fit(plane)
    vae = lc.VAE(latent_dim=2, hidden_sizes=(16, 16), epochs=5, batch_size=32, seed=0, progress=False)
    return {
        "ecomann": (shared_model("sphere_ecomann"), _sphere_points(30, 1)),
        "ecomann features": (on_features, plane[:30]),
        "vae": (vae.fit(_sphere_points(300, 0)), _sphere_points(30, 1)),
    }


@pytest.mark.parametrize("name", ["ecomann", "ecomann features", "vae"])
def test_a_version_1_file_loads_to_the_same_model_and_planning_view(models, name, tmp_path):
    model, X = models[name]
    path = tmp_path / "version_1.npz"
    _write_version_1(path, *(_version_1_vae if name == "vae" else _version_1_ecomann)(model))
    loaded, planning = lc.load(path), lc.load_for_planning(path)
    assert type(loaded) is type(model) and read_checkpoint(path)[0]["format_version"] == 1
    np.testing.assert_array_equal(loaded.h(X), model.h(X))
    np.testing.assert_array_equal(loaded.jacobian(X), model.jacobian(X))
    if name == "vae":  # the weights its compiled evaluator is built from (compiling it takes seconds)
        for part in ("encoder", "decoder"):
            layers = zip(planning.evaluator_arguments[part], getattr(model, f"{part}_").numpy_weights(), strict=True)
            for (weight, bias), (their_weight, their_bias) in layers:
                np.testing.assert_array_equal(weight, their_weight)
                np.testing.assert_array_equal(bias, their_bias)
        np.testing.assert_array_equal(planning.evaluator_arguments["reference_normals"], model.reference_normals_)
    else:
        np.testing.assert_allclose(planning.h(X), model.h(X), rtol=0, atol=1e-12)
    for mine, theirs in zip(loaded.domain_, model.domain_):
        np.testing.assert_array_equal(mine, theirs)
    for attribute in ("best_epoch_", "data_hash_", "demonstration_names_", "n_features_in_", "n_demonstrations_"):
        assert getattr(loaded, attribute) == getattr(model, attribute)
    params = model.get_params() | ({"progress": False} if name == "vae" else {})
    assert loaded.get_params().keys() == params.keys()
    assert all(loaded.get_params()[key] == value for key, value in params.items() if key != "features")
    if name != "vae":
        np.testing.assert_array_equal(loaded.samples_, model.samples_)
        np.testing.assert_array_equal(loaded.set_aside_, model.set_aside_)
        assert (loaded.refinement_, loaded.hidden_sizes_, loaded.history_) == (
            model.refinement_,
            model.hidden_sizes_,
            model.history_,
        )
        assert (loaded.codim_scores_, loaded.augmentation_kept_fraction_) == (None, None)  # version 1 lacks them
        np.testing.assert_array_equal(planning.near_data(X), model.near_data(X))
    else:
        np.testing.assert_array_equal(loaded.sample(9, seed=2), model.sample(9, seed=2))
        assert (loaded.training_seconds_, loaded.interrupted_) == (None, False)  # version 1 lacks them
    resaved = tmp_path / "resaved.npz"
    loaded.save(resaved)  # in the current format
    assert read_checkpoint(resaved)[0]["format_version"] == 2
    np.testing.assert_array_equal(lc.load(resaved).h(X), model.h(X))


def test_a_version_1_ecomann_with_the_options_of_earlier_versions_loads(models, tmp_path):
    model, X = models["ecomann"]
    meta, arrays = _version_1_ecomann(model)
    meta["hyperparameters"]["optimizer"] = "adam"
    meta["hyperparameters"]["loss_weights"] = {**asdict(ECoMaNNLossWeights()), "far_step": 0.0}
    for key in ("mined_points", "refinement", "history", "interrupted", "demonstration_names", "network_hidden_sizes"):
        del meta[key]
    del arrays["samples"], arrays["set_aside"]
    _write_version_1(tmp_path / "older.npz", meta, arrays)
    older = lc.load(tmp_path / "older.npz")
    assert "optimizer" not in older.get_params() and older.loss_weights == ECoMaNNLossWeights()
    assert (older.samples_, older.mined_points_, older.refinement_, older.history_) == (None, [], None, [])
    assert not older.set_aside_.any() and older.hidden_sizes_ == model.hidden_sizes_
    np.testing.assert_array_equal(older.h(X), model.h(X))


def test_a_version_1_vae_from_before_its_options_loads_as_the_papers_vae(models, tmp_path):
    model, X = models["vae"]
    meta, arrays = _version_1_vae(model)
    for key in ("decoder_variance", "latent_prior", "mixture_components", "decoder_std", "lr_patience", "round_trips",
                "average_decay", "sample_in_box", "domain"):  # fmt: skip
        del meta[key]
    arrays = {name: value for name, value in arrays.items() if not name.startswith("latent_mixture/")}
    _write_version_1(tmp_path / "older.npz", meta, arrays)
    older = lc.load(tmp_path / "older.npz")
    assert (older.decoder_variance, older.latent_prior, older.latent_mixture_, older.round_trips) == (
        "fixed",
        "standard",
        None,
        0,
    )
    assert (older.average_decay, older.sample_in_box, older.domain_) == (None, False, None)
    np.testing.assert_array_equal(older.h(X), model.h(X))
    np.testing.assert_array_equal(
        older.sample(5, seed=1), model.decode(np.random.default_rng(1).standard_normal((5, 2)))
    )


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda meta, arrays: meta.pop("normalisation"), r"its version-1 metadata has no 'normalisation'"),
        (lambda meta, arrays: arrays.pop("input_offset"), r"the checkpoint has no 'input_offset_'"),
        (lambda meta, arrays: arrays.pop("layer0_weight"), r"the checkpoint has no 'network_'"),
        (lambda meta, arrays: meta.update(n_levels="x"), r"n_levels_ holds 'x', expected a JSON int"),
    ],
    ids=["no normalisation", "no input offset", "no first layer", "n_levels not an int"],
)
def test_a_broken_version_1_file_is_refused_with_what_is_missing(models, change, match, tmp_path):
    meta, arrays = _version_1_ecomann(models["ecomann"][0])
    change(meta, arrays)
    _write_version_1(tmp_path / "broken.npz", meta, arrays)
    for reader in (lc.load, lc.load_for_planning):
        if reader is lc.load_for_planning and "n_levels" in match:
            continue  # the planning view does not read n_levels_
        with pytest.raises(CheckpointError, match="incomplete or corrupt: " + match):
            reader(tmp_path / "broken.npz")
