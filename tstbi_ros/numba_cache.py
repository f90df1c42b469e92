"""Where numba keeps the compiled kernels: a folder keyed by the source of every module with
compiled code.

numba's on-disk cache checks only the file that defines a function: the fused stepper, which
calls the contact, measurement and kernel functions of three other files, kept their old code
after one of them changed, until its ``__pycache__`` was deleted. Keyed by all of them, any
change starts a new folder (under ``$TSTBI_CACHE_DIR``, else ``$XDG_CACHE_HOME/tstbi_ros`` or
``~/.cache/tstbi_ros``, beside the modal bases). A ``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

_PACKAGE = Path(__file__).parent
# every module that compiles with numba, and those whose compiled functions they call
KERNEL_SOURCES = (
    "model/*.py",
    "safety/kernels.py",
    "criteria/*.py",
    "groundmotion/spectra.py",
    "randomvib/*.py",
)


def cache_root() -> Path:
    """The project's cache folder (the modal bases live there too)."""
    return Path(
        os.environ.get("TSTBI_CACHE_DIR")
        or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "tstbi_ros"
    )


def kernel_cache_dir(package: Path = _PACKAGE, root: Path | None = None) -> Path:
    """The folder for the kernels of the sources under ``package`` as they are now."""
    h = hashlib.sha256()
    for pattern in KERNEL_SOURCES:
        for f in sorted(package.glob(pattern)):
            h.update(f.relative_to(package).as_posix().encode())
            h.update(f.read_bytes())
    return (root or cache_root()) / f"numba-{h.hexdigest()[:16]}"


def use_kernel_cache() -> None:
    """Point numba at :func:`kernel_cache_dir` unless the user chose a folder (the variable is
    inherited by the nodes' and workers' processes)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    folder = str(kernel_cache_dir())
    os.environ["NUMBA_CACHE_DIR"] = folder
    numba = sys.modules.get("numba")
    if numba is not None:  # imported before us: its configuration was read already
        numba.config.CACHE_DIR = folder
