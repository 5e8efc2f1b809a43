"""Saving and loading fitted models without ever executing code from the file.

A checkpoint is a ``.npz`` archive of plain float64 arrays (the network parameters and any other
learned arrays) plus one JSON string ``meta`` (kind, dimensions, hyperparameters, normalisation,
data hash, package versions). It is read with ``allow_pickle=False``, so a crafted pickle is
refused, never run.
"""

from __future__ import annotations

import json
import os
import platform
import zipfile
from importlib import import_module, metadata
from pathlib import Path
from typing import Any

import numpy as np

from .atomic_files import atomic_write
from .exceptions import CheckpointError, unknown_name_error

FORMAT = "learned-constraints-model"
FORMAT_VERSION = 1

MODEL_KINDS = {
    "ecomann": ("learned_constraints.ecomann", "ECoMaNN"),
    "vae": ("learned_constraints.vae", "VAE"),
}
"""Every model kind a checkpoint may hold: its ``meta["kind"]`` and the module and class that rebuild it
(the class's ``checkpoint_kind`` and ``_from_checkpoint(meta, arrays)``). Listed here, not
registered by the model modules, so that loading imports only the model it needs."""


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages a model depends on."""
    versions = {"python": platform.python_version()}
    for package in ("learned-constraints", "torch", "numpy", "ompl"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions


def save_checkpoint(path: str | os.PathLike, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    """Write a checkpoint atomically.

    Args:
        path: Destination file (``.npz`` is conventional, not required).
        meta: JSON-serialisable description; must contain ``kind``.
        arrays: Named numeric arrays.
    """
    header = {"format": FORMAT, "format_version": FORMAT_VERSION, "versions": package_versions(), **meta}
    payload = {f"array/{name}": np.asarray(value) for name, value in arrays.items()}
    for name, value in payload.items():
        if value.dtype == object:
            raise TypeError(f"Checkpoint array '{name}' has dtype object; only numeric arrays are allowed.")
    with atomic_write(path, "wb") as handle:
        np.savez(handle, meta=np.array(json.dumps(header)), **payload)


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a checkpoint's metadata and arrays, refusing anything that is not ours.

    Raises:
        CheckpointError: Missing, unreadable, corrupt, pickled or foreign file, or one holding NaN or inf.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"Model file '{path}' does not exist. Train one with `learned-constraints train`.")
    try:
        with np.load(path, allow_pickle=False) as archive:
            if "meta" not in archive.files:
                raise CheckpointError(
                    f"'{path}' is not a learned-constraints model (no metadata). "
                    "Pass a file written by `learned-constraints train` or model.save()."
                )
            meta = json.loads(str(archive["meta"]))
            arrays = {name.removeprefix("array/"): archive[name] for name in archive.files if name.startswith("array/")}
    except CheckpointError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, json.JSONDecodeError) as error:
        raise CheckpointError(
            f"Cannot read model file '{path}': {error}. It is corrupt, truncated or not a "
            "learned-constraints model; retrain or pass the right file."
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else None
        raise CheckpointError(
            f"'{path}' is not a learned-constraints model (format {found!r} "
            f"if any). Pass a file written by `learned-constraints train` or model.save()."
        )
    if meta.get("format_version", 0) > FORMAT_VERSION:
        raise CheckpointError(
            f"'{path}' uses checkpoint format {meta['format_version']}, newer than this "
            f"library's {FORMAT_VERSION}. Upgrade learned-constraints."
        )
    for name, value in arrays.items():
        if np.issubdtype(value.dtype, np.number) and not np.isfinite(value).all():
            raise CheckpointError(
                f"Model file '{path}' holds NaN or inf in '{name}': the training diverged or the file is "
                "corrupt. Retrain the model."
            )
    return meta, arrays


def load(path: str | os.PathLike):
    """Load the model saved at ``path``, whichever kind it is (ECoMaNN, VAE, ...).

    Never executes code from the file.

    Raises:
        CheckpointError: The file is missing, corrupt or not ours.
    """
    meta, arrays = read_checkpoint(path)
    kind = meta.get("kind")
    if kind not in MODEL_KINDS:
        raise CheckpointError(
            f"'{path}' holds a model of kind {kind!r}, which this version cannot load "
            f"(known: {', '.join(sorted(MODEL_KINDS))})."
        )
    module_name, class_name = MODEL_KINDS[kind]
    model_class = getattr(import_module(module_name), class_name)
    try:
        model = model_class._from_checkpoint(meta, arrays)
        model._read_domain(meta)
        return model
    except (KeyError, ValueError, RuntimeError, TypeError) as error:
        detail = " ".join(str(error).split())  # one line: torch's state_dict errors span several
        raise CheckpointError(f"Model file '{path}' is incomplete or corrupt: {detail}.") from None


__all__ = ["MODEL_KINDS", "load", "read_checkpoint", "save_checkpoint", "unknown_name_error"]
