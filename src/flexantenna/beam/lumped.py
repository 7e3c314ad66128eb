"""The lumped-mass beam model (paper Sec. 3.1-3.2), in flexibility form.

A massless Euler-Bernoulli beam, clamped to the motor at ``chi = 0``, carries ``n`` point
masses ``mu_j`` at ``lambda_j``.  Every case of the paper is one linear model of the form::

    q''      = -K q + k_m u + k_g g_nd cos(theta_m)          (beam, eq. 31, 47, 59)
    Gamma    =  c_q . q + c_m u                              (coupling torque, eq. 32, 48, 60)
    F_c      =  f_q . q + f_m u + f_g g_nd cos(theta_m)      (contact force, eq. 49, 61)

* free vibration: ``q = theta_mu`` (absolute angles of the masses), ``u = theta_m``;
* contact: ``q = Delta theta_mu = theta_mu - theta_e``, ``u = Delta theta_m``; for contact at
  a mass that mass's coordinate is removed (it rests on the object).

``F_c`` is the force exerted by the object on the beam, positive along positive angles (the
paper's ``F_c``); when the antenna pushes forward into the object it is negative.  The
coupling torque is the torque the beam exerts on the motor, entering the motor equation
``(R_J / 3) u'' + Gamma = Gamma_m`` (eq. 63-64).

Derivation: the transverse force on the beam at each mass is
``F_p = -mu_p (lambda_p q_p'' + g_nd cos theta_m)`` (eq. 7); the deflections are
``zeta = D F + d_c F_c`` with the influence functions of :mod:`.flexibility`; the contact
point obeys ``F_c = -w (d_c . F + lambda_c u)`` with ``w = 1/delta_cc`` (rigid) or
``w = k/(1 + k delta_cc)`` (compliant, stiffness ``k``).  Eliminating ``F_c`` gives the
constrained flexibility ``D_w = D - w d_c d_c^T``.  :mod:`.paper_form` builds the same
matrices from the paper's ``H``, ``H_c1``, ``H_c2`` and ``R``; the tests check one against
the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import UserError
from ..params.robot import LumpedLayout
from .flexibility import influence, influence_matrix

__all__ = [
    "AT_MASS_TOL",
    "ContactKind",
    "LinearBeamModel",
    "LumpedBeam",
    "MotorBeamModel",
    "uniform_free_model",
]

AT_MASS_TOL = 1e-9
"""A contact point closer than this to a mass position counts as contact at that mass."""

ContactKind = Literal["free", "between", "at_mass", "compliant"]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LinearBeamModel:
    """One lumped-mass beam model (free or in contact), nondimensional.

    Attributes
    ----------
    kind : {"free", "between", "at_mass", "compliant"}
        Which case of the paper this is.
    contact_nd : float or None
        Contact point ``lambda_c`` (None for the free model).
    stiffness_nd : float or None
        Object stiffness ``k_nd = k L^3 / EI`` (compliant contact only).
    masses_nd, positions_nd : ndarray, shape (m,)
        The masses that keep a degree of freedom, and their positions.
    removed_mass : int or None
        Index (into the layout) of the mass resting on the object (``at_mass`` only).
    K : ndarray, shape (m, m)
        ``q'' = -K q + ...``; its eigenvalues are the squared natural frequencies.
    k_m, k_g : ndarray, shape (m,)
        Input vectors of ``u`` and of ``g_nd cos(theta_m)``.
    c_q : ndarray, shape (m,)
        Coupling torque per ``q``; ``c_m`` per ``u``.
    f_q : ndarray, shape (m,)
        Contact force per ``q``; ``f_m`` per ``u``; ``f_g`` per ``g_nd cos(theta_m)``.
    """

    kind: ContactKind
    contact_nd: float | None
    stiffness_nd: float | None
    masses_nd: FloatArray
    positions_nd: FloatArray
    removed_mass: int | None
    K: FloatArray
    k_m: FloatArray
    k_g: FloatArray
    c_q: FloatArray
    c_m: float
    f_q: FloatArray
    f_m: float
    f_g: float

    @property
    def order(self) -> int:
        """Number of vibration degrees of freedom ``m``."""
        return int(self.K.shape[0])

    @property
    def frequencies_nd(self) -> FloatArray:
        """Natural frequencies ``w`` (nondimensional), ascending; shape (m,)."""
        # K is similar to the symmetric M^-1/2 D_w^-1 M^-1/2: real, positive eigenvalues.
        eig = np.linalg.eigvals(self.K).real
        return np.sqrt(np.sort(eig))

    def equilibrium(self, g_nd: float, theta_e_rad: float) -> FloatArray:
        """Static ``q`` at ``u = 0`` under gravity: ``K q = k_g g_nd cos(theta_e)``; (m,).

        Parameters
        ----------
        g_nd : float
            Nondimensional gravity.
        theta_e_rad : float
            The rod's angle above the horizontal (rad).
        """
        return np.linalg.solve(self.K, self.k_g * g_nd * np.cos(theta_e_rad))

    def coupling_torque(self, q: FloatArray, u: float) -> float:
        """``Gamma_coup`` (nondimensional) for beam coordinates ``q`` (m,) and motor ``u``.

        Parameters
        ----------
        q : ndarray, shape (m,)
            Beam coordinates.
        u : float
            The motor angle (rad).
        """
        return float(self.c_q @ q + self.c_m * u)

    def contact_force(self, q: FloatArray, u: float, g_nd: float, theta_m_rad: float) -> float:
        """Force of the object on the beam ``F_c`` (nondimensional); 0 for the free model.

        Parameters
        ----------
        q : ndarray, shape (m,)
            Beam coordinates.
        u : float
            The motor angle (rad).
        g_nd : float
            Nondimensional gravity.
        theta_m_rad : float
            The motor angle that sets gravity's direction (rad).
        """
        return float(self.f_q @ q + self.f_m * u + self.f_g * g_nd * np.cos(theta_m_rad))


@dataclass(frozen=True)
class MotorBeamModel:
    """A :class:`LinearBeamModel` coupled to the motor, eq. (63)-(64).

    State ``x = [q (m), u, q' (m), u']``; input the nondimensional motor torque ``Gamma_m``.

    Attributes
    ----------
    beam : LinearBeamModel
        The beam model.
    inertia_ratio : float
        ``R_J = J0 / (rho L^3 / 3)`` with ``J0`` on the beam's side of the gear.
    """

    beam: LinearBeamModel
    inertia_ratio: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.inertia_ratio) and self.inertia_ratio > 0):
            raise UserError(f"MotorBeamModel: inertia_ratio={self.inertia_ratio!r} must be > 0")

    def derivatives(
        self, x: FloatArray, torque_motor_nd: float, *, g_nd: float, theta_e_rad: float = 0.0
    ) -> FloatArray:
        """Time derivative of the state; ``theta_m = theta_e + u`` (``theta_e`` = 0 when free).

        Parameters
        ----------
        x : ndarray, shape (2 m + 2,)
            State ``[q, u, q', u']``.
        torque_motor_nd : float
            Motor torque ``Gamma_m`` (nondimensional).
        g_nd : float
            Nondimensional gravity.
        theta_e_rad : float
            Surface angle (contact models) about which ``u`` is measured.
        """
        b = self.beam
        m = b.order
        q, u = x[:m], x[m]
        qd, ud = x[m + 1 : 2 * m + 1], x[2 * m + 1]
        cos_m = np.cos(theta_e_rad + u)
        qdd = -b.K @ q + b.k_m * u + b.k_g * g_nd * cos_m
        udd = 3.0 * (torque_motor_nd - b.coupling_torque(q, u)) / self.inertia_ratio
        return np.concatenate([qd, [ud], qdd, [udd]])

    @property
    def frequencies_nd(self) -> FloatArray:
        """Natural frequencies of the coupled system (motor free to turn), ascending."""
        b = self.beam
        m = b.order
        a = np.zeros((m + 1, m + 1))
        a[:m, :m] = b.K
        a[:m, m] = -b.k_m
        a[m, :m] = 3.0 * b.c_q / self.inertia_ratio
        a[m, m] = 3.0 * b.c_m / self.inertia_ratio
        eig = np.sort(np.linalg.eigvals(a).real)
        out: FloatArray = np.sqrt(np.clip(eig, 0.0, None))
        return out


class LumpedBeam:
    """A lumped-mass beam: builds its free and contact models.

    Parameters
    ----------
    layout : LumpedLayout
        Masses and positions (default: the paper's three-mass model).
    """

    def __init__(self, layout: LumpedLayout | None = None) -> None:
        self.layout = layout if layout is not None else LumpedLayout()
        self.masses_nd: FloatArray = np.asarray(self.layout.masses, dtype=float)
        self.positions_nd: FloatArray = np.asarray(self.layout.positions, dtype=float)

    def __repr__(self) -> str:
        return f"LumpedBeam(masses={self.layout.masses}, positions={self.layout.positions})"

    def mass_at(self, contact_nd: float) -> int | None:
        """Index of the mass at ``contact_nd`` (within :data:`AT_MASS_TOL`), else None."""
        hits = np.flatnonzero(np.abs(self.positions_nd - contact_nd) <= AT_MASS_TOL)
        return int(hits[0]) if hits.size else None

    @staticmethod
    def _check_contact(contact_nd: float) -> None:
        if not (np.isfinite(contact_nd) and 0.0 < contact_nd <= 1.0 + AT_MASS_TOL):
            raise UserError(f"contact point {contact_nd=} must lie in (0, 1]")

    def free(self, tip_mass_nd: float = 0.0, clamp_compliance_nd: float = 0.0) -> LinearBeamModel:
        """Free vibration model, eq. (31)-(32); with a tip mass (in units of the rod's
        mass, added to a mass at the tip) and a clamp compliance (``EI / (k L)``) where the
        rod has them.

        Parameters
        ----------
        tip_mass_nd : float
            The tip mass (0: none); the layout must have a mass at the tip.
        clamp_compliance_nd : float
            The clamp's compliance (0: rigid).
        """
        mu = self.masses_nd
        if tip_mass_nd:
            if not (np.isfinite(tip_mass_nd) and tip_mass_nd > 0):
                raise UserError(f"{tip_mass_nd=} must be >= 0")
            if abs(self.positions_nd[-1] - 1.0) > AT_MASS_TOL:
                raise UserError("a tip mass needs a layout with a mass at the tip")
            mu = mu.copy()
            mu[-1] += tip_mass_nd
        if not (np.isfinite(clamp_compliance_nd) and clamp_compliance_nd >= 0):
            raise UserError(f"{clamp_compliance_nd=} must be >= 0")
        return _assemble(
            mu, self.positions_nd, None, 0.0, "free", None, None, 0.0, clamp_compliance_nd
        )

    def contact(self, contact_nd: float, *, stiffness_nd: float | None = None) -> LinearBeamModel:
        """Contact at ``lambda_c``: rigid (eq. 47-49, or 59-61 at a mass) or compliant (43-46).

        Parameters
        ----------
        contact_nd : float
            Contact point ``lambda_c`` in (0, 1].
        stiffness_nd : float, optional
            Object stiffness ``k_nd = k L^3 / EI``; None (default) or ``inf`` for rigid.
        """
        self._check_contact(contact_nd)
        lc = min(float(contact_nd), 1.0)
        if stiffness_nd is not None and not np.isinf(stiffness_nd):
            if not (np.isfinite(stiffness_nd) and stiffness_nd > 0):
                raise UserError(f"{stiffness_nd=} must be > 0 (or None/inf for rigid)")
            k = float(stiffness_nd)
            w = k / (1.0 + k * lc**3 / 3.0)
            return _assemble(self.masses_nd, self.positions_nd, lc, w, "compliant", k, None, 0.0)
        w = 3.0 / lc**3  # 1 / delta(lc, lc)
        j = self.mass_at(lc)
        if j is None:
            return _assemble(self.masses_nd, self.positions_nd, lc, w, "between", None, None, 0.0)
        keep = np.arange(self.layout.n) != j
        return _assemble(
            self.masses_nd[keep],
            self.positions_nd[keep],
            float(self.positions_nd[j]),
            w,
            "at_mass",
            None,
            j,
            float(self.masses_nd[j]),
        )

    def coupled(self, model: LinearBeamModel, inertia_ratio: float) -> MotorBeamModel:
        """Couple ``model`` to a motor of inertia ratio ``R_J`` (eq. 63-64).

        Parameters
        ----------
        model : LinearBeamModel
            The beam (free or in contact).
        inertia_ratio : float
            ``R_J``, the motor's inertia over the rod's ``rho L^3``, > 0.
        """
        return MotorBeamModel(model, inertia_ratio)


def _assemble(
    mu: FloatArray,
    lam: FloatArray,
    lc: float | None,
    w: float,
    kind: ContactKind,
    stiffness: float | None,
    removed: int | None,
    removed_mass: float,
    clamp_compliance_nd: float = 0.0,
) -> LinearBeamModel:
    """Eliminate the contact force from the flexibility relations (see module docstring).

    A compliant clamp (``clamp_compliance_nd = EI / (k L)``, free models only) turns the
    whole rod under the moment at its base: it adds ``c lambda_i lambda_j`` to the
    flexibility."""
    m = lam.size
    D = influence_matrix(lam)
    if clamp_compliance_nd:
        if lc is not None:
            raise UserError("a compliant clamp is modelled on the free rod only")
        D = D + clamp_compliance_nd * np.outer(lam, lam)
    if lc is None:
        d_c = np.zeros(m)
        lc_eff = 0.0
    else:
        d_c = influence(lam, lc)
        lc_eff = lc
    D_w = D - w * np.outer(d_c, d_c)
    # Forces at the masses: F = A q + a_u u with A = D_w^-1 Lam, a_u = -D_w^-1 (lam - w lc d_c).
    e = lam - w * lc_eff * d_c
    if m:
        A = np.linalg.solve(D_w, np.diag(lam))
        a_u = -np.linalg.solve(D_w, e)
        inv_mlam = 1.0 / (mu * lam)
        K = inv_mlam[:, None] * A
        k_m = -inv_mlam * a_u
    else:
        A = np.zeros((0, 0))
        a_u = np.zeros(0)
        K = np.zeros((0, 0))
        k_m = np.zeros(0)
    k_g = -1.0 / lam
    # Gamma = -sum_p lam_p F_p - lc F_total_c, F_total_c = -w (d_c . F + lc u).
    c_q = -(e @ A)
    c_m = float(-(e @ a_u) + w * lc_eff**2)
    # Force of the object on the beam: the total at the contact point, plus the weight of a
    # mass that rests on the object (at-mass contact) since the object carries it.
    f_q = -w * (d_c @ A)
    f_m = float(-w * (d_c @ a_u + lc_eff))
    return LinearBeamModel(
        kind=kind,
        contact_nd=lc,
        stiffness_nd=stiffness,
        masses_nd=mu.copy(),
        positions_nd=lam.copy(),
        removed_mass=removed,
        K=K,
        k_m=k_m,
        k_g=k_g,
        c_q=c_q,
        c_m=c_m,
        f_q=f_q,
        f_m=f_m,
        f_g=removed_mass,
    )


def uniform_free_model(
    n_masses: int, tip_mass_nd: float = 0.0, clamp_compliance_nd: float = 0.0
) -> LinearBeamModel:
    """The free rod as ``n_masses`` equal masses, trapezoidally lumped (``1/n`` at ``i/n``,
    half of it at the tip, plus ``tip_mass_nd``): a fine model of the uniform rod (its first
    free frequency within 0.1 % at 40 masses), not the paper's three-mass fit.

    Parameters
    ----------
    n_masses : int
        Masses along the rod, >= 2.
    tip_mass_nd : float
        A point mass at the tip, in units of the rod's mass ``rho L``.
    clamp_compliance_nd : float
        The clamp's rotational compliance ``EI / (k L)`` (0: rigid), between the motor
        and the rod's base; the coupling torque is the moment through it.
    """
    if n_masses < 2:
        raise UserError(f"{n_masses=} must be >= 2")
    if not (np.isfinite(tip_mass_nd) and tip_mass_nd >= 0):
        raise UserError(f"{tip_mass_nd=} must be >= 0")
    if not (np.isfinite(clamp_compliance_nd) and clamp_compliance_nd >= 0):
        raise UserError(f"{clamp_compliance_nd=} must be >= 0")
    mu = np.full(n_masses, 1.0 / n_masses)
    mu[-1] = 0.5 / n_masses + tip_mass_nd
    lam = np.arange(1, n_masses + 1, dtype=float) / n_masses
    return _assemble(mu, lam, None, 0.0, "free", None, None, 0.0, clamp_compliance_nd)
