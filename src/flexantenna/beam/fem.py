"""Hermite-cubic Euler-Bernoulli finite elements with consistent mass, in SI units.

The second, independent route to the beam's frequencies (it converges to
:mod:`.exact` as the mesh is refined), and the structural core of the digital twin.
DOFs per node: transverse displacement ``v`` (m) and slope ``theta`` (rad); node 0 is the
clamp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ..params.robot import BeamParams

__all__ = ["BeamMesh", "element_matrices"]

FloatArray = NDArray[np.float64]


def element_matrices(
    length_m: float, flexural_rigidity_nm2: float, linear_density_kg_m: float
) -> tuple[FloatArray, FloatArray]:
    """Stiffness and consistent mass of one element; DOFs ``(v1, th1, v2, th2)``, (4, 4) each.

    Parameters
    ----------
    length_m : float
        The element's length (m).
    flexural_rigidity_nm2 : float
        ``EI`` (N m^2).
    linear_density_kg_m : float
        Mass per unit length (kg/m).
    """
    h = length_m
    k = (
        flexural_rigidity_nm2
        / h**3
        * np.array(
            [
                [12.0, 6 * h, -12.0, 6 * h],
                [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                [-12.0, -6 * h, 12.0, -6 * h],
                [6 * h, 2 * h * h, -6 * h, 4 * h * h],
            ]
        )
    )
    m = (
        linear_density_kg_m
        * h
        / 420.0
        * np.array(
            [
                [156.0, 22 * h, 54.0, -13 * h],
                [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                [54.0, 13 * h, 156.0, -22 * h],
                [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
            ]
        )
    )
    return k, m


@dataclass(frozen=True)
class BeamMesh:
    """A clamped-free rod meshed with Hermite elements.

    Attributes
    ----------
    beam : BeamParams
        The rod.
    nodes_m : ndarray, shape (n_nodes,)
        Node positions from the clamp (m), increasing, first 0, last ``L``.
    stiffness : ndarray, shape (2 n_nodes - 2, 2 n_nodes - 2)
        Assembled stiffness (N/m, N, N m) on the free DOFs (clamp removed).
    mass : ndarray, shape like ``stiffness``
        Consistent mass matrix (kg, kg m, kg m^2).
    translation_load_kg : ndarray, shape (2 n_nodes - 2,)
        Consistent nodal load of a unit uniform transverse acceleration (kg, kg m): the
        full mass matrix times a rigid translation, taken before the clamp is removed.
    mass_full : ndarray, shape (2 n_nodes, 2 n_nodes)
        Mass matrix including the clamp node's DOFs (for base motion).
    """

    beam: BeamParams
    nodes_m: FloatArray
    stiffness: FloatArray
    mass: FloatArray
    translation_load_kg: FloatArray
    mass_full: FloatArray

    @classmethod
    def build(cls, beam: BeamParams, n_elements: int, *, extra_nodes_m: ArrayLike = ()) -> BeamMesh:
        """Uniform mesh of ``n_elements`` elements, plus nodes at ``extra_nodes_m`` (m).

        Parameters
        ----------
        beam : BeamParams
            The rod (length, EI, linear density).
        n_elements : int
            Uniform elements along the rod, >= 1.
        extra_nodes_m : array_like
            More node positions (m) in (0, L] (e.g. a contact point).
        """
        if n_elements < 1:
            raise ValueError(f"{n_elements=} must be >= 1")
        L = beam.length_m
        extra = np.atleast_1d(np.asarray(extra_nodes_m, dtype=float))
        if np.any((extra <= 0) | (extra > L)):
            raise ValueError(f"extra_nodes_m={extra_nodes_m!r} must lie in (0, L={L}]")
        nodes = np.unique(np.concatenate([np.linspace(0.0, L, n_elements + 1), extra]))
        # Merge nodes closer than 1e-9 L (an extra node on a mesh node).
        keep = np.concatenate([[True], np.diff(nodes) > 1e-9 * L])
        nodes = nodes[keep]
        nodes[-1] = L
        ndof = 2 * nodes.size
        K = np.zeros((ndof, ndof))
        M = np.zeros((ndof, ndof))
        for e, h in enumerate(np.diff(nodes)):
            ke, me = element_matrices(h, beam.flexural_rigidity_nm2, beam.linear_density_kg_m)
            sl = slice(2 * e, 2 * e + 4)
            K[sl, sl] += ke
            M[sl, sl] += me
        translation = np.zeros(ndof)
        translation[0::2] = 1.0
        return cls(beam, nodes, K[2:, 2:], M[2:, 2:], (M @ translation)[2:], M)

    def node_index(self, x_m: float) -> int:
        """Index of the node at ``x_m`` (must be a mesh node)."""
        i = int(np.argmin(np.abs(self.nodes_m - x_m)))
        if abs(self.nodes_m[i] - x_m) > 1e-9 * self.beam.length_m:
            raise ValueError(f"{x_m=} is not a mesh node; add it with extra_nodes_m")
        return i

    def shape_vector(self, x_m: float) -> FloatArray:
        """Row ``N`` with ``v(x) = N . q`` for the free DOFs ``q`` (Hermite interpolation)."""
        L = self.beam.length_m
        if not 0.0 <= x_m <= L * (1 + 1e-12):
            raise ValueError(f"{x_m=} must lie on the rod [0, {L}]")
        e = int(np.clip(np.searchsorted(self.nodes_m, x_m) - 1, 0, self.nodes_m.size - 2))
        h = self.nodes_m[e + 1] - self.nodes_m[e]
        xi = (x_m - self.nodes_m[e]) / h
        n = np.array(
            [
                1 - 3 * xi**2 + 2 * xi**3,
                h * (xi - 2 * xi**2 + xi**3),
                3 * xi**2 - 2 * xi**3,
                h * (xi**3 - xi**2),
            ]
        )
        full = np.zeros(2 * self.nodes_m.size)
        full[2 * e : 2 * e + 4] = n
        out: FloatArray = full[2:]
        return out

    def dof_v(self, node: int) -> int:
        """Index of the displacement DOF of ``node`` in the free-DOF vectors (node >= 1)."""
        return 2 * node - 2

    def frequencies_rad_s(self, *, pinned_at_m: float | None = None, modes: int = 3) -> FloatArray:
        """Lowest natural frequencies (rad/s), free or with zero deflection at ``pinned_at_m``.

        Parameters
        ----------
        pinned_at_m : float, optional
            A node (m) held at zero deflection (a rigid contact); free if None.
        modes : int
            How many of the lowest frequencies.
        """
        K, M = self.stiffness, self.mass
        if pinned_at_m is not None:
            keep = np.ones(K.shape[0], dtype=bool)
            keep[self.dof_v(self.node_index(pinned_at_m))] = False
            K, M = K[np.ix_(keep, keep)], M[np.ix_(keep, keep)]
        vals = scipy.linalg.eigh(K, M, eigvals_only=True, subset_by_index=[0, modes - 1])
        out: FloatArray = np.sqrt(vals)
        return out

    def static_deflection_m(self, load_n: FloatArray) -> FloatArray:
        """Static DOFs (m, rad) under the nodal load vector ``load_n`` (free DOFs)."""
        out: FloatArray = np.asarray(np.linalg.solve(self.stiffness, load_n), dtype=np.float64)
        return out

    def gravity_load_n(self, accel_m_s2: float) -> FloatArray:
        """Consistent nodal load of a uniform transverse acceleration field (N, N m)."""
        out: FloatArray = self.translation_load_kg * accel_m_s2
        return out
