"""Checkpoints of format version 1, read into the current layout.

Version 1 stored each model its own way: ECoMaNN its options under ``hyperparameters`` and its
fitted values at the top of the metadata (the normalisation under ``normalisation``, the network as
``layer<i>_weight``), the VAE its options and fitted values side by side at the top (its networks
as ``encoder/<i>/weight``), and both the box as ``domain: {lower, upper}``. :func:`upgrade` maps such
a file onto the current layout (``params``, the ``fitted`` table and arrays named by
:mod:`~learned_constraints.model_states`), so that one reader serves both versions. Entries that version 1 did not
always store get the values those files were trained with.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .fitted_state import pack_layers

VERSION = 1


def upgrade(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """A version-1 checkpoint's ``(meta, arrays)`` in the current layout; other kinds are left as they are.

    Raises:
        ValueError: An entry that version 1 always stored is missing; the message names it.
    """
    reader = _READERS.get(meta.get("kind"))
    if reader is None:
        return meta, arrays
    params, fitted, upgraded = reader(meta, arrays)
    header = {key: meta[key] for key in ("format", "versions", "kind") if key in meta}
    box = meta.get("domain")
    fitted["domain_"] = None if box is None else [box["lower"], box["upper"]]
    fitted |= {"ambient_dim_": _entry(meta, "ambient_dim"), "codim_": _entry(meta, "codim")}
    fitted["demonstration_names_"] = list(meta.get("demonstration_names") or [])
    fitted["data_hash_"] = _entry(meta, "data_hash")
    return {**header, "format_version": VERSION, "params": params, "fitted": fitted}, upgraded


def _entry(meta: dict[str, Any], key: str) -> Any:
    if key not in meta:
        raise ValueError(f"its version-1 metadata has no '{key}'")
    return meta[key]


def _network(arrays: dict[str, np.ndarray], old: Callable[[int, str], str]) -> tuple[dict | None, np.ndarray]:
    """The version-1 layers ``old(i, "weight")``, ``old(i, "bias")`` packed as a ``NETWORK`` entry
    (``None`` and no parameters for a file without them)."""
    layers, index = [], 0
    while old(index, "weight") in arrays:
        if old(index, "bias") not in arrays:
            raise ValueError(f"its version-1 arrays have no '{old(index, 'bias')}'")
        layers.append((arrays[old(index, "weight")], arrays[old(index, "bias")]))
        index += 1
    return pack_layers(layers) if layers else (None, np.zeros(0))


def _ecomann(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> tuple[dict, dict, dict]:
    params = dict(_entry(meta, "hyperparameters"))
    params.pop("optimizer", None)  # an option of earlier versions, always Adam
    if params.get("loss_weights") is not None:  # far_step: a term of earlier versions, always weight 0
        params["loss_weights"] = {name: value for name, value in params["loss_weights"].items() if name != "far_step"}
    normalisation = _entry(meta, "normalisation")
    network, parameters = _network(arrays, lambda index, part: f"layer{index}_{part}")
    fitted = {
        "network_": network,
        "features_": meta.get("features"),
        "input_scale_": normalisation["scale"],
        "output_scale_": normalisation["output_scale"],
        "feature_scale_": meta.get("feature_scale"),
        "affine_fit_": meta.get("affine_fit"),
        # The network's hidden widths, for files without them.
        "hidden_sizes_": meta.get("network_hidden_sizes", None if network is None else network["widths"][1:-1]),
        "n_samples_": _entry(meta, "n_samples"),
        "n_neighbors_": _entry(meta, "n_neighbors"),
        "epsilon_": _entry(meta, "epsilon"),
        "n_levels_": _entry(meta, "n_levels"),
        "mined_points_": list(meta.get("mined_points") or []),
        "refinement_": meta.get("refinement"),
        "history_": list(meta.get("history") or []),
        "best_epoch_": _entry(meta, "best_epoch"),
        "interrupted_": bool(meta.get("interrupted", False)),
        "training_seconds_": _entry(meta, "training_seconds"),
    }
    renames = {"input_offset": "input_offset_", "feature_offset": "feature_offset_", "samples": "samples_"}
    upgraded = {new: arrays[old] for old, new in renames.items() if old in arrays} | {"network_": parameters}
    upgraded["set_aside_"] = arrays.get("set_aside", np.zeros(int(fitted["n_samples_"]), dtype=bool))
    prefix = "features_"  # version 1's prefix of the kinematic features' arrays
    upgraded |= {f"features_/{name[len(prefix) :]}": a for name, a in arrays.items() if name.startswith(prefix)}
    return params, fitted, upgraded


VAE_OPTIONS = ("latent_dim", "hidden_sizes", "beta", "epochs", "batch_size", "learning_rate", "validation_fraction",
               "refinement_steps", "seed")  # fmt: skip
"""The VAE options every version-1 file stored."""
VAE_LATER_OPTIONS = {
    "lr_patience": None,
    "allow_full_latent": False,
    "decoder_variance": "fixed",
    "latent_prior": "standard",
    "mixture_components": None,
    "round_trips": 0,
    "average_decay": None,
    "sample_in_box": False,
}
"""VAE options that early version-1 files lack, at the values those files were trained with (the paper's)."""


def _vae(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> tuple[dict, dict, dict]:
    params = {name: _entry(meta, name) for name in VAE_OPTIONS}
    params |= {name: meta.get(name, default) for name, default in VAE_LATER_OPTIONS.items()}
    params["progress"] = False
    mixture = params["latent_prior"] == "mixture"
    fitted = {
        "latent_mixture_": {} if mixture else None,
        "decoder_std_": meta.get("decoder_std"),
        "best_epoch_": _entry(meta, "best_epoch"),
        "best_validation_loss_": _entry(meta, "best_validation_loss"),
        "training_seconds_": None,
        "interrupted_": False,
    }
    upgraded = {f"{name}_": arrays[name] for name in ("mean", "scale", "reference_normals") if name in arrays}
    for network in ("encoder", "decoder"):
        fitted[f"{network}_"], upgraded[f"{network}_"] = _network(
            arrays, lambda index, part, network=network: f"{network}/{index}/{part}"
        )
    if mixture:
        prefix = "latent_mixture/"
        upgraded |= {
            f"latent_mixture_/{name[len(prefix) :]}": a for name, a in arrays.items() if name.startswith(prefix)
        }
    return params, fitted, upgraded


_READERS = {"ecomann": _ecomann, "vae": _vae}
"""The version-1 layout of each model kind, read into ``(params, fitted table, arrays)``."""

__all__ = ["VERSION", "upgrade"]
