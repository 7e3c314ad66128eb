"""Named unit conversions and the one scaling object between SI and nondimensional values.

All quantities inside flexantenna are SI.  Millimetres and degrees appear only at the
edges (configuration files, the command line, plots) through the constants below, e.g.
``475 * MM`` or ``angle_deg * DEG``.

Nondimensional values (suffix ``_nd``) are made only by :meth:`Scales.to_nd` and turned
back only by :meth:`Scales.from_nd`.  The scales are those of the paper (Sec. 3.1):

* time ``T = sqrt(rho L^4 / EI)``, ``tau = t / T``, ``w = omega T``;
* length ``L`` (position ``chi = x / L``, deflection ``zeta = z / L``);
* force ``rho L^2 / T^2``, torque ``rho L^3 / T^2``, mass ``rho L``;
* acceleration ``L / T^2`` (so ``g_nd = g T^2 / L``);
* stiffness of a contacted object ``EI / L^3`` (``k_nd = k L^3 / EI = k T^2 / (rho L)``);
* rotational inertia ``rho L^3``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, TypeVar

import numpy as np
from numpy.typing import NDArray

from .errors import UserError

__all__ = ["DEG", "G_STANDARD_M_S2", "MM", "Quantity", "Scales"]

MM: float = 1e-3
"""One millimetre in metres."""
DEG: float = math.pi / 180.0
"""One degree in radians."""
G_STANDARD_M_S2: float = 9.81
"""Gravitational acceleration used by default (m/s^2)."""

Quantity = Literal[
    "time",
    "frequency",
    "length",
    "force",
    "torque",
    "mass",
    "acceleration",
    "stiffness",
    "inertia",
    "velocity",
    "angular_velocity",
    "angular_velocity_squared",
]

_ArrayOrFloat = TypeVar("_ArrayOrFloat", float, NDArray[np.float64])


@dataclass(frozen=True)
class Scales:
    """Dimensional <-> nondimensional conversion for one beam.

    Parameters
    ----------
    length_m : float
        Beam length ``L`` (m).
    linear_density_kg_m : float
        Mass per unit length ``rho`` (kg/m).
    flexural_rigidity_nm2 : float
        Flexural rigidity ``EI`` (N m^2).
    """

    length_m: float
    linear_density_kg_m: float
    flexural_rigidity_nm2: float

    def __post_init__(self) -> None:
        for name in ("length_m", "linear_density_kg_m", "flexural_rigidity_nm2"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise UserError(f"Scales: {name}={value!r} must be a finite number > 0")

    @property
    def time_s(self) -> float:
        """Time scale ``T = sqrt(rho L^4 / EI)`` (s)."""
        return math.sqrt(self.linear_density_kg_m * self.length_m**4 / self.flexural_rigidity_nm2)

    def factor(self, quantity: Quantity) -> float:
        """SI value of one nondimensional unit of ``quantity``."""
        L, rho, T = self.length_m, self.linear_density_kg_m, self.time_s
        factors: dict[str, float] = {
            "time": T,
            "frequency": 1.0 / T,
            "angular_velocity": 1.0 / T,
            "angular_velocity_squared": 1.0 / T**2,
            "length": L,
            "velocity": L / T,
            "force": rho * L**2 / T**2,
            "torque": rho * L**3 / T**2,
            "mass": rho * L,
            "acceleration": L / T**2,
            "stiffness": self.flexural_rigidity_nm2 / L**3,
            "inertia": rho * L**3,
        }
        try:
            return factors[quantity]
        except KeyError:
            raise UserError(f"Scales.factor: {quantity=} is not one of {sorted(factors)}") from None

    def to_nd(self, value_si: _ArrayOrFloat, quantity: Quantity) -> _ArrayOrFloat:
        """Convert an SI value (float or array) of ``quantity`` to nondimensional.

        Parameters
        ----------
        value_si : float or ndarray
            The SI value.
        quantity : Quantity
            What it is (``'torque'``, ``'frequency'``, ...).
        """
        return value_si / self.factor(quantity)

    def from_nd(self, value_nd: _ArrayOrFloat, quantity: Quantity) -> _ArrayOrFloat:
        """Convert a nondimensional value (float or array) of ``quantity`` to SI.

        Parameters
        ----------
        value_nd : float or ndarray
            The nondimensional value.
        quantity : Quantity
            What it is (``'torque'``, ``'frequency'``, ...).
        """
        return value_nd * self.factor(quantity)
