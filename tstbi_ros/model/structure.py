"""Finite-element model of the slab track on the bridge (Zeng et al. 2015 section 2.2), linear:
two rails and the slab as Euler-Bernoulli beams in the vertical and lateral planes, rails on
discrete fasteners, slab on continuous CA mortar over the girders and over the subgrade of the
approaches, simply supported box girders (vertical and lateral bending, St Venant torsion) on
bearings, and piers bending laterally, fixed at their foundations. The longitudinal motion is
neglected, as in Zeng et al. 2015.

Frame: x along the line, y lateral to the left, z up; a rotation theta_x moves a point at
(y, z) from the axis by (-z theta_x, y theta_x). All nodes of rails, slab and girders lie on
one grid of spacing h = span / round(span / element_length) (0.6275 m for 32 m spans: the
fasteners are placed at the girder nodes). Matrices are sparse (CSR), in SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from tstbi_ros.model import beam
from tstbi_ros.model.params import Bridge, Track


@dataclass(frozen=True)
class Block:
    """A group of DOFs: ``component`` girder / pier / track, ``direction`` vertical /
    lateral / torsional; ``translations`` are the indices of its displacement DOFs."""

    name: str
    component: str
    direction: str
    dofs: np.ndarray
    translations: np.ndarray
    x_m: np.ndarray  # coordinate of each translation DOF along the line (or height, piers)


@dataclass(frozen=True)
class Structure:
    """M and K over the free DOFs; ``k_support`` couples them to the ground DOFs of the
    supports (support s = abutment 0, piers 1..spans-1, abutment ``spans``; per support a
    lateral y and a vertical z ground displacement, in that order)."""

    mass: sp.csr_matrix
    stiffness: sp.csr_matrix
    k_support: sp.csr_matrix  # (n_free, 2 * n_supports)
    blocks: dict[str, Block]
    line_x_m: np.ndarray  # grid of the rail / slab nodes, spacing h
    h_m: float
    span_starts_m: np.ndarray
    span_length_m: float
    rail_dofs: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]  # (side, z|y) -> (w, t)
    girder_dofs: list[dict[str, np.ndarray]]  # per span: z_w, z_t, y_w, y_t, rx
    support_of_line_node: np.ndarray  # ground support under each line node (approaches)

    @property
    def n_dofs(self) -> int:
        return self.mass.shape[0]

    @property
    def n_supports(self) -> int:
        return self.k_support.shape[1] // 2

    @property
    def bridge_end_m(self) -> float:
        """Chainage of the far abutment (the bridge runs from 0 to here)."""
        return float(self.span_starts_m[-1] + self.span_length_m)


class _Assembler:
    def __init__(self) -> None:
        self.n = 0
        self._m: list[tuple[np.ndarray, np.ndarray]] = []
        self._k: list[tuple[np.ndarray, np.ndarray]] = []

    def new(self, count: int) -> np.ndarray:
        ids = np.arange(self.n, self.n + count)
        self.n += count
        return ids

    def add(self, dofs: np.ndarray, m: np.ndarray | None, k: np.ndarray | None) -> None:
        if m is not None:
            self._m.append((dofs, m))
        if k is not None:
            self._k.append((dofs, k))

    def spring(self, dofs: list[int], coeffs: list[float], k: float) -> None:
        """A spring whose elongation is sum_i coeffs_i u[dofs_i] (energy k e^2 / 2)."""
        live = [(d, c) for d, c in zip(dofs, coeffs, strict=True) if d >= 0 and c != 0]
        if not live:
            return
        d = np.array([p[0] for p in live])
        c = np.array([p[1] for p in live])
        self._k.append((d, k * np.outer(c, c)))

    def beam(
        self, nodes_w: np.ndarray, nodes_t: np.ndarray, ei: float, mass: float, h: float
    ) -> None:
        ke = beam.stiffness(ei, h)
        me = beam.consistent_mass(mass, h)
        for e in range(nodes_w.size - 1):
            dofs = np.array([nodes_w[e], nodes_t[e], nodes_w[e + 1], nodes_t[e + 1]])
            self.add(dofs, me, ke)

    def torsion(self, nodes: np.ndarray, gj: float, polar_mass: float, h: float) -> None:
        ke = gj / h * np.array([[1.0, -1.0], [-1.0, 1.0]])
        me = polar_mass * h / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
        for e in range(nodes.size - 1):
            self.add(nodes[e : e + 2], me, ke)

    def matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        def build(parts):
            rows, cols, vals = [], [], []
            for dofs, mat in parts:
                r, c = np.meshgrid(dofs, dofs, indexing="ij")
                rows.append(r.ravel())
                cols.append(c.ravel())
                vals.append(mat.ravel())
            return sp.csr_matrix(
                (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                shape=(self.n, self.n),
            )

        return build(self._m), build(self._k)


def _planar_beam_dofs(asm: _Assembler, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    ids = asm.new(2 * n_nodes)
    return ids[0::2], ids[1::2]


def build_structure(bridge: Bridge, track: Track) -> Structure:
    """Assemble M and K of rails + slab + girders + bearings + piers."""
    lay, g, br, pier = bridge.layout, bridge.girder, bridge.bearing, bridge.pier
    per_span = max(1, round(lay.span_length_m / lay.element_length_m))
    h = lay.span_length_m / per_span
    n_approach = round(lay.approach_length_m / h)
    n_line = 2 * n_approach + lay.spans * per_span + 1
    x = (np.arange(n_line) - n_approach) * h
    asm = _Assembler()
    blocks: dict[str, Block] = {}
    n_supports = lay.spans + 1
    ground = asm.new(2 * n_supports)  # support s: ground y at 2 s, ground z at 2 s + 1
    ground_y, ground_z = ground[0::2], ground[1::2]

    def add_block(name, component, direction, w, t):
        blocks[name] = Block(
            name,
            component,
            direction,
            np.concatenate([w, t]),
            w,
            x[: w.size] if component == "track" else np.array([]),
        )

    # rails and slab: beams along the whole line
    rail, fas, slab, ca = track.rail, track.fastener, track.slab, track.ca_mortar
    line_beams = {}
    for name, ei_z, ei_y, mass in (
        (
            "rail_left",
            rail.youngs_modulus_pa * rail.i_vertical_m4,
            rail.youngs_modulus_pa * rail.i_lateral_m4,
            rail.mass_per_m,
        ),
        (
            "rail_right",
            rail.youngs_modulus_pa * rail.i_vertical_m4,
            rail.youngs_modulus_pa * rail.i_lateral_m4,
            rail.mass_per_m,
        ),
        (
            "slab",
            slab.youngs_modulus_pa * slab.i_vertical_m4,
            slab.youngs_modulus_pa * slab.i_lateral_m4,
            slab.mass_per_m,
        ),
    ):
        wz, tz = _planar_beam_dofs(asm, n_line)
        wy, ty = _planar_beam_dofs(asm, n_line)
        asm.beam(wz, tz, ei_z, mass, h)
        asm.beam(wy, ty, ei_y, mass, h)
        add_block(f"{name}_z", "track", "vertical", wz, tz)
        add_block(f"{name}_y", "track", "lateral", wy, ty)
        line_beams[name] = (wz, wy)
    slab_z, slab_y = line_beams["slab"]
    for side in ("rail_left", "rail_right"):  # fasteners at every line node
        rz, ry = line_beams[side]
        for j in range(n_line):
            asm.spring([rz[j], slab_z[j]], [1.0, -1.0], fas.vertical_stiffness_n_per_m)
            asm.spring([ry[j], slab_y[j]], [1.0, -1.0], fas.lateral_stiffness_n_per_m)

    # girders, one per span, and the CA mortar from the slab to the girder or the ground
    ei_gz = g.youngs_modulus_pa * g.i_vertical_m4
    ei_gy = g.youngs_modulus_pa * g.i_lateral_m4
    gj = g.youngs_modulus_pa / (2 * (1 + g.poisson_ratio)) * g.torsion_constant_m4
    polar = g.mass_per_m * g.polar_radius_of_gyration_m**2
    girders = []
    on_girder = np.zeros(n_line, bool)
    for s in range(lay.spans):
        wz, tz = _planar_beam_dofs(asm, per_span + 1)
        wy, ty = _planar_beam_dofs(asm, per_span + 1)
        rx = asm.new(per_span + 1)
        asm.beam(wz, tz, ei_gz, g.mass_per_m, h)
        asm.beam(wy, ty, ei_gy, g.mass_per_m, h)
        asm.torsion(rx, gj, polar, h)
        blocks[f"girder{s:02d}_z"] = Block(
            f"girder{s:02d}_z",
            "girder",
            "vertical",
            np.concatenate([wz, tz]),
            wz,
            x[n_approach + s * per_span + np.arange(per_span + 1)],
        )
        blocks[f"girder{s:02d}_y"] = Block(
            f"girder{s:02d}_y",
            "girder",
            "lateral",
            np.concatenate([wy, ty]),
            wy,
            blocks[f"girder{s:02d}_z"].x_m,
        )
        blocks[f"girder{s:02d}_rx"] = Block(
            f"girder{s:02d}_rx", "girder", "torsional", rx, rx, blocks[f"girder{s:02d}_z"].x_m
        )
        girders.append((wz, wy, rx))
        for i in range(per_span + 1):
            j = n_approach + s * per_span + i
            on_girder[j] = True
            trib = h / 2 if i in (0, per_span) else h
            asm.spring([slab_z[j], wz[i]], [1.0, -1.0], ca.vertical_stiffness_n_per_m2 * trib)
            # the deck surface moves laterally by v - top * theta_x
            asm.spring(
                [slab_y[j], wy[i], rx[i]],
                [1.0, -1.0, g.top_above_centroid_m],
                ca.lateral_stiffness_n_per_m2 * trib,
            )
    support_of_node = np.where(x < lay.span_length_m * lay.spans / 2, 0, lay.spans)
    for j in np.flatnonzero(~on_girder).tolist():  # approaches: slab on mortar on the subgrade
        trib = h / 2 if j in (0, n_line - 1) else h
        gs = int(support_of_node[j])  # the subgrade moves with the ground at the nearer abutment
        asm.spring([slab_z[j], ground_z[gs]], [1.0, -1.0], ca.vertical_stiffness_n_per_m2 * trib)
        asm.spring([slab_y[j], ground_y[gs]], [1.0, -1.0], ca.lateral_stiffness_n_per_m2 * trib)

    # piers between spans: lateral bending, base fixed (its DOFs are not created)
    n_pier_el = max(1, round(pier.height_m / pier.element_length_m))
    hp = pier.height_m / n_pier_el
    ei_p = pier.youngs_modulus_pa * pier.i_lateral_m4
    tops = {}
    for p in range(1, lay.spans):
        v, phi = _planar_beam_dofs(asm, n_pier_el)  # nodes 1..n; node 0 = the foundation
        # the foundation moves laterally with the ground; its rotation is fixed (-1: none)
        vv = np.concatenate([[ground_y[p]], v])
        pp = np.concatenate([[-1], phi])
        ke, me = beam.stiffness(ei_p, hp), beam.consistent_mass(pier.mass_per_m, hp)
        for e in range(n_pier_el):
            dofs = np.array([vv[e], pp[e], vv[e + 1], pp[e + 1]])
            keep = dofs >= 0
            asm.add(dofs[keep], me[np.ix_(keep, keep)], ke[np.ix_(keep, keep)])
        blocks[f"pier{p:02d}_y"] = Block(
            f"pier{p:02d}_y",
            "pier",
            "lateral",
            np.concatenate([v, phi]),
            v,
            np.arange(1, n_pier_el + 1) * hp,
        )
        tops[p] = (int(v[-1]), int(phi[-1]))

    # bearings: two per girder end at y = +-b, e below the centroid
    e_b, b = g.centroid_above_bearing_m, br.half_spacing_m
    for s_i, (wz, wy, rx) in enumerate(girders):
        for end, support in ((0, s_i), (per_span, s_i + 1)):
            # abutments: the ground itself; piers: the top, axially rigid (vertical = ground)
            v_top, phi_top = tops.get(support, (int(ground_y[support]), -1))
            for y_b in (b, -b):
                # girder: w + y_b theta_x; support: z_ground + y_b theta_p, theta_p = -dv/dz
                asm.spring(
                    [wz[end], rx[end], ground_z[support], phi_top],
                    [1.0, y_b, -1.0, y_b],
                    br.vertical_stiffness_n_per_m,
                )
                # girder: v + e theta_x at the bearing; support: v_top
                asm.spring(
                    [wy[end], rx[end], v_top], [1.0, e_b, -1.0], br.lateral_stiffness_n_per_m
                )
    m_all, k_all = asm.matrices()
    shift = 2 * n_supports  # free DOF i of the partition is global DOF i + shift
    free = np.arange(shift, asm.n)
    m = m_all[free][:, free].tocsr()
    k = k_all[free][:, free].tocsr()
    k_fs = k_all[free][:, ground].tocsr()

    def local(a):
        return np.asarray(a) - shift

    blocks = {
        name: Block(
            bl.name, bl.component, bl.direction, local(bl.dofs), local(bl.translations), bl.x_m
        )
        for name, bl in blocks.items()
    }
    rail_dofs = {}
    for side in ("left", "right"):
        for d in ("z", "y"):
            blk = blocks[f"rail_{side}_{d}"]
            n = blk.translations.size
            rail_dofs[(side, d)] = (blk.dofs[:n], blk.dofs[n:])
    girder_dofs = []
    for i in range(lay.spans):
        zb, yb, rb = (
            blocks[f"girder{i:02d}_z"],
            blocks[f"girder{i:02d}_y"],
            blocks[f"girder{i:02d}_rx"],
        )
        n = per_span + 1
        girder_dofs.append(
            {
                "z_w": zb.dofs[:n],
                "z_t": zb.dofs[n:],
                "y_w": yb.dofs[:n],
                "y_t": yb.dofs[n:],
                "rx": rb.dofs,
            }
        )
    spans = np.arange(lay.spans) * lay.span_length_m
    return Structure(
        m, k, k_fs, blocks, x, h, spans, lay.span_length_m, rail_dofs, girder_dofs, support_of_node
    )
