"""Natural modes of the structure, each labelled with its direction (vertical / lateral /
torsional) and dominant component (girder / pier / track) by the share of its kinetic energy
(mass-weighted mode shape) held by each block of DOFs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import eigsh

from tstbi_ros.model.structure import Structure


@dataclass(frozen=True)
class Mode:
    frequency_hz: float
    direction: str
    component: str
    energy_shares: dict[str, float]  # by component
    shape: np.ndarray


def natural_modes(structure: Structure, count: int = 30) -> list[Mode]:
    """The ``count`` lowest modes (shift-invert Lanczos about 0 Hz)."""
    m, k = structure.mass.tocsc(), structure.stiffness.tocsc()
    w2, phi = eigsh(k, k=count, M=m, sigma=-1.0, which="LM")
    order = np.argsort(w2)
    modes = []
    for i in order:
        shape = phi[:, i]
        kinetic = shape * (m @ shape)
        by_dir: dict[str, float] = {}
        by_comp: dict[str, float] = {}
        for block in structure.blocks.values():
            e = float(kinetic[block.dofs].sum())
            by_dir[block.direction] = by_dir.get(block.direction, 0.0) + e
            by_comp[block.component] = by_comp.get(block.component, 0.0) + e
        total = sum(by_comp.values())
        shares = {c: e / total for c, e in by_comp.items()}
        modes.append(
            Mode(
                float(np.sqrt(max(w2[i], 0.0)) / (2 * np.pi)),
                max(by_dir, key=lambda k: by_dir[k]),
                max(by_comp, key=lambda k: by_comp[k]),
                shares,
                shape,
            )
        )
    return modes


def first(modes: list[Mode], direction: str, component: str | None = None) -> Mode:
    for mode in modes:
        if mode.direction == direction and (component is None or mode.component == component):
            return mode
    raise LookupError(f"no {direction} {component or ''} mode among {len(modes)}")
