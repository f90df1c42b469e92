"""Euler-Bernoulli beam elements (Hermite cubics) and their assembly.

Per element of length L in one bending plane, DOFs (w1, theta1, w2, theta2):
K = EI / L^3 [[12, 6L, -12, 6L], [6L, 4L^2, -6L, 2L^2], [-12, -6L, 12, -6L],
[6L, 2L^2, -6L, 4L^2]]; consistent mass M = m L / 420 [[156, 22L, 54, -13L], [22L, 4L^2,
13L, -3L^2], [54, 13L, 156, -22L], [-13L, -3L^2, -22L, 4L^2]] (Przemieniecki). Shape functions
give the work-equivalent nodal loads of a point force anywhere on the element.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def stiffness(ei: float, length: float) -> np.ndarray:
    """4 x 4 bending stiffness of one element (N/m, N, N m)."""
    L = length
    return (
        ei
        / L**3
        * np.array(
            [
                [12.0, 6 * L, -12.0, 6 * L],
                [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                [-12.0, -6 * L, 12.0, -6 * L],
                [6 * L, 2 * L * L, -6 * L, 4 * L * L],
            ]
        )
    )


def consistent_mass(mass_per_m: float, length: float) -> np.ndarray:
    """4 x 4 consistent mass of one element (kg, kg m, kg m^2)."""
    L = length
    return (
        mass_per_m
        * L
        / 420.0
        * np.array(
            [
                [156.0, 22 * L, 54.0, -13 * L],
                [22 * L, 4 * L * L, 13 * L, -3 * L * L],
                [54.0, 13 * L, 156.0, -22 * L],
                [-13 * L, -3 * L * L, -22 * L, 4 * L * L],
            ]
        )
    )


def shape_functions(xi: np.ndarray | float, length: float) -> np.ndarray:
    """Hermite shape functions at local coordinates xi = x / L in [0, 1]: shape (..., 4)."""
    xi = np.asarray(xi, dtype=float)
    L = length
    return np.stack(
        [
            1 - 3 * xi**2 + 2 * xi**3,
            L * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            L * (-(xi**2) + xi**3),
        ],
        axis=-1,
    )


@dataclass(frozen=True)
class BeamMesh:
    """A straight beam of ``n_elements`` equal elements over ``length_m`` in one bending
    plane: node i at x = i L / n, global DOFs (w_i, theta_i) = (2 i, 2 i + 1)."""

    length_m: float
    n_elements: int
    ei_nm2: float
    mass_per_m: float

    @property
    def element_length(self) -> float:
        return self.length_m / self.n_elements

    @property
    def n_dofs(self) -> int:
        return 2 * (self.n_elements + 1)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Assembled (M, K), dense, shape (n_dofs, n_dofs); no supports applied."""
        n = self.n_dofs
        m = np.zeros((n, n))
        k = np.zeros((n, n))
        ke = stiffness(self.ei_nm2, self.element_length)
        me = consistent_mass(self.mass_per_m, self.element_length)
        for e in range(self.n_elements):
            s = slice(2 * e, 2 * e + 4)
            k[s, s] += ke
            m[s, s] += me
        return m, k

    def load_vector(self, x_m: float, force_n: float) -> np.ndarray:
        """Work-equivalent nodal loads of a point force at ``x_m`` (zero if off the beam)."""
        f = np.zeros(self.n_dofs)
        if not 0.0 <= x_m <= self.length_m:
            return f
        le = self.element_length
        e = min(int(x_m / le), self.n_elements - 1)
        f[2 * e : 2 * e + 4] = force_n * shape_functions((x_m - e * le) / le, le)
        return f

    def simply_supported_free_dofs(self) -> np.ndarray:
        """DOFs left free by pinned supports at both ends (w = 0 at x = 0 and x = L)."""
        fixed = {0, self.n_dofs - 2}
        return np.array([d for d in range(self.n_dofs) if d not in fixed])
