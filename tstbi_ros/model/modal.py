"""The structure in modal coordinates for time integration, with a static correction at the
wheels.

u = Phi q + T u_g + (residual): the N lowest mass-normalised modes Phi (up to ``f_cut``,
default 80 Hz: girders, piers, slab and rails as a whole), the quasi-static response
T = -K^-1 K_fs to the ground displacements u_g of the supports (multi-support excitation,
Zhang, Wu et al.'s quasi-static decomposition), and under each wheel the residual static
flexibility of the truncated modes, r = n^T K^-1 n - sum_k (phi_k^T n)^2 / w_k^2 for the load
vector n of a unit force on the rail at the contact point (the local rail-fastener-slab
compliance, massless). Modal damping ``zeta`` (Zhang, Wu et al.: 0.03) for every mode.
Dynamic part: q'' + 2 zeta w q' + w^2 q = Phi^T (F_wheels - M T u_g'').
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import eigsh, splu

from tstbi_ros.model.beam import shape_functions
from tstbi_ros.model.params import Track
from tstbi_ros.model.structure import Structure

SIDES = ("left", "right")
DIRECTIONS = ("z", "y")


@dataclass(frozen=True)
class ModalStructure:
    structure: Structure
    track: Track
    omega: np.ndarray  # (N,) rad/s
    zeta: float
    # mode shapes at the rail nodes: [side, direction] -> (n_line, 2, N): (w, theta) per node
    rail_shapes: np.ndarray  # (2 sides, 2 dirs, n_line, 2, N)
    # quasi-static influence at the rail nodes: (2, 2, n_line, 2, n_ground)
    rail_influence: np.ndarray
    participation: np.ndarray  # Phi^T M T, (N, n_ground)
    residual_z: float  # residual vertical compliance under a wheel (m/N), on the bridge
    residual_y: float
    residual_z_subgrade: float
    residual_y_subgrade: float
    static_z_subgrade: float  # full static compliance of the track on the subgrade (m/N):
    static_y_subgrade: float  # used for wheels beyond the ends of the model
    girder_mid_z: np.ndarray  # (spans, N) mode shape at mid-span, vertical
    girder_mid_y: np.ndarray
    girder_mid_z_qs: np.ndarray  # (spans, n_ground)
    girder_mid_y_qs: np.ndarray
    pier_top_y: np.ndarray  # (piers, N) lateral mode shape at the pier tops
    pier_top_y_qs: np.ndarray  # (piers, n_ground)

    @property
    def n_modes(self) -> int:
        return self.omega.size


def _mid_rows(structure: Structure, key_w: str, key_t: str, mat) -> np.ndarray:
    """Rows of ``mat`` (per DOF) interpolated at mid-span of each girder."""
    rows = []
    for g in structure.girder_dofs:
        n = g[key_w].size - 1
        e = n // 2
        xi = n / 2 - e
        w = shape_functions(np.array(xi), structure.h_m)
        d = [g[key_w][e], g[key_t][e], g[key_w][e + 1], g[key_t][e + 1]]
        rows.append(w @ mat[d])
    return np.array(rows)


def build_modal(
    structure: Structure,
    track: Track,
    f_cut_hz: float = 80.0,
    zeta: float = 0.03,
    max_modes: int = 400,
    first_count: int = 240,
    progress=None,
) -> ModalStructure:
    """``progress(1)`` is called after the eigen-solution and after the static influence
    solutions (a progress bar's update). The eigen-solution asks for ``first_count`` modes,
    doubled (to at most ``max_modes``) until the highest passes ``f_cut_hz``: the packaged
    bridge has 200-240 below 80 Hz whatever its approach length, and each round is a solution
    from the start (60 and 120 modes first cost a third more)."""
    m, k = structure.mass.tocsc(), structure.stiffness.tocsc()
    count = min(first_count, max_modes)
    while True:  # enough modes to pass the cut-off frequency
        # a fixed start vector: ARPACK otherwise starts at random, and within the clusters of
        # nearly equal girder modes the basis (and the last bits of every result) would
        # change from process to process
        v0 = np.random.default_rng(0).standard_normal(k.shape[0])
        w2, phi = eigsh(k, k=min(count, max_modes), M=m, sigma=-1.0, which="LM", v0=v0)
        order = np.argsort(w2)
        w2, phi = w2[order], phi[:, order]
        if np.sqrt(w2[-1]) / (2 * np.pi) > f_cut_hz or count >= max_modes:
            break
        count = min(2 * count, max_modes)
    keep = np.sqrt(np.maximum(w2, 0)) / (2 * np.pi) <= f_cut_hz
    w2, phi = w2[keep], phi[:, keep]
    omega = np.sqrt(w2)
    if progress:
        progress(1)
    lu = splu(k)
    t_qs = -np.column_stack(
        [
            lu.solve(np.asarray(structure.k_support[:, j].todense()).ravel())
            for j in range(structure.k_support.shape[1])
        ]
    )
    if progress:
        progress(1)
    participation = phi.T @ (structure.mass @ t_qs)
    n_line = structure.line_x_m.size
    rail_shapes = np.zeros((2, 2, n_line, 2, omega.size))
    rail_infl = np.zeros((2, 2, n_line, 2, t_qs.shape[1]))
    for a, side in enumerate(SIDES):
        for b, d in enumerate(DIRECTIONS):
            w_idx, t_idx = structure.rail_dofs[(side, d)]
            rail_shapes[a, b, :, 0] = phi[w_idx]
            rail_shapes[a, b, :, 1] = phi[t_idx]
            rail_infl[a, b, :, 0] = t_qs[w_idx]
            rail_infl[a, b, :, 1] = t_qs[t_idx]

    def compliance(direction: str, x_m: float, residual_only: bool) -> float:
        """Static (or residual) compliance averaged over a rail element (fastener to
        mid-bay), for a unit force on the left rail."""
        w_idx, t_idx = structure.rail_dofs[("left", direction)]
        u = (x_m - structure.line_x_m[0]) / structure.h_m
        e = int(np.floor(u))
        values = []
        for xi in (0.0, 0.25, 0.5):
            n = np.zeros(structure.n_dofs)
            dofs = [w_idx[e], t_idx[e], w_idx[e + 1], t_idx[e + 1]]
            n[dofs] = shape_functions(np.array(xi), structure.h_m)
            static = n @ lu.solve(n)
            modal = np.sum((phi.T @ n) ** 2 / w2) if residual_only else 0.0
            values.append(static - modal)
        return float(np.mean(values))

    pier_tops = np.array(
        [
            b.translations[-1]
            for name, b in sorted(structure.blocks.items())
            if b.component == "pier"
        ],
        dtype=int,
    )
    mid_bridge = (
        structure.span_starts_m[len(structure.span_starts_m) // 2] + structure.span_length_m / 2
    )
    sub = structure.line_x_m[0] + 0.25 * (structure.span_starts_m[0] - structure.line_x_m[0])
    return ModalStructure(
        structure,
        track,
        omega,
        zeta,
        rail_shapes,
        rail_infl,
        participation,
        compliance("z", mid_bridge, True),
        compliance("y", mid_bridge, True),
        compliance("z", sub, True),
        compliance("y", sub, True),
        compliance("z", sub, False),
        compliance("y", sub, False),
        _mid_rows(structure, "z_w", "z_t", phi),
        _mid_rows(structure, "y_w", "y_t", phi),
        _mid_rows(structure, "z_w", "z_t", t_qs),
        _mid_rows(structure, "y_w", "y_t", t_qs),
        phi[pier_tops],
        t_qs[pier_tops],
    )
