"""One bending plane during a run: its state, its stick/slip and contact events, and the
substeps of a sample that holds one; and both planes' full samples in one product (the
twin's hot path: plain floats, one matvec)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..errors import UserError
from ..params import SystemParams
from .objects import Axis, Cylinder
from .plane import MAX_OMEGA_STEP, N_OUT, OUT_ROWS, ContactSpring, Mode, PlaneModel

__all__ = [
    "Y_FORCE",
    "Y_GAP",
    "Y_OMEGA",
    "Y_SHEAR",
    "Y_STICK",
    "Y_STICK_X",
    "Y_TIP",
    "Y_TORQUE",
    "PairStepper",
    "PlaneState",
    "stepped_stiffness_n_m",
]

FloatArray = NDArray[np.float64]

REACH_TOL = 1e-9
"""An object whose contact point lies within 1e-9 L beyond the tip touches the tip (the
geometry's round-off, e.g. a cylinder placed for lc = 1)."""

# Indices of a mode's outputs (twin.plane.OUT_ROWS), read by name in the hot loop.
Y_TORQUE, Y_SHEAR, Y_FORCE, Y_GAP, Y_OMEGA, Y_TIP, Y_STICK, Y_STICK_X = (
    OUT_ROWS.index(n)
    for n in ("torque", "shear", "contact_force", "gap", "omega", "tip", "stick", "stick_x")
)


def stepped_stiffness_n_m(params: SystemParams, stiffness_n_m: float) -> float:
    """The contact stiffness the twin steps for an object of ``stiffness_n_m``: at most the
    stiffest its event substep resolves (:data:`~.plane.MAX_OMEGA_STEP`).

    Parameters
    ----------
    params : SystemParams
        The rod, its mesh, the sample time and the substeps.
    stiffness_n_m : float
        The object's contact stiffness (N/m).
    """
    step_s = params.control.sample_time_s / params.twin.event_substeps
    return min(stiffness_n_m, _local_mass_kg(params) * (MAX_OMEGA_STEP / step_s) ** 2)


def _local_mass_kg(params: SystemParams) -> float:
    """The rod's mass under one contact spring: one uniform element's."""
    beam = params.twin_beam
    return beam.linear_density_kg_m * beam.length_m / params.twin.rod.n_elements


class PlaneState:
    """Mutable state of one plane during a run (hot path: plain floats, one matvec)."""

    x: FloatArray  # the state [q, q']
    u: list[float]  # the inputs held over the step: torque, gravity, surface

    def __init__(
        self, params: SystemParams, axis: Axis, obj: Cylinder | None, angle0_rad: float
    ) -> None:
        motor = params.azimuth if axis == "azimuth" else params.elevation
        self.params = params
        self.axis = axis
        self.angle0 = angle0_rad
        self._place(obj)
        self.gain = motor.torque_constant_output_nm_per_v
        self.v_sat = motor.saturation_v
        self.stiction_nm = motor.torque_constant_output_nm_per_v * motor.dead_zone_v
        self.coulomb_nm = params.twin.friction.coulomb_ratio * self.stiction_nm
        self.g = params.gravity_m_s2 if axis == "elevation" else 0.0
        self.ts = params.control.sample_time_s
        self.n_fine = params.twin.event_substeps
        self.h = self.ts / self.n_fine  # the event substep (s)
        self.reset()

    def _place(self, obj: Cylinder | None) -> None:
        """The object (or none) and the rod's model meshed for its contact point."""
        params, axis = self.params, self.axis
        rod_r = params.beam.diameter_m / 2
        self.spring: ContactSpring | None = None
        self.side = 1
        self.z_c = 0.0
        self.s_c = math.nan
        self.mu = 0.0
        self.reach = 0.0
        points: tuple[float, ...] = ()
        if obj is not None:
            self.s_c = obj.contact_point_m(rod_r)
            L = params.beam.length_m
            if L < self.s_c <= L * (1 + REACH_TOL):  # at the tip, but for round-off
                self.s_c = L
            if self.s_c > L:
                raise UserError(
                    f"{axis} object at {obj.center_m} is beyond the rod's reach "
                    f"(contact at {self.s_c:.4f} m > L = {params.beam.length_m} m)"
                )
            points = (self.s_c,)
        motor = params.azimuth if axis == "azimuth" else params.elevation
        self.model = PlaneModel(params.twin_beam, motor, params.twin.rod, points)
        if obj is not None:
            c = params.twin.contact
            k = stepped_stiffness_n_m(
                params, obj.stiffness_n_m if obj.stiffness_n_m is not None else c.stiffness_n_m
            )
            damping = (
                obj.damping_n_s_m
                if obj.damping_n_s_m is not None
                else 2.0 * c.damping_ratio * math.sqrt(k * _local_mass_kg(params))
            )
            self.spring = ContactSpring(self.s_c, k, damping)
            self.side = obj.side
            # Surface position at s_c in the base frame, relative to the plane's zero angle.
            self.z_c = self.s_c * (obj.touch_angle_rad(rod_r) - self.angle0)
            self.mu = (
                c.friction_coefficient
                if obj.friction_coefficient is None
                else obj.friction_coefficient
            )
            self.reach = obj.reach_m(rod_r)
        self.nq = self.model.nq
        self.nx = self.model.n_x
        # The modes of a full sample and of an event substep, by [in_contact][stuck].
        self._coarse: list[list[Mode | None]] = [[None, None], [None, None]]
        self._fine: list[list[Mode | None]] = [[None, None], [None, None]]

    def retarget(self, obj: Cylinder | None) -> None:
        """Put ``obj`` in this plane now (or take its object away), the rod as it is.

        The rod's model is meshed anew for the new contact point and its state carried
        over (:meth:`~flexantenna.beam.fem.BeamMesh.transfer_to`); the rod starts out of
        contact.  An object placed where the rod already is (inside it) is refused, and
        the plane is left as it was.

        Parameters
        ----------
        obj : Cylinder or None
            The new object.
        """
        saved = self.__dict__.copy()
        old_model, old_x = self.model, self.x
        try:
            self._place(obj)
            T = old_model.mesh.transfer_to(self.model.mesh)
            n_old, nq, nr = old_model.nq, self.nq, self.model.n_rigid
            x = np.zeros(self.nx)
            x[:nr], x[nr:nq] = old_x[:nr], T @ old_x[nr:n_old]
            x[nq : nq + nr], x[nq + nr :] = old_x[n_old : n_old + nr], T @ old_x[n_old + nr :]
            self.x = x
            self.xu = np.zeros(self.nx + 3)
            self.u = [self.u[0], self.u[1], self.z_c]
            self.in_contact = False
            self.y = self._evaluate(self._mode(self.ts))
            depth_m = self.side * self.y[Y_GAP]
            if self.spring is not None and depth_m > 0.0:
                raise UserError(
                    f"{self.axis} object would be placed inside the rod (the rod is "
                    f"{depth_m * 1e3:.2f} mm past its surface at the contact point)"
                )
        except BaseException:
            self.__dict__.clear()
            self.__dict__.update(saved)
            raise

    def reset(self) -> None:
        nx = self.nx
        self.x = np.zeros(nx)
        if self.g:
            # At rest: the rod hangs in its static sag, the motor held by stiction.
            m = self.model
            self.x[1 : self.nq] = np.linalg.solve(
                m.K[1:, 1:], m.b_g[1:] * self.g * math.cos(self.angle0)
            )
        self.xu = np.zeros(nx + 3)
        self.u = [0.0, 0.0, self.z_c]
        self.in_contact = False
        self.stuck = self.stiction_nm > 0
        self.direction = 0.0
        self.first_contact: float | None = None
        self.force_mean_n = 0.0  # the contact force averaged over the last sample (N)
        self.y = self._evaluate(self._mode(self.ts))

    # -- helpers ---------------------------------------------------------------------
    def _mode(self, step_s: float) -> Mode:
        # The full-sample and substep modes are looked up in tables (no hashing).
        if step_s == self.ts:
            row = self._coarse[self.in_contact]
        elif step_s == self.h:
            row = self._fine[self.in_contact]
        else:
            return self.model.mode(self.spring if self.in_contact else None, self.stuck, step_s)
        mode = row[self.stuck]
        if mode is None:
            mode = self.model.mode(self.spring if self.in_contact else None, self.stuck, step_s)
            row[self.stuck] = mode
        return mode

    def precompute_modes(self) -> None:
        """Compute now every mode this plane can enter (free or in contact with its object,
        motor moving or stuck; a full sample and an event substep), so that no later
        sample builds a matrix exponential (a real-time loop stalled at impacts)."""
        contact = (False, True) if self.spring is not None else (False,)
        stuck = (False, True) if self.stiction_nm > 0 else (False,)
        for c in contact:
            for s in stuck:
                spring = self.spring if c else None
                self._coarse[c][s] = self.model.mode(spring, s, self.ts)
                self._fine[c][s] = self.model.mode(spring, s, self.h)

    def coarse_modes(self) -> list[Mode]:
        """The full-sample modes computed so far."""
        return [m for row in self._coarse for m in row if m is not None]

    def evaluate_full_sample(self) -> list[float]:
        """The outputs of the present state in its full-sample mode."""
        return self._evaluate(self._mode(self.ts))

    def _evaluate(self, mode: Mode) -> list[float]:
        xu = self.xu
        xu[: self.nx] = self.x
        xu[self.nx] = self.u[0]
        xu[self.nx + 1] = self.u[1]
        xu[self.nx + 2] = self.u[2]
        out: list[float] = (mode.out @ xu).tolist()
        return out

    @property
    def angle(self) -> float:
        return self.angle0 + float(self.x[0])

    def _choose(self, voltage: float, step_s: float) -> Mode:
        """Set the inputs for the next interval, resolve stick/slip; return the mode."""
        v_sat = self.v_sat
        if voltage > v_sat:  # (NaN passes, as through min and max)
            voltage = v_sat
        elif voltage < -v_sat:
            voltage = -v_sat
        tau = self.gain * voltage
        u = self.u
        g = self.g
        u[1] = g * math.cos(self.angle0 + float(self.x[0])) if g else 0.0
        # The modes by [stuck] (as _mode looks them up, without the call).
        row: list[Mode | None]
        if step_s == self.ts:
            row = self._coarse[self.in_contact]
        elif step_s == self.h:
            row = self._fine[self.in_contact]
        else:
            row = [None, None]
        if self.stuck:
            mode = row[1] or self._mode(step_s)
            su = mode.stick_u
            needed = self.y[Y_STICK_X] + su[0] * tau + su[1] * u[1] + su[2] * u[2]
            if abs(needed) <= self.stiction_nm:
                u[0] = tau
                return mode
            self.stuck = False
            self.direction = -math.copysign(1.0, needed)
        omega = float(self.x[self.nq])
        if omega != 0.0:
            self.direction = math.copysign(1.0, omega)
        u[0] = tau - self.coulomb_nm * self.direction
        return row[0] or self._mode(step_s)

    def _events(self, y: list[float]) -> bool:
        """Whether the interval that ended in ``y`` holds an event (redo it in substeps)."""
        # The sliding motor reaches zero speed (or reverses) within the interval.
        if not self.stuck and self.direction != 0.0 and y[Y_OMEGA] * self.direction <= 0.0:
            return True
        if self.spring is None:
            return False
        if self.in_contact:  # the contact force would pull: the rod leaves the object
            return -self.side * y[Y_FORCE] < 0.0
        return self.side * y[Y_GAP] > 0.0  # the rod has reached the object's surface

    # -- stepping --------------------------------------------------------------------
    def _advance_fine(self, voltage: float, t0: float) -> None:
        # (The event tests of _events spelt out, the names bound once: this loop is the
        # cost of a sample with an event.)
        h = self.h
        nx, nq, side = self.nx, self.nq, self.side
        xu, choose, evaluate = self.xu, self._choose, self._evaluate
        has_spring = self.spring is not None
        force_sum = 0.0
        for i in range(self.n_fine):
            gap_old = side * self.y[Y_GAP]
            mode = choose(voltage, h)
            xu[:nx] = self.x
            xu[nx], xu[nx + 1], xu[nx + 2] = self.u
            # The next state from G (the stiff contact force magnifies any change in its
            # round-off), its outputs and the substep's mean contact force from the
            # fused rows.
            tail = mode.fused_out.dot(xu).tolist()
            if self.in_contact:
                force_sum += max(0.0, -side * tail[N_OUT])
            self.x = mode.G.dot(xu)
            y = tail[:N_OUT]
            if not self.stuck and self.direction != 0.0 and y[Y_OMEGA] * self.direction <= 0.0:
                # The motor stops inside this substep: stick if friction can hold it.
                self.x[nq] = 0.0
                self.direction = 0.0
                if self.stiction_nm > 0:
                    self.stuck = True
                    y = evaluate(self._mode(h))
                    if abs(y[Y_STICK]) > self.stiction_nm:
                        self.stuck = False
                y = evaluate(self._mode(h))
            if has_spring:
                if not self.in_contact:
                    if side * y[Y_GAP] > 0.0:  # it touches
                        self.in_contact = True
                        if self.first_contact is None:
                            gap_new = side * y[Y_GAP]
                            frac = gap_old / (gap_old - gap_new) if gap_old < 0.0 else 0.0
                            self.first_contact = t0 + (i + frac) * h
                        y = evaluate(self._mode(h))
                elif -side * y[Y_FORCE] < 0.0:  # it releases
                    self.in_contact = False
                    y = evaluate(self._mode(h))
            self.y = y
        self.force_mean_n = force_sum / self.n_fine  # the substeps' exact means
        # Leave y consistent with a full-sample mode for the next stick check.
        self.y = evaluate(self._mode(self.ts))

    @property
    def normal_force(self) -> float:
        """Force of the rod on the object (N, >= 0)."""
        return max(0.0, -self.side * self.y[Y_FORCE]) if self.in_contact else 0.0


class PairStepper:
    """Both planes' full samples in one matrix-vector product (the twin's hot path).

    Parameters
    ----------
    az, el : PlaneState
        The azimuth and elevation planes.
    """

    def __init__(self, az: PlaneState, el: PlaneState) -> None:
        self.az, self.el = az, el
        self.clear()

    def clear(self) -> None:
        """Forget the joint products and the input (a plane's model has changed)."""
        self._joint: dict[tuple[int, int], FloatArray] = {}
        self._xu = np.zeros(self.az.nx + self.el.nx + 6)
        self.forget_states()

    def forget_states(self) -> None:
        """The planes' states are no longer views of the input's head (a reset)."""
        self._x_az: FloatArray | None = None
        self._x_el: FloatArray | None = None

    def precompute_modes(self) -> None:
        """Every mode of both planes, and the joint product of every pair of full-sample
        modes."""
        self.az.precompute_modes()
        self.el.precompute_modes()
        for ma in self.az.coarse_modes():
            for me in self.el.coarse_modes():
                self._joint.setdefault((id(ma), id(me)), _fuse_pair(ma.fused, me.fused))

    def step(self, voltage_azimuth_v: float, voltage_elevation_v: float, t0: float) -> None:
        """Hold the voltages for one sample from ``t0`` (s), both planes.

        Parameters
        ----------
        voltage_azimuth_v, voltage_elevation_v : float
            The two motor voltages (V).
        t0 : float
            The sample's start (s), for the contact instant.
        """
        az, el = self.az, self.el
        # Both planes in one product (see _fuse_pair): [x_az, u_az, x_el, u_el] to
        # [x_az+, -, x_el+, -, y_az+, f_az, y_el+, f_el]; its head is the next product's
        # input, so a plane stepped without an event is not copied.  A plane with an event
        # is redone in substeps.
        ma = az._choose(voltage_azimuth_v, az.ts)
        me = el._choose(voltage_elevation_v, el.ts)
        key = (id(ma), id(me))
        joint = self._joint.get(key)
        if joint is None:
            joint = self._joint[key] = _fuse_pair(ma.fused, me.fused)
        xu = self._xu
        na, ne = az.nx, el.nx
        e0 = na + 3  # where the elevation's block starts
        n_in = e0 + ne + 3
        if az.x is not self._x_az:  # the plane's state is not this buffer's head
            xu[:na] = az.x
        if el.x is not self._x_el:
            xu[e0 : e0 + ne] = el.x
        u = az.u
        xu[na], xu[na + 1], xu[na + 2] = u
        u = el.u
        xu[n_in - 3], xu[n_in - 2], xu[n_in - 1] = u
        z = joint.dot(xu)  # (the method: less overhead than @ or np.dot's dispatch)
        tail = z[n_in:].tolist()  # both planes' outputs and mean contact forces
        y = tail[:N_OUT]
        if az._events(y):
            az._advance_fine(voltage_azimuth_v, t0)
            self._x_az = None
        else:
            az.force_mean_n = max(0.0, -az.side * tail[N_OUT]) if az.in_contact else 0.0
            az.x = self._x_az = z[:na]
            az.y = y
        y = tail[N_OUT + 1 : 2 * N_OUT + 1]
        if el._events(y):
            el._advance_fine(voltage_elevation_v, t0)
            self._x_el = None
        else:
            el.force_mean_n = max(0.0, -el.side * tail[-1]) if el.in_contact else 0.0
            el.x = self._x_el = z[e0 : e0 + ne]
            el.y = y
        self._xu = z[:n_in]


def _fuse_pair(fused_az: FloatArray, fused_el: FloatArray) -> FloatArray:
    """Both planes' fused maps (``[G; out G; force_mean]``, :class:`~.plane.Mode`) in one
    matrix, from ``[x_az, u_az, x_el, u_el]`` to ``[x_az+, 0, x_el+, 0, y_az, f_az, y_el,
    f_el]``: the next states where the input holds them (zero rows where the inputs go),
    then the outputs."""
    na, ne = fused_az.shape[1] - 3, fused_el.shape[1] - 3
    n_in = na + ne + 6
    joint = np.zeros((n_in + 2 * (N_OUT + 1), n_in))
    joint[:na, : na + 3] = fused_az[:na]
    joint[na + 3 : na + 3 + ne, na + 3 :] = fused_el[:ne]
    joint[n_in : n_in + N_OUT + 1, : na + 3] = fused_az[na:]
    joint[n_in + N_OUT + 1 :, na + 3 :] = fused_el[ne:]
    return joint
