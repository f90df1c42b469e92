"""The consist: cars in a row, their block-diagonal matrices and where their wheelsets are."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tstbi_ros.datafiles import DataFileError
from tstbi_ros.model.vehicle import (
    DOFS_PER_CAR,
    CarParams,
    car_matrices,
    gravity_vector,
    load_consist,
    wheelset_x_offsets,
)


@dataclass(frozen=True)
class Consist:
    """``cars`` front to back; matrices per car (n_cars, 31, 31); wheelset offsets from the
    leading axle (m, <= 0) in order front to back; g."""

    kinds: tuple[str, ...]
    cars: tuple[CarParams, ...]
    mass: np.ndarray  # (n_cars, 31) diagonal
    stiffness: np.ndarray  # (n_cars, 31, 31)
    damping: np.ndarray
    gravity: np.ndarray  # (n_cars, 31)
    axle_offsets_m: np.ndarray  # (n_wheelsets,)
    g: float

    @property
    def n_cars(self) -> int:
        return len(self.cars)

    @property
    def n_wheelsets(self) -> int:
        return 4 * self.n_cars

    @property
    def weight_n(self) -> float:
        return float(sum(c.mass_kg for c in self.cars) * self.g)

    @property
    def length_m(self) -> float:
        return float(sum(c.car_length_m for c in self.cars))

    def static_wheel_loads(self) -> np.ndarray:
        """Static load per wheel (N), (n_wheelsets * 2,): car weight / 8 each."""
        return np.repeat([c.mass_kg * self.g / 8 for c in self.cars], 8)


def build_consist(kinds: list[str] | None = None) -> Consist:
    order, params, g = load_consist()
    kinds = list(kinds or order)
    unknown = [k for k in kinds if k not in params]
    if unknown:
        raise DataFileError(
            f"car kind {unknown[0]!r} is not defined; the kinds are {', '.join(sorted(params))}"
        )
    cars = tuple(params[k] for k in kinds)
    mats = [car_matrices(c) for c in cars]
    offsets = []
    front = 0.0  # the car's front end, relative to the train's front
    for c in cars:
        centre = front - c.car_length_m / 2
        offsets.extend(centre + wheelset_x_offsets(c))
        front -= c.car_length_m
    lead = offsets[0]
    return Consist(
        tuple(kinds),
        cars,
        np.array([np.diag(m) for m, _, _ in mats]),
        np.array([k for _, k, _ in mats]),
        np.array([c_ for _, _, c_ in mats]),
        np.array([gravity_vector(c, g) for c in cars]),
        np.array(offsets) - lead,
        g,
    )


WHEELSET_BASE = 15  # first wheelset DOF within a car
DOF_Y, DOF_Z, DOF_PHI, DOF_PSI = 0, 1, 2, 3


def wheelset_dof(car_dofs: int = DOFS_PER_CAR) -> np.ndarray:
    """(4, 4) indices of the wheelsets' (y, z, phi, psi) within a car's DOFs."""
    return WHEELSET_BASE + 4 * np.arange(4)[:, None] + np.arange(4)[None, :]
