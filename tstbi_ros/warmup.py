"""Fill the on-disk caches before the first run: the compiled kernels (numba) and the default
modal basis, which a process on an empty cache otherwise spends ~40 s of a core on.

Two processes at once, of about equal length: the modal basis and the model's stepper in one;
the safety and measurement kernels and the random-vibration (PEM) kernels, on a tiny case, in
the other; so that a machine with two cores or more is done in the time of the longer (~40 s
on an empty cache; ~4 s with everything cached, nothing once marked warm). Used by
``tstbi warm`` and by the test suite before its workers start.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

PARTS = ("model", "safety,randomvib")


def warm_part(part: str) -> None:
    """Compile (or load) the kernels of one part in this process."""
    if part == "model":
        from tstbi_ros.groundmotion.scenario import load_scenario
        from tstbi_ros.model.basis import default_modal
        from tstbi_ros.model.engine import load_kernels
        from tstbi_ros.model.irregularity import line_irregularity
        from tstbi_ros.model.train import build_consist

        modal = default_modal()
        scenario = load_scenario()
        stations = [(s.station_id, s.chainage_m) for s in scenario.stations]
        start_m = -5.0
        irregularity = line_irregularity(modal.structure.line_x_m[-1], start_m)
        load_kernels(
            modal,
            build_consist(None),
            stations,
            scenario.sample_rate_hz,
            start_m=start_m,
            speed_mps=300.0 / 3.6,
            irregularity=irregularity,
        )
    elif part == "safety":
        from tstbi_ros.model import measurement
        from tstbi_ros.safety import kernels

        kernels.warm_up()
        measurement.warm_up()
    elif part == "randomvib":
        from dataclasses import replace

        from tstbi_ros.model.basis import _modal_cache_file
        from tstbi_ros.randomvib.montecarlo import QUICK_CASE

        # the default modal basis is the model part's first step: wait for its file rather
        # than build it a second time at once (after 120 s, build it here)
        deadline = time.monotonic() + 120.0
        while not _modal_cache_file(None, None).is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        from tstbi_ros.randomvib.pem import run_pem

        tiny = replace(
            QUICK_CASE, seconds=0.2, irregularity_bins=2, ground_bins=2, ground_dense_bins=1
        )
        run_pem(tiny)
    else:
        raise ValueError(f"unknown part {part!r}: model, safety or randomvib")


def _warm_marker() -> Path:
    """A file that says every part was warmed into the caches as they are now: in the kernel
    folder (keyed by the kernels' sources), named by the default modal basis's file (keyed by
    its data and code)."""
    from tstbi_ros.model.basis import _modal_cache_file
    from tstbi_ros.numba_cache import kernel_cache_dir

    return kernel_cache_dir() / f"warm-{_modal_cache_file(None, None).stem}"


def warm_caches(parts: tuple[str, ...] = PARTS, force: bool = False) -> dict[str, float]:
    """Warm every part, each in a process of its own, at once; returns each part's wall time
    (s), nothing where an earlier warm-up of the same sources stands (unless ``force``). A
    part that fails raises RuntimeError with its output. (Importing the package chose the
    kernels' cache folder; the children inherit it.)"""
    marker = _warm_marker()
    if marker.is_file() and not force:
        return {}
    t0 = time.monotonic()
    procs = {
        part: subprocess.Popen(
            [sys.executable, "-m", "tstbi_ros.warmup", *part.split(",")],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for part in parts
    }
    times: dict[str, float] = {}
    for part, proc in procs.items():
        out, _ = proc.communicate()
        if proc.returncode != 0:
            raise RuntimeError(f"warming {part} failed (exit {proc.returncode}):\n{out}")
        times[part] = time.monotonic() - t0
    if set(parts) == set(PARTS):
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()
    return times


if __name__ == "__main__":
    for name in sys.argv[1:]:
        warm_part(name)
