"""One bending plane of the twin: a Hermite-FEM rod on a motor, discretised exactly.

Generalised coordinates ``q = [theta_m, w]``: the motor (output-side) angle and the rod's
free nodal DOFs in the frame that turns with the base (small deflections; centrifugal and
Coriolis terms, of order ``theta_m'^2``, are neglected).  The absolute nodal displacements
are ``r theta_m + P w`` with the rigid-rotation shape ``r = [x_i, 1]``, so

    M = [[J + r'M r, r'M P], [P'M r, P'M P]],   K = diag(0, K_w),
    C = diag(B_motor, C_w)  (C_w: modal damping of the clamped rod),

A compliant clamp (the twin's rod's ``clamp_stiffness_nm_per_rad`` finite) adds the rod's base
rotation relative to the sensor, ``phi``, after ``theta_m``: the rod turns rigidly by
``theta_m + phi`` (displacements ``r (theta_m + phi) + P w``) and the spring stores
``k phi^2 / 2``.  The coupling torque and shear are the rod's own moment and force balance
about the base, what the sensor between the hub and the spring reads, whatever the clamp.

with inputs ``u = [tau (N m), a_g (m/s^2), z_c (m)]``: the motor torque (drive, Coulomb
friction), the transverse gravity acceleration ``g cos(theta_el)`` (elevation plane only),
and the surface position of the contacted object at the contact point.  Contact is a
damped spring ``k, c`` on the rod's absolute displacement ``n_c . q`` at the contact point
``s_c`` (a mesh node).  A stuck motor (stiction) holds ``theta_m' = 0``.

Each mode (free / contact, moving / stuck) is a linear system ``x' = A x + B u``, stepped
by the exact zero-order-hold map ``x+ = Phi x + Gamma u`` (matrix exponential), so
between events the integration is exact, unconditionally stable even for a stiff contact
spring, and conserves energy to round-off when undamped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..beam.fem import BeamMesh
from ..params import BeamParams, MotorParams, RodParams

__all__ = ["MAX_OMEGA_STEP", "N_OUT", "OUT_ROWS", "ContactSpring", "Mode", "PlaneModel"]

FloatArray = NDArray[np.float64]
N_INPUTS = 3  # tau, a_g, z_c
OUT_ROWS = ("torque", "shear", "contact_force", "gap", "omega", "tip", "stick", "stick_x")
"""Rows of :attr:`Mode.out`."""
N_OUT = len(OUT_ROWS)

MAX_OMEGA_STEP = 8.0
"""The stiffest contact spring the twin steps: ``omega h <= 8``, with ``omega = sqrt(k / m)``
its frequency on the rod's local mass (one element) and ``h`` the event substep; a
stiffer object is simulated with this stiffness (``stepper.stepped_stiffness_n_m``).
The spring is exact between events but not at them: it is switched on at the end of the
substep in which the rod touched, already compressed by up to ``v h``, and that energy,
``k (v h)^2 / 2``, is ``(omega h)^2`` times the local mass's kinetic energy.  Up to
``omega h = 8`` the spring's critical damping takes it out; at 1e8 N/m (``omega h = 41``)
the rod gained energy at every touch and diverged, and from 1e7 the contact chattered.  The
rod itself is far softer at the contact (2e4 N/m at lc = 0.05, 90 N/m at lc = 0.3), so the
cap (3.8e6 N/m for the prototype) changes a static load by < 0.5 %."""


@dataclass(frozen=True)
class ContactSpring:
    """A contact spring on the rod.

    Attributes
    ----------
    position_m : float
        Contact point from the base (m); a node of the mesh.
    stiffness_n_m : float
        Spring stiffness (N/m).
    damping_n_s_m : float
        Spring damping (N s/m).
    """

    position_m: float
    stiffness_n_m: float
    damping_n_s_m: float


@dataclass(frozen=True)
class Mode:
    """One linear mode of a plane, discretised for one step length.

    Attributes
    ----------
    step_s : float
        Step length (s).
    G : ndarray, shape (n_x, n_x + 3)
        ``x+ = G @ [x, u]`` (``G = [Phi, Gamma]``).
    out : ndarray, shape (8, n_x + 3)
        Linear functions of ``[x, u]`` (instantaneous, at the state given), rows
        :data:`OUT_ROWS`: coupling torque (N m), base shear (N), contact force on the rod
        (N, zero when not in contact), ``n_c . q - z_c`` (m), motor speed (rad/s), tip
        deflection (m), the friction torque a stuck motor needs (N m; zero when moving),
        and the same without the input terms.
    stick_u : tuple of float
        The input columns of the ``stick`` row of ``out`` (zeros when moving).
    force_mean : ndarray, shape (n_x + 3,)
        The contact force on the rod averaged over the step (N), from ``[x, u]`` at its
        start (exact: the integral of the output along the step).
    fused : ndarray, shape (n_x + 9, n_x + 3)
        ``[G; out @ [G; 0 I]; force_mean]``: the next state, its outputs and the step's
        mean contact force from one product.
    fused_out : ndarray, shape (9, n_x + 3)
        The rows of ``fused`` after ``G`` (a contiguous copy).
    """

    step_s: float
    G: FloatArray
    out: FloatArray
    stick_u: tuple[float, float, float]
    force_mean: FloatArray
    fused: FloatArray
    fused_out: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "fused_out", np.ascontiguousarray(self.fused[self.G.shape[0] :]))


class PlaneModel:
    """The rod and motor of one plane.

    Parameters
    ----------
    beam : BeamParams
        The rod (the twin's own: :attr:`SystemParams.twin_beam`).
    motor : MotorParams
        The motor of this plane.
    rod : RodParams
        Mesh and damping.
    contact_points_m : sequence of float
        Where objects can touch (mesh nodes are added there).
    """

    def __init__(
        self,
        beam: BeamParams,
        motor: MotorParams,
        rod: RodParams,
        contact_points_m: tuple[float, ...] = (),
    ) -> None:
        self.beam = beam
        self.motor = motor
        mesh = BeamMesh.build(
            beam, rod.n_elements, extra_nodes_m=list(contact_points_m), tip_mass_kg=beam.tip_mass_kg
        )
        self.mesh = mesh
        self.contact_point_m = contact_points_m[0] if contact_points_m else None
        n_full = 2 * mesh.nodes_m.size
        r = np.zeros(n_full)
        r[0::2] = mesh.nodes_m
        r[1::2] = 1.0
        t = np.zeros(n_full)
        t[0::2] = 1.0
        Mf = mesh.mass_full
        nw = n_full - 2
        self.n_rigid = n_rigid = 2 if math.isfinite(beam.clamp_stiffness_nm_per_rad) else 1
        self.nq = nq = nw + n_rigid
        # The rigid-rotation coordinates (theta_m, and phi if any) share the shape r.
        G = np.zeros((n_full, nq))
        G[:, :n_rigid] = r[:, None]
        G[2:, n_rigid:] = np.eye(nw)
        if n_rigid == 1:  # (spelt out: the rigid clamp's numbers stay those of before)
            M = np.zeros((nq, nq))
            M[0, 0] = motor.inertia_output_kg_m2 + r @ Mf @ r
            M[0, 1:] = r @ Mf[:, 2:]
            M[1:, 0] = M[0, 1:]
            M[1:, 1:] = Mf[2:, 2:]
        else:
            M = G.T @ Mf @ G
            M[0, 0] += motor.inertia_output_kg_m2
        K = np.zeros((nq, nq))
        K[n_rigid:, n_rigid:] = mesh.stiffness
        if n_rigid == 2:
            K[1, 1] = beam.clamp_stiffness_nm_per_rad
        # Modal damping of the clamped rod: C_w = M_w Phi diag(2 zeta w) Phi' M_w.
        w2, modes = scipy.linalg.eigh(mesh.stiffness, mesh.mass)
        Mw = mesh.mass
        Cw = Mw @ modes @ np.diag(2 * rod.damping_ratio * np.sqrt(np.abs(w2))) @ modes.T @ Mw
        C = np.zeros((nq, nq))
        C[0, 0] = motor.viscous_friction_output_nm_s
        C[n_rigid:, n_rigid:] = Cw
        self.M, self.K, self.C, self.G = M, K, C, G
        self.r, self.t, self.Mf = r, t, Mf
        # Generalised loads per unit input: motor torque, transverse gravity acceleration.
        self.b_tau = np.zeros(nq)
        self.b_tau[0] = 1.0
        grav_full = -(Mf @ t)  # consistent load of a unit acceleration field, downward
        self.b_g = (
            np.concatenate([[r @ grav_full], grav_full[2:]]) if n_rigid == 1 else G.T @ grav_full
        )
        self.grav_full = grav_full
        self._cache: dict[tuple[float | None, bool, float], Mode] = {}

    @property
    def n_x(self) -> int:
        """State size ``2 nq``: ``[q, q']``."""
        return 2 * self.nq

    def contact_vector(self, position_m: float) -> FloatArray:
        """``n_c`` with ``n_c . q`` the absolute transverse displacement at ``position_m``."""
        rigid = np.full(self.n_rigid, position_m)
        return np.concatenate([rigid, self.mesh.shape_vector(position_m)])

    def tip_vector(self) -> FloatArray:
        """``n . q`` = rod deflection at the tip in the base (hub) frame (m): a compliant
        clamp's rotation included."""
        rigid = np.zeros(self.n_rigid)
        rigid[1:] = self.beam.length_m
        return np.concatenate([rigid, self.mesh.shape_vector(self.beam.length_m)])

    def _matrices(self, spring: ContactSpring | None, stuck: bool) -> tuple[FloatArray, ...]:
        nq = self.nq
        M, K, C = self.M, self.K.copy(), self.C.copy()
        B = np.zeros((nq, N_INPUTS))
        B[:, 0] = self.b_tau
        B[:, 1] = self.b_g
        n_c = np.zeros(nq)
        k = c = 0.0
        if spring is not None:
            n_c = self.contact_vector(spring.position_m)
            k, c = spring.stiffness_n_m, spring.damping_n_s_m
            K += k * np.outer(n_c, n_c)
            C += c * np.outer(n_c, n_c)
            B[:, 2] = k * n_c
        Minv: FloatArray = np.zeros((nq, nq))
        if stuck:
            # theta_m' = theta_m'' = 0: only the rod equations, with theta_m as a constant.
            Minv[1:, 1:] = np.linalg.inv(M[1:, 1:])
        else:
            Minv[:, :] = np.linalg.inv(M)
        A = np.zeros((2 * nq, 2 * nq))
        A[:nq, nq:] = np.eye(nq)
        A[nq:, :nq] = -Minv @ K
        A[nq:, nq:] = -Minv @ C
        if stuck:
            A[:nq, nq] = 0.0  # theta_m' does not integrate into theta_m
        Bx = np.zeros((2 * nq, N_INPUTS))
        Bx[nq:] = Minv @ B
        return A, Bx, n_c, np.array([k, c]), K, C

    def mode(self, spring: ContactSpring | None, stuck: bool, step_s: float) -> Mode:
        """The discretised mode (cached).

        Parameters
        ----------
        spring : ContactSpring or None
            The contact (None: free).
        stuck : bool
            Whether the motor is held by stiction.
        step_s : float
            The interval (s).
        """
        key = (None if spring is None else spring.position_m, stuck, step_s)
        if key in self._cache:
            return self._cache[key]
        A, Bx, n_c, (k, c), K, C = self._matrices(spring, stuck)
        nx = A.shape[0]
        aug = np.zeros((nx + N_INPUTS, nx + N_INPUTS))
        aug[:nx, :nx] = A
        aug[:nx, nx:] = Bx
        G = scipy.linalg.expm(aug * step_s)[:nx, :]
        nq = self.nq
        # Accelerations as a function of [x, u]: a = A[nq:] x + Bx[nq:] u.
        acc = np.concatenate([A[nq:], Bx[nq:]], axis=1)  # (nq, nx + 3)
        if stuck:
            acc[0] = 0.0
        # Absolute nodal accelerations of the full rod: r (theta_m'' + phi'') + P w''.
        if self.n_rigid == 1:
            P_acc = np.outer(self.r, acc[0])
            P_acc[2:] += acc[1:]
        else:
            P_acc = self.G @ acc
        grav = np.zeros(nx + N_INPUTS)
        grav[nx + 1] = 1.0  # a_g input
        contact_force = np.zeros(nx + N_INPUTS)
        if k or c:
            # Force of the object on the rod: -k (n_c . q - z_c) - c n_c . q'
            contact_force[:nq] = -k * n_c
            contact_force[nq:nx] = -c * n_c
            contact_force[nx + 2] = k
        # Coupling torque = r' M a_abs - r' f_ext ; base shear = t' M a_abs - t' f_ext.
        s_c = 0.0 if k == 0 and c == 0 else float(n_c[0])
        torque = self.r @ self.Mf @ P_acc - (self.r @ self.grav_full) * grav - s_c * contact_force
        shear = self.t @ self.Mf @ P_acc - (self.t @ self.grav_full) * grav - contact_force
        gap = np.zeros(nx + N_INPUTS)
        if self.contact_point_m is not None:
            gap[:nq] = self.contact_vector(self.contact_point_m)
            gap[nx + 2] = -1.0
        omega = np.zeros(nx + N_INPUTS)
        omega[nq] = 1.0
        tip = np.zeros(nx + N_INPUTS)
        tip[:nq] = self.tip_vector()
        stick_row = np.zeros(nx + N_INPUTS)
        if stuck:
            # Motor row with theta_m'' = 0: the friction needed to hold the motor still,
            # tau_f = (M_0w w'' + C_0. q' + K_0. q) - tau - Q_0 (grav, contact input);
            # K and C include the contact spring and damper.
            stick_row += self.M[0, 1:] @ acc[1:]
            stick_row[:nq] += K[0]
            stick_row[nq:nx] += C[0]
            stick_row[nx] -= 1.0  # tau
            stick_row[nx + 1] -= self.b_g[0]
            stick_row[nx + 2] -= k * n_c[0]
        stick_x = stick_row.copy()
        stick_x[nx:] = 0.0
        out = np.stack([torque, shear, contact_force, gap, omega, tip, stick_row, stick_x])
        su = stick_row[nx:]
        # The contact force's mean over the step (exact: it rings far above the sample rate
        # on a stiff contact, and the mean of its ends says little then).
        # One more state, s' = f(x, u): d/dt [x, u, s] = [[A, B, 0], [0, 0, 0], [f, 0]].
        ext = np.zeros((nx + N_INPUTS + 1, nx + N_INPUTS + 1))
        ext[: nx + N_INPUTS, : nx + N_INPUTS] = aug
        ext[-1, : nx + N_INPUTS] = contact_force
        force_mean = scipy.linalg.expm(ext * step_s)[-1, : nx + N_INPUTS] / step_s
        fused = np.vstack(
            [
                G,
                out[:, :nx] @ G + np.hstack([np.zeros((out.shape[0], nx)), out[:, nx:]]),
                force_mean,
            ]
        )
        mode = Mode(step_s, G, out, (float(su[0]), float(su[1]), float(su[2])), force_mean, fused)
        self._cache[key] = mode
        return mode

    def energy_j(self, x: FloatArray) -> float:
        """Kinetic plus elastic energy of state ``x`` (J), springs and gravity excluded."""
        q, qd = x[: self.nq], x[self.nq :]
        return float(0.5 * qd @ self.M @ qd + 0.5 * q @ self.K @ q)
