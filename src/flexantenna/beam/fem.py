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

__all__ = ["MIN_ELEMENT_FRACTION", "BeamMesh", "element_matrices"]

FloatArray = NDArray[np.float64]

MIN_ELEMENT_FRACTION = 0.1
"""No element is shorter than a tenth of the uniform one because of an extra node: an
extra node that close to a uniform node moves it, and one that close to the tip ends the
flexible mesh, the rest of the rod a rigid overhang.  (A 1e-3 L element beside 1/16 L ones
is 1e9 times stiffer: the twin's torque, a difference of inertial terms, was lost to
round-off at lc = 0.999.)"""


def _place_nodes(length_m: float, n_elements: int, extra: FloatArray) -> FloatArray:
    """The uniform nodes with ``extra`` added, no element shorter than
    ``MIN_ELEMENT_FRACTION`` of the uniform length (see there); the last node is ``L`` but
    for an overhang."""
    L = length_m
    h_min = MIN_ELEMENT_FRACTION * L / n_elements
    nodes = [float(v) for v in np.linspace(0.0, L, n_elements + 1)]
    fixed = {0.0, L}
    last = L
    for x in (float(v) for v in extra):
        if 1e-9 * L < L - x < h_min:
            last = min(last, x)  # the flexible mesh ends here; the rest is rigid
            continue
        i = int(np.argmin([abs(n - x) for n in nodes]))
        if abs(nodes[i] - x) <= 1e-9 * L:
            fixed.add(nodes[i])
        elif abs(nodes[i] - x) < h_min and nodes[i] not in fixed:
            nodes[i] = x  # move the uniform node onto it
            fixed.add(x)
        else:
            nodes.append(x)
            fixed.add(x)
    nodes.sort()
    if last < L:
        nodes = [n for n in nodes if n < last - h_min] + [last]
    return np.asarray(nodes)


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
        Node positions from the clamp (m), increasing, first 0, last ``L - overhang_m``.
    stiffness : ndarray, shape (2 n_nodes - 2, 2 n_nodes - 2)
        Assembled stiffness (N/m, N, N m) on the free DOFs (clamp removed).
    mass : ndarray, shape like ``stiffness``
        Consistent mass matrix (kg, kg m, kg m^2).
    translation_load_kg : ndarray, shape (2 n_nodes - 2,)
        Consistent nodal load of a unit uniform transverse acceleration (kg, kg m): the
        full mass matrix times a rigid translation, taken before the clamp is removed.
    mass_full : ndarray, shape (2 n_nodes, 2 n_nodes)
        Mass matrix including the clamp node's DOFs (for base motion).
    overhang_m : float
        A rigid segment beyond the last node (m): 0, or a contact point so close to the tip
        that a flexible element between them would be too short to condition
        (``MIN_ELEMENT_FRACTION``); its mass and inertia sit on the last node.
    """

    beam: BeamParams
    nodes_m: FloatArray
    stiffness: FloatArray
    mass: FloatArray
    translation_load_kg: FloatArray
    mass_full: FloatArray
    overhang_m: float = 0.0

    @classmethod
    def build(
        cls,
        beam: BeamParams,
        n_elements: int,
        *,
        extra_nodes_m: ArrayLike = (),
        tip_mass_kg: float = 0.0,
    ) -> BeamMesh:
        """Uniform mesh of ``n_elements`` elements, plus nodes at ``extra_nodes_m`` (m).

        Parameters
        ----------
        beam : BeamParams
            The rod (length, EI, linear density).
        n_elements : int
            Uniform elements along the rod, >= 1.
        extra_nodes_m : array_like
            More node positions (m) in (0, L] (e.g. a contact point); see
            ``MIN_ELEMENT_FRACTION`` for how they are placed.
        tip_mass_kg : float
            A point mass at the tip (kg; at the end of a rigid overhang if there is one).
        """
        if n_elements < 1:
            raise ValueError(f"{n_elements=} must be >= 1")
        L = beam.length_m
        extra = np.atleast_1d(np.asarray(extra_nodes_m, dtype=float))
        if np.any(~np.isfinite(extra) | (extra <= 0) | (extra > L)):
            raise ValueError(f"extra_nodes_m={extra_nodes_m!r} must lie in (0, L={L}]")
        nodes = _place_nodes(L, n_elements, np.sort(extra))
        overhang = L - float(nodes[-1])
        ndof = 2 * nodes.size
        K = np.zeros((ndof, ndof))
        M = np.zeros((ndof, ndof))
        for e, h in enumerate(np.diff(nodes)):
            ke, me = element_matrices(h, beam.flexural_rigidity_nm2, beam.linear_density_kg_m)
            sl = slice(2 * e, 2 * e + 4)
            K[sl, sl] += ke
            M[sl, sl] += me
        if overhang > 0:
            # The rigid tail: displacement v + x theta over [0, a] from the last node.
            rho, a = beam.linear_density_kg_m, overhang
            M[-2:, -2:] += rho * np.array([[a, a * a / 2], [a * a / 2, a**3 / 3]])
        if tip_mass_kg:
            a = overhang  # the tip moves v + a theta with the last node
            M[-2:, -2:] += tip_mass_kg * np.array([[1.0, a], [a, a * a]])
        translation = np.zeros(ndof)
        translation[0::2] = 1.0
        return cls(beam, nodes, K[2:, 2:], M[2:, 2:], (M @ translation)[2:], M, overhang)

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
        full = np.zeros(2 * self.nodes_m.size)
        if x_m > self.nodes_m[-1]:  # on the rigid overhang
            full[-2:] = (1.0, x_m - self.nodes_m[-1])
            tail: FloatArray = full[2:]
            return tail
        e = int(np.clip(np.searchsorted(self.nodes_m, x_m) - 1, 0, self.nodes_m.size - 2))
        h = self.nodes_m[e + 1] - self.nodes_m[e]
        xi = (x_m - self.nodes_m[e]) / h
        full[2 * e : 2 * e + 4] = (
            1 - 3 * xi**2 + 2 * xi**3,
            h * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            h * (xi**3 - xi**2),
        )
        out: FloatArray = full[2:]
        return out

    def slope_vector(self, x_m: float) -> FloatArray:
        """Row ``S`` with ``v'(x) = S . q`` for the free DOFs ``q`` (the derivative of the
        Hermite interpolation; the last node's slope on the rigid overhang).

        Parameters
        ----------
        x_m : float
            The point on the rod (m).
        """
        L = self.beam.length_m
        if not 0.0 <= x_m <= L * (1 + 1e-12):
            raise ValueError(f"{x_m=} must lie on the rod [0, {L}]")
        full = np.zeros(2 * self.nodes_m.size)
        if x_m > self.nodes_m[-1]:
            full[-1] = 1.0
        else:
            e = int(np.clip(np.searchsorted(self.nodes_m, x_m) - 1, 0, self.nodes_m.size - 2))
            h = self.nodes_m[e + 1] - self.nodes_m[e]
            xi = (x_m - self.nodes_m[e]) / h
            full[2 * e : 2 * e + 4] = (
                (-6 * xi + 6 * xi**2) / h,
                1 - 4 * xi + 3 * xi**2,
                (6 * xi - 6 * xi**2) / h,
                3 * xi**2 - 2 * xi,
            )
        out: FloatArray = full[2:]
        return out

    def transfer_to(self, other: BeamMesh) -> FloatArray:
        """The matrix that carries a deflection on this mesh to ``other`` (the same rod):
        ``q_other = T q``, the displacement and slope of this mesh's field at each of the
        other's nodes (exact for a field this mesh represents on the other's elements).

        Parameters
        ----------
        other : BeamMesh
            The mesh to carry the field to.
        """
        rows = []
        for x in other.nodes_m[1:]:
            rows += [self.shape_vector(float(x)), self.slope_vector(float(x))]
        out: FloatArray = np.asarray(rows)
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
