"""numba's cache folder is keyed by every kernel source (tstbi_ros/numba_cache.py): numba
itself checks only a function's own file, so the fused stepper kept a changed measurement
kernel's old code."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import tstbi_ros
from tstbi_ros.numba_cache import kernel_cache_dir

PACKAGE = Path(tstbi_ros.__file__).parent


def _copy(tmp: Path) -> Path:
    dst = tmp / "pkg"
    for sub in ("model", "safety", "groundmotion"):
        shutil.copytree(PACKAGE / sub, dst / sub, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_a_change_to_any_kernel_source_moves_the_folder(tmp_path):
    pkg = _copy(tmp_path)
    root = tmp_path / "cache"
    first = kernel_cache_dir(pkg, root)
    assert first.parent == root and first == kernel_cache_dir(pkg, root)
    # the measurement kernel, called by the stepper of another file
    f = pkg / "model" / "measurement.py"
    f.write_text(f.read_text() + "\n# changed\n")
    second = kernel_cache_dir(pkg, root)
    assert second != first
    k = pkg / "safety" / "kernels.py"
    k.write_text(k.read_text() + "\n# changed\n")
    assert kernel_cache_dir(pkg, root) not in (first, second)
    # a module without compiled code does not: its change needs no recompiling
    before = kernel_cache_dir(pkg, root)
    p = pkg / "safety" / "policy.py"
    p.write_text(p.read_text() + "\n# changed\n")
    assert kernel_cache_dir(pkg, root) == before


def _cache_dir_seen(env: dict) -> str:
    code = (
        "import numba, tstbi_ros, os; "
        "print(numba.config.CACHE_DIR); print(os.environ['NUMBA_CACHE_DIR'])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    assert out[0] == out[1], out  # numba imported first still takes it
    return out[0]


def test_numba_uses_the_keyed_folder_unless_the_user_chose_one(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["TSTBI_CACHE_DIR"] = str(tmp_path)
    assert _cache_dir_seen(env) == str(kernel_cache_dir(PACKAGE, tmp_path))
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    assert _cache_dir_seen(env) == str(tmp_path / "mine")
