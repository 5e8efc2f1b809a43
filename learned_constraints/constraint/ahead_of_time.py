"""numba functions compiled ahead of time into a Python extension module, and imported from it.

A process that calls a numba dispatcher pays numba's start-up: loading its cached code makes numba
import its whole implementation library (and scipy.linalg), about a second. An extension module
compiled by numba's ahead-of-time compiler (``numba.pycc``) holds the same machine code and imports
like any extension: calling its functions needs numpy only, and costs less per call than a
dispatcher. Building one takes numba, a C compiler, and seconds; the kernel modules of
:mod:`.compiled_mlp` are built once per machine this way (``tests/learned_constraints/test_compiled_mlp.py``).

The code is compiled for this machine's CPU (as numba's just-in-time code is), so an extension's
name should carry :func:`build_key`. Importing this module imports neither numba nor llvmlite: only
:func:`build_extension` does.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import platform
import shutil
import sys
import sysconfig
import tempfile
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from types import ModuleType

EXTENSION_SUFFIX = sysconfig.get_config_var("EXT_SUFFIX") or importlib.machinery.EXTENSION_SUFFIXES[0]
"""The file name ending of this interpreter's extension modules (``.cpython-311-x86_64-linux-gnu.so``)."""


def build_key() -> str:
    """What compiled code depends on besides its source: numba's version (the digest of its version
    file) and this machine's CPU (its model and feature flags), found without importing either."""
    numba_version = Path(importlib.util.find_spec("numba").origin).with_name("_version.py")
    numba_digest = hashlib.sha256(numba_version.read_bytes()).hexdigest()[:16] if numba_version.is_file() else "?"
    return f"numba {numba_digest}, cpu {_cpu_identity()}"


def _cpu_identity() -> str:
    """This CPU's model and feature flags (Linux: ``/proc/cpuinfo``), else the platform's processor name."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    wanted = ("model name", "flags", "Features", "CPU part")  # x86, and ARM's names
    fields = {line.split(":")[0].strip(): line.split(":", 1)[1].strip() for line in lines if ":" in line}
    return "; ".join(f"{name}: {fields[name]}" for name in wanted if name in fields) or platform.machine()


def extension_path(folder: Path, name: str) -> Path:
    """Where the extension module ``name`` lives in ``folder``."""
    return folder / f"{name}{EXTENSION_SUFFIX}"


def import_extension(name: str, path: Path) -> ModuleType:
    """The extension module ``name`` at ``path``, imported once per process."""
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        sys.modules[name] = module
    return module


def build_extension(
    name: str, folder: Path, source_module: ModuleType, exports: Mapping[str, tuple[Callable, str]]
) -> Path:
    """Compile ``exports`` ahead of time into the extension module ``name`` in ``folder``.

    The file appears whole or not at all (it is built in a temporary folder beside it and moved in
    place), so a process that finds it can import it.

    Args:
        name: The extension module's name (a Python identifier).
        folder: Where to put it (must exist).
        source_module: The module the functions are defined in (numba resolves their globals there).
        exports: ``{exported name: (Python function, numba signature as a string, e.g.
            ``"int64(Array(float64, 1, 'A', readonly=True))"``)}``; the functions may call
            numba-jitted functions, which are compiled in.

    Returns:
        The extension's path.

    Raises:
        Exception: Whatever numba or the C compiler raised (e.g. no C compiler on this machine).
    """
    import numba
    from llvmlite import binding as llvm

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", numba.NumbaPendingDeprecationWarning)
        from numba.pycc import CC
    compiler = CC(name, source_module=source_module)
    compiler.target_cpu = llvm.get_host_cpu_name()
    for exported, (function, signature) in exports.items():
        compiler.export(exported, signature)(function)
    target = extension_path(folder, name)
    compiler.output_file = target.name
    with tempfile.TemporaryDirectory(dir=folder, prefix=f".{name}-") as build:
        compiler.output_dir = build
        compiler.compile()
        shutil.move(Path(build) / target.name, target)  # a rename: the same file system
    return target
