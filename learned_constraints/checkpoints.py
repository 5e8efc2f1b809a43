"""Saving and loading fitted models without ever executing code from the file.

A checkpoint is a ``.npz`` archive of plain float64 arrays plus one JSON string ``meta``: the format
and its version, the package versions, the model's ``kind``, its ``params`` (the constructor
arguments) and its ``fitted`` table (the fitted values that are not arrays). Which fitted attribute
is stored where is declared once per model (:mod:`.model_states`); every model kind uses this one
layout. It is read with ``allow_pickle=False``, so a crafted pickle is refused, never run. Files of
format version 1 are read into this layout by :mod:`.checkpoint_version_1`.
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

from . import checkpoint_version_1
from .atomic_files import atomic_write
from .exceptions import CheckpointError, unknown_name_error

FORMAT = "learned-constraints-model"
FORMAT_VERSION = 2

MODEL_KINDS = {
    "ecomann": ("learned_constraints.ecomann", "ECoMaNN"),
    "vae": ("learned_constraints.vae", "VAE"),
}
"""Every model kind a checkpoint may hold: its ``meta["kind"]`` and the module and class that rebuild it
(the class's ``checkpoint_kind`` and ``_from_checkpoint(meta, arrays)``). Listed here, not
registered by the model modules, so that loading imports only the model it needs."""


def _json_scalar(value: Any) -> Any:
    """``json.dumps``'s fallback: numpy scalars as Python numbers; anything else is refused."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"Object of type {type(value).__name__} is not JSON serializable")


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
        meta: JSON-serialisable description (numpy scalars allowed); must contain ``kind``.
        arrays: Named numeric arrays, stored as float64.

    Raises:
        TypeError: A value JSON cannot hold, or an array that is not numeric.
    """
    header = {"format": FORMAT, "format_version": FORMAT_VERSION, "versions": package_versions(), **meta}
    payload = {}
    for name, value in arrays.items():
        value = np.asarray(value)
        if value.dtype.kind not in "biuf":
            raise TypeError(f"Checkpoint array '{name}' has dtype {value.dtype}; only real numeric arrays are allowed.")
        payload[f"array/{name}"] = value.astype(np.float64, copy=False)
    text = json.dumps(header, default=_json_scalar)
    with atomic_write(path, "wb") as handle:
        np.savez(handle, meta=np.array(text), **payload)


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a checkpoint's metadata and arrays, refusing anything that is not ours.

    A file of format version 1 is returned in the current layout (its ``format_version`` stays 1).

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
    version = meta.get("format_version")
    if not isinstance(version, int) or version < checkpoint_version_1.VERSION:
        raise CheckpointError(
            f"'{path}' has no valid checkpoint format version (found {version!r}); it is corrupt. Retrain the model."
        )
    if version > FORMAT_VERSION:
        raise CheckpointError(
            f"'{path}' uses checkpoint format {version}, newer than this "
            f"library's {FORMAT_VERSION}. Upgrade learned-constraints."
        )
    for name, value in arrays.items():
        if np.issubdtype(value.dtype, np.number) and not np.isfinite(value).all():
            raise CheckpointError(
                f"Model file '{path}' holds NaN or inf in '{name}': the training diverged or the file is "
                "corrupt. Retrain the model."
            )
    if version == checkpoint_version_1.VERSION:
        try:
            meta, arrays = checkpoint_version_1.upgrade(meta, arrays)
        except (KeyError, ValueError, TypeError) as error:
            raise corrupt_model_error(path, error) from None
    return meta, arrays


def corrupt_model_error(path: str | os.PathLike, error: Exception) -> CheckpointError:
    """The error for a model file whose entries are missing or inconsistent (``error`` says which), in one line."""
    detail = " ".join(str(error).split())  # one line: torch's errors span several
    return CheckpointError(f"Model file '{path}' is incomplete or corrupt: {detail}.")


def checked_kind(path: str | os.PathLike, meta: dict[str, Any]) -> str:
    """The model kind ``meta`` names, one of :data:`MODEL_KINDS`.

    Raises:
        CheckpointError: A kind this version does not know.
    """
    kind = meta.get("kind")
    if kind not in MODEL_KINDS:
        raise CheckpointError(
            f"'{path}' holds a model of kind {kind!r}, which this version cannot load "
            f"(known: {', '.join(sorted(MODEL_KINDS))})."
        )
    return kind


def load(path: str | os.PathLike):
    """Load the model saved at ``path``, whichever kind it is (ECoMaNN, VAE, ...).

    Never executes code from the file.

    Raises:
        CheckpointError: The file is missing, corrupt or not ours.
    """
    meta, arrays = read_checkpoint(path)
    module_name, class_name = MODEL_KINDS[checked_kind(path, meta)]
    try:
        return getattr(import_module(module_name), class_name)._from_checkpoint(meta, arrays)
    except (KeyError, ValueError, RuntimeError, TypeError) as error:
        raise corrupt_model_error(path, error) from None


__all__ = [
    "MODEL_KINDS",
    "checked_kind",
    "corrupt_model_error",
    "load",
    "read_checkpoint",
    "save_checkpoint",
    "unknown_name_error",
]
