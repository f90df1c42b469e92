"""Compiled inner loops (numba, nogil) of the time integration, each beside the numpy
expression it replaces (tested against it in tests/model/test_kernels.py)."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True, fastmath=False)
def wheel_rows(
    table: np.ndarray, element: np.ndarray, weights: np.ndarray, out: np.ndarray
) -> None:
    """out[c, i, :] = sum_k weights[i, k] * row_k for the Hermite DOFs of wheel i's rail
    element in combination c: rows (e, w), (e, theta), (e + 1, w), (e + 1, theta).

    table: (C, n_nodes, 2, N); element: (n,); weights: (n, 4); out: (C, n, N).
    """
    n_comb, _, _, n_cols = table.shape
    for c in range(n_comb):
        for i in range(element.size):
            e = element[i]
            w0, w1, w2, w3 = weights[i, 0], weights[i, 1], weights[i, 2], weights[i, 3]
            for k in range(n_cols):
                out[c, i, k] = (
                    w0 * table[c, e, 0, k]
                    + w1 * table[c, e, 1, k]
                    + w2 * table[c, e + 1, 0, k]
                    + w3 * table[c, e + 1, 1, k]
                )


def wheel_rows_numpy(table: np.ndarray, element: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The numpy twin of :func:`wheel_rows`."""
    rows = np.stack(
        [
            table[:, element, 0],
            table[:, element, 1],
            table[:, element + 1, 0],
            table[:, element + 1, 1],
        ],
        axis=2,
    )  # (C, n, 4, N)
    return np.einsum("ik,cikn->cin", weights, rows)


@nb.njit(cache=True, nogil=True)
def irregularity_at(
    x0: float,
    dx: float,
    profiles: np.ndarray,
    xs: np.ndarray,
    b0: float,
    speed: float,
    out: np.ndarray,
) -> None:
    """Rail irregularities under the wheelsets at chainages ``xs``: out rows zl, zr, yl, yr,
    dyl/dt, dyr/dt (m, m/s), from the four profiles (vertical, alignment, cross-level angle,
    gauge) sampled at x0 + i dx, linearly interpolated (zero outside the sample); the rate is
    the interpolant's slope times the speed."""
    n = profiles.shape[1]
    for i in range(xs.size):
        s = (xs[i] - x0) / dx
        if s < 0.0 or s >= n - 1:
            for r in range(6):
                out[r, i] = 0.0
            continue
        k = int(s)
        w = s - k
        zv = (1 - w) * profiles[0, k] + w * profiles[0, k + 1]
        ya = (1 - w) * profiles[1, k] + w * profiles[1, k + 1]
        th = (1 - w) * profiles[2, k] + w * profiles[2, k + 1]
        ga = (1 - w) * profiles[3, k] + w * profiles[3, k + 1]
        dya = (profiles[1, k + 1] - profiles[1, k]) / dx * speed
        dga = (profiles[3, k + 1] - profiles[3, k]) / dx * speed
        out[0, i] = zv + b0 * th
        out[1, i] = zv - b0 * th
        out[2, i] = ya + 0.5 * ga
        out[3, i] = ya - 0.5 * ga
        out[4, i] = dya + 0.5 * dga
        out[5, i] = dya - 0.5 * dga


@nb.njit(cache=True, nogil=True, inline="always")
def hermite_weights(xi: float, h: float):
    """Cubic Hermite weights (w0, w1, w2, w3) of the displacements and slopes at the two ends
    of an element of length h, at the local coordinate xi in [0, 1]."""
    return (
        1 - 3 * xi * xi + 2 * xi**3,
        h * (xi - 2 * xi * xi + xi**3),
        3 * xi * xi - 2 * xi**3,
        h * (-(xi * xi) + xi**3),
    )


@nb.njit(cache=True, nogil=True, inline="always")
def grid_element(x: float, x0: float, h: float, n_nodes: int):
    """The element of a point ``x`` on the grid x0 + i h of ``n_nodes`` nodes and the point's
    local coordinate in it (0..1; the last node belongs to the last element); element -1
    beyond the grid."""
    u = (x - x0) / h
    if u < 0.0 or u > n_nodes - 1:
        return -1, 0.0
    e = min(int(u), n_nodes - 2)
    return e, u - e


@nb.njit(cache=True, nogil=True)
def hermite_points(
    x: np.ndarray, x0: float, h: float, n_nodes: int, element: np.ndarray, weights: np.ndarray
) -> None:
    """Element index and Hermite weights of points x on a grid x0 + i h (clamped to it);
    points beyond the grid get zero weights."""
    for i in range(x.size):
        e, xi = grid_element(x[i], x0, h, n_nodes)
        if e < 0:
            element[i] = 0
            for k in range(4):
                weights[i, k] = 0.0
            continue
        element[i] = e
        w = hermite_weights(xi, h)
        for k in range(4):
            weights[i, k] = w[k]


@nb.njit(cache=True, nogil=True)
def zhai_predict(
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    a_prev: np.ndarray,
    dt: float,
    psi: float,
    phi: float,
) -> None:
    """Zhai's explicit two-step update in place (flat arrays):
    x += v dt + (1/2 + psi) a dt^2 - psi a_prev dt^2;  v += (1 + phi) a dt - phi a_prev dt."""
    for i in range(x.size):
        x[i] += v[i] * dt + ((0.5 + psi) * a[i] - psi * a_prev[i]) * dt * dt
        v[i] += ((1 + phi) * a[i] - phi * a_prev[i]) * dt


@nb.njit(cache=True, nogil=True)
def track_peaks(p, q, h, cb_y, cb_z, g_z, g_y, ga_z, ga_y, pier_y, p_static, floor, peaks) -> int:
    """Running peaks (in place): peaks = [|Q| / max(P, floor P_st) (an unloaded wheel under
    lateral force keeps a large Q/P; ``measurement.py``),
    unloading (P_st - P) / P_st, |H|, |car-body a_y|, |car-body a_z|, |girder w|, |girder v|,
    |girder a_z|, |girder a_y|, |pier top v|]. Returns 1 if a wheel has lifted off."""
    lifted = 0
    for i in range(p.size):
        if p[i] == 0.0:
            lifted = 1
        peaks[0] = max(peaks[0], abs(q[i]) / max(p[i], floor * p_static[i]))
        peaks[1] = max(peaks[1], (p_static[i] - p[i]) / p_static[i])
    for i in range(h.size):
        peaks[2] = max(peaks[2], abs(h[i]))
    for i in range(cb_y.size):
        peaks[3] = max(peaks[3], abs(cb_y[i]))
        peaks[4] = max(peaks[4], abs(cb_z[i]))
    for i in range(g_z.size):
        peaks[5] = max(peaks[5], abs(g_z[i]))
        peaks[6] = max(peaks[6], abs(g_y[i]))
        peaks[7] = max(peaks[7], abs(ga_z[i]))
        peaks[8] = max(peaks[8], abs(ga_y[i]))
    for i in range(pier_y.size):
        peaks[9] = max(peaks[9], abs(pier_y[i]))
    return lifted


@nb.njit(cache=True, nogil=True, fastmath=True)
def vehicle_accelerations(x, v, k, c, m, gravity, fw, ws_index, out) -> None:
    """Car accelerations a = (g + f_wheels - K x - C v) / m, car by car (dense 31 x 31
    suspension blocks); fw (n_cars * 4, 4) are the wheelsets' generalised contact forces
    placed at ``ws_index`` (4, 4) within each car."""
    n_cars, n = x.shape
    for car in range(n_cars):
        for i in range(n):
            acc = gravity[car, i]
            for j in range(n):
                acc -= k[car, i, j] * x[car, j] + c[car, i, j] * v[car, j]
            out[car, i] = acc
        for w in range(4):
            for d in range(4):
                out[car, ws_index[w, d]] += fw[4 * car + w, d]
        for i in range(n):
            out[car, i] /= m[car, i]


@nb.njit(cache=True, nogil=True, fastmath=True)
def modal_accelerations(
    rows, p, q_lat, participation, ag, q, qd, two_zeta_omega, omega2, out
) -> None:
    """qdd = -(rows_lz^T P_l + rows_rz^T P_r + rows_ly^T Q_l + rows_ry^T Q_r)
    - Gamma a_g - 2 zeta w qd - w^2 q; rows (4, n_ws, N), p and q_lat (2 n_ws) interleaved."""
    n_modes = q.size
    n_ws = rows.shape[1]
    for k in range(n_modes):
        acc = -two_zeta_omega[k] * qd[k] - omega2[k] * q[k]
        for g in range(ag.size):
            acc -= participation[k, g] * ag[g]
        out[k] = acc
    for w in range(n_ws):
        pl, pr, ql, qr = p[2 * w], p[2 * w + 1], q_lat[2 * w], q_lat[2 * w + 1]
        for k in range(n_modes):
            out[k] -= (
                rows[0, w, k] * pl + rows[2, w, k] * pr + rows[1, w, k] * ql + rows[3, w, k] * qr
            )
