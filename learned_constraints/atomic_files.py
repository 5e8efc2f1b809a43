"""Atomic file writes: a failed or interrupted writer never leaves a half-written file behind.

The content goes to a temporary file in the destination's folder, is flushed to disk, and then
renamed over the destination, so readers see either the old file or the complete new one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from .exceptions import InvalidOption


def check_writable_destination(path: str | os.PathLike) -> Path:
    """Return ``path`` as a Path, or raise if its folder does not exist.

    Raises:
        InvalidOption: The parent folder is missing or ``path`` is a folder.
    """
    path = Path(path)
    if path.is_dir():
        raise InvalidOption(f"Output '{path}' is a folder; give a file name.")
    if not path.parent.is_dir():
        raise InvalidOption(f"Output folder '{path.parent}' does not exist. Create it first or choose another path.")
    return path


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file that replaces ``path`` only when the block finishes without error.

    Args:
        path: Destination file.
        mode: ``"wb"`` or ``"w"``.

    Yields:
        The open temporary file.
    """
    path = check_writable_destination(path)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(temporary, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual permissions.
    try:
        with os.fdopen(descriptor, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise
