"""What ``fit`` learns, model by model: the declared fitted state of ECoMaNN and of the VAE.

Each model saves, loads, checks that it is fitted and builds its planning view from its declaration
here (see :mod:`.fitted_state`); the entries marked ``planning`` are what ``lc.load_for_planning``
reads. The estimators' docstrings say what each attribute means. This module imports neither torch
nor the estimators, so that the planning views can read a checkpoint without them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .data_files import data_hash
from .fitted_state import ARRAY, JSON, NESTED, NETWORK, Fitted, FittedState


def _d(values: Mapping[str, Any]) -> tuple:
    return (values["ambient_dim_"],)


def _check_box(box: tuple[np.ndarray, np.ndarray], values: Mapping[str, Any]) -> None:
    lower, upper = box
    if len(box) != 2 or not (lower <= upper).all():
        raise ValueError(f"domain_ bounds of shapes {lower.shape}, {upper.shape} are not a box (lower <= upper)")


def _check_samples(samples: np.ndarray, values: Mapping[str, Any]) -> None:
    if data_hash(samples) != values["data_hash_"]:
        raise ValueError("the stored training samples do not match the data hash")


def _ecomann_inputs(values: Mapping[str, Any]) -> int:
    """The network's input width: the number of features, or d."""
    features = values["features_"]
    return values["ambient_dim_"] if features is None else features.n_features


def _check_vae_codim(codim: int, values: Mapping[str, Any]) -> None:
    d, m = values["ambient_dim_"], values["latent_dim"]
    if codim != d - m:
        raise ValueError(f"codim {codim} != ambient_dim {d} - latent_dim {m}")


def _common_entries(check_codim=None) -> tuple[Fitted, ...]:
    """d, l (checked by ``check_codim``) and the projection box, which every model has (the box is ``None``
    for a model saved without one)."""
    return (
        Fitted("ambient_dim_", JSON, int, planning=True),
        Fitted("codim_", JSON, int, planning=True, check=check_codim),
        Fitted(
            "domain_",
            ARRAY,
            tuple,
            shape=lambda v: (2, v["ambient_dim_"]),
            optional=True,
            planning=True,
            check=_check_box,
            in_table=True,
        ),
    )


ECOMANN_STATE = FittedState(
    *_common_entries(),
    Fitted(
        "features_", NESTED, "learned_constraints.kinematic_features:KinematicFeatures", optional=True, planning=True
    ),
    Fitted("network_", NETWORK, shape=lambda v: (_ecomann_inputs(v), v["codim_"]), planning=True),
    Fitted("input_offset_", ARRAY, shape=_d, planning=True),
    Fitted("input_scale_", JSON, float, planning=True),
    Fitted("output_scale_", JSON, float, planning=True),
    Fitted("feature_offset_", ARRAY, shape=lambda v: (_ecomann_inputs(v),), optional=True, planning=True),
    Fitted("feature_scale_", JSON, float, optional=True, planning=True),
    Fitted("data_hash_", JSON, str, planning=True),
    Fitted(
        "samples_", ARRAY, shape=lambda v: (None, v["ambient_dim_"]), optional=True, planning=True, check=_check_samples
    ),
    Fitted("affine_fit_", JSON, "learned_constraints.constraint.affine:AffineFit", optional=True, planning=True),
    Fitted("set_aside_", ARRAY, bool, shape=lambda v: (None,)),
    Fitted("hidden_sizes_", JSON, tuple),
    Fitted("n_samples_", JSON, int),
    Fitted("n_neighbors_", JSON, int),
    Fitted("epsilon_", JSON, float),
    Fitted("n_levels_", JSON, int),
    Fitted("codim_scores_", ARRAY, shape=lambda v: (None,), optional=True, in_table=True),
    Fitted("augmentation_kept_fraction_", JSON, float, optional=True),
    Fitted("mined_points_", JSON, list),
    Fitted("refinement_", JSON, "learned_constraints.ecomann.zero_set_refinement:RefinementReport", optional=True),
    Fitted("history_", JSON, list),
    Fitted("best_epoch_", JSON, int),
    Fitted("interrupted_", JSON, bool),
    Fitted("training_seconds_", JSON, float),
    Fitted("demonstration_names_", JSON, tuple),
)
"""``lc.ECoMaNN``'s fitted attributes."""

VAE_STATE = FittedState(
    *_common_entries(check_codim=_check_vae_codim),
    Fitted("mean_", ARRAY, shape=_d, planning=True),
    Fitted("scale_", ARRAY, shape=_d, planning=True),
    Fitted("reference_normals_", ARRAY, shape=lambda v: (v["ambient_dim_"], None), planning=True),
    Fitted("encoder_", NETWORK, shape=lambda v: (v["ambient_dim_"], 2 * v["latent_dim"]), planning=True),
    Fitted("decoder_", NETWORK, shape=lambda v: (v["latent_dim"], v["ambient_dim_"]), planning=True),
    Fitted("data_hash_", JSON, str, planning=True),
    Fitted(
        "samples_", ARRAY, shape=lambda v: (None, v["ambient_dim_"]), optional=True, planning=True, check=_check_samples
    ),
    Fitted("latent_mixture_", NESTED, "learned_constraints.vae.latent_mixture:LatentMixture", optional=True),
    Fitted("decoder_std_", JSON, float, optional=True),
    Fitted("best_epoch_", JSON, int),
    Fitted("best_validation_loss_", JSON, float),
    Fitted("training_seconds_", JSON, float, optional=True),
    Fitted("interrupted_", JSON, bool),
    Fitted("demonstration_names_", JSON, tuple),
)
"""``lc.VAE``'s fitted attributes (``training_seconds_`` is ``None`` for a model saved without it,
``samples_`` for one saved before they were stored)."""

__all__ = ["ECOMANN_STATE", "VAE_STATE"]
