"""The digital twin: two bending planes on two motors, an F/T sensor, encoders, objects.

It satisfies :class:`flexantenna.backend.Backend`: motor voltages in, encoder counts and
a six-axis F/T sample out, one sample time per call.  Inside, each plane is stepped with
the exact discretisation of :mod:`.plane`.  A sample that holds an event (the rod touching
or leaving an object, the motor sticking or breaking away) is redone in
``event_substeps`` substeps and switched at the substep where the event happens; the true
contact instant is interpolated inside that substep (the paper's "analog impact
detector").  Ground truth is recorded every sample (:meth:`DigitalTwin.ground_truth`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..backend import Backend, Sample
from ..errors import UserError
from ..params import SystemParams
from .objects import Axis, Cylinder
from .plane import ContactSpring, Mode, PlaneModel
from .sensor import FTSensor

__all__ = ["DigitalTwin", "GroundTruth"]

FloatArray = NDArray[np.float64]
AXIS_ORDER: tuple[Axis, Axis] = ("azimuth", "elevation")


@dataclass(frozen=True)
class GroundTruth:
    """What really happened, one row per sample.

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        Sample times (s).
    motor_angle_rad : ndarray, shape (N, 2)
        True azimuth and elevation angles (rad, output side).
    in_contact : ndarray of bool, shape (N, 2)
        Rod touching an object in each plane.
    contact_force_n : ndarray, shape (N, 2)
        Normal force the rod exerts on the object (N, >= 0).
    contact_point_m : ndarray, shape (N, 2)
        Contact point from the base (m); NaN when not touching.
    tip_deflection_m : ndarray, shape (N, 2)
        Rod tip deflection in the base frame (m).
    coupling_torque_nm : ndarray, shape (N, 2)
        True coupling torque of each plane (N m, the paper's sign).
    first_contact_s : tuple of float or None
        True instant of the first touch in each plane (s), interpolated inside a substep.
    """

    time_s: FloatArray
    motor_angle_rad: FloatArray
    in_contact: NDArray[np.bool_]
    contact_force_n: FloatArray
    contact_point_m: FloatArray
    tip_deflection_m: FloatArray
    coupling_torque_nm: FloatArray
    first_contact_s: tuple[float | None, float | None]


class _Plane:
    """Mutable state of one plane during a run (hot path: plain floats, one matvec)."""

    def __init__(
        self, params: SystemParams, axis: Axis, obj: Cylinder | None, angle0_rad: float
    ) -> None:
        motor = params.azimuth if axis == "azimuth" else params.elevation
        self.axis = axis
        self.angle0 = angle0_rad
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
            if self.s_c > params.beam.length_m:
                raise UserError(
                    f"{axis} object at {obj.center_m} is beyond the rod's reach "
                    f"(contact at {self.s_c:.4f} m > L = {params.beam.length_m} m)"
                )
            points = (self.s_c,)
        self.model = PlaneModel(params.beam, motor, params.twin.rod, points)
        if obj is not None:
            c = params.twin.contact
            k = obj.stiffness_n_m if obj.stiffness_n_m is not None else c.stiffness_n_m
            beam = params.beam
            local_mass = beam.linear_density_kg_m * beam.length_m / params.twin.rod.n_elements
            damping = (
                obj.damping_n_s_m
                if obj.damping_n_s_m is not None
                else 2.0 * c.damping_ratio * math.sqrt(k * local_mass)
            )
            self.spring = ContactSpring(self.s_c, k, damping)
            self.side = obj.side
            # Surface position at s_c in the base frame, relative to the plane's zero angle.
            self.z_c = self.s_c * (obj.touch_angle_rad(rod_r) - angle0_rad)
            self.mu = (
                c.friction_coefficient
                if obj.friction_coefficient is None
                else obj.friction_coefficient
            )
            self.reach = obj.reach_m(rod_r)
        self.gain = motor.torque_constant_output_nm_per_v
        self.v_sat = motor.saturation_v
        self.tau_s = motor.torque_constant_output_nm_per_v * motor.dead_zone_v
        self.tau_c = params.twin.friction.coulomb_ratio * self.tau_s
        self.g = params.gravity_m_s2 if axis == "elevation" else 0.0
        self.nq = self.model.nq
        self.nx = self.model.n_x
        self.ts = params.control.sample_time_s
        self.n_fine = params.twin.event_substeps
        self._coarse: list[list[Mode | None]] = [[None, None], [None, None]]
        self.reset()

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
        self.stuck = self.tau_s > 0
        self.direction = 0.0
        self.first_contact: float | None = None
        self.y = self._evaluate(self._mode(self.ts))

    # -- helpers ---------------------------------------------------------------------
    def _mode(self, step_s: float) -> Mode:
        if step_s == self.ts:  # the four full-sample modes, looked up without hashing
            row = self._coarse[self.in_contact]
            mode = row[self.stuck]
            if mode is None:
                mode = self.model.mode(self.spring if self.in_contact else None, self.stuck, step_s)
                row[self.stuck] = mode
            return mode
        return self.model.mode(self.spring if self.in_contact else None, self.stuck, step_s)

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
        tau = self.gain * min(max(voltage, -self.v_sat), self.v_sat)
        u = self.u
        u[1] = self.g * math.cos(self.angle0 + float(self.x[0])) if self.g else 0.0
        if self.stuck:
            mode = self._mode(step_s)
            su = mode.stick_u
            needed = self.y[7] + su[0] * tau + su[1] * u[1] + su[2] * u[2]
            if abs(needed) <= self.tau_s:
                u[0] = tau
                return mode
            self.stuck = False
            self.direction = -math.copysign(1.0, needed)
        omega = float(self.x[self.nq])
        if omega != 0.0:
            self.direction = math.copysign(1.0, omega)
        u[0] = tau - self.tau_c * self.direction
        return self._mode(step_s)

    def _events(self, y: list[float]) -> bool:
        if not self.stuck and self.direction != 0.0 and y[4] * self.direction <= 0.0:
            return True
        if self.spring is None:
            return False
        if self.in_contact:
            return -self.side * y[2] < 0.0
        return self.side * y[3] > 0.0

    # -- stepping --------------------------------------------------------------------
    def _advance_fine(self, voltage: float, t0: float) -> None:
        h = self.ts / self.n_fine
        for i in range(self.n_fine):
            gap_old = self.side * self.y[3]
            mode = self._choose(voltage, h)
            self.xu[: self.nx] = self.x
            self.xu[self.nx] = self.u[0]
            self.xu[self.nx + 1] = self.u[1]
            self.xu[self.nx + 2] = self.u[2]
            self.x = mode.G @ self.xu
            y = self._evaluate(mode)
            if not self.stuck and self.direction != 0.0 and y[4] * self.direction <= 0.0:
                # The motor stops inside this substep: stick if friction can hold it.
                self.x[self.nq] = 0.0
                self.direction = 0.0
                if self.tau_s > 0:
                    self.stuck = True
                    y = self._evaluate(self._mode(h))
                    if abs(y[6]) > self.tau_s:
                        self.stuck = False
                y = self._evaluate(self._mode(h))
            if self.spring is not None:
                if not self.in_contact and self.side * y[3] > 0.0:
                    self.in_contact = True
                    if self.first_contact is None:
                        gap_new = self.side * y[3]
                        frac = gap_old / (gap_old - gap_new) if gap_old < 0.0 else 0.0
                        self.first_contact = t0 + (i + frac) * h
                    y = self._evaluate(self._mode(h))
                elif self.in_contact and -self.side * y[2] < 0.0:
                    self.in_contact = False
                    y = self._evaluate(self._mode(h))
            self.y = y
        # Leave y consistent with a full-sample mode for the next stick check.
        self.y = self._evaluate(self._mode(self.ts))

    @property
    def normal_force(self) -> float:
        """Force of the rod on the object (N, >= 0)."""
        return max(0.0, -self.side * self.y[2]) if self.in_contact else 0.0


class DigitalTwin(Backend):
    """The simulated robot; a :class:`~flexantenna.backend.Backend`.

    Parameters
    ----------
    params : SystemParams
        The antenna and the twin's own parameters (``params.twin``).
    objects : sequence of Cylinder
        At most one object per plane.
    seed : int
        Seed of the sensor's noise, bias and drift.
    initial_angles_rad : tuple of float
        Azimuth and elevation angles at reset (rad); the elevation angle sets gravity.
    """

    def __init__(
        self,
        params: SystemParams,
        objects: Sequence[Cylinder] = (),
        *,
        seed: int = 0,
        initial_angles_rad: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        by_axis: dict[str, Cylinder] = {}
        for obj in objects:
            if obj.axis in by_axis:
                raise UserError(f"at most one object per plane; two in {obj.axis!r}")
            by_axis[obj.axis] = obj
        self.params = params
        self.objects = tuple(objects)
        self._seed = seed
        self._planes = [
            _Plane(params, axis, by_axis.get(axis), angle)
            for axis, angle in zip(AXIS_ORDER, initial_angles_rad, strict=True)
        ]
        self._ts = params.control.sample_time_s
        self._cpr = params.twin.counts_per_rev
        self._weight = params.beam.mass_kg * params.gravity_m_s2
        self._joint: dict[tuple[int, int], FloatArray] = {}
        self._xu = np.zeros(sum(p.nx + 3 for p in self._planes))
        self.reset()

    @property
    def sample_time_s(self) -> float:
        """Sampling time ``Ts`` (s)."""
        return self._ts

    @property
    def counts_per_rev(self) -> int:
        """Encoder counts per output revolution."""
        return int(self._cpr)

    @property
    def planes(self) -> tuple[PlaneModel, PlaneModel]:
        """The two planes' models (azimuth, elevation)."""
        return self._planes[0].model, self._planes[1].model

    def reset(self) -> Sample:
        """Back to rest at the initial angles, time 0; new sensor bias from the seed."""
        for p in self._planes:
            p.reset()
        self._t = 0.0
        self._k = 0
        self._sensor = FTSensor(
            self.params.twin.sensor, self._ts, np.random.default_rng(self._seed)
        )
        self._truth: list[tuple[float, ...]] = []
        self._active = True
        return self._sample()

    def close(self) -> None:
        """Deactivate: the twin takes no more steps until :meth:`reset` (its record stays)."""
        self._active = False

    def step(self, voltage_azimuth_v: float, voltage_elevation_v: float) -> Sample:
        """Hold the voltages for one sample time and return the next sample.

        Parameters
        ----------
        voltage_azimuth_v, voltage_elevation_v : float
            The two motor voltages (V).
        """
        if not self._active:
            raise RuntimeError("DigitalTwin.step: the twin is closed; reset() it first")
        az, el = self._planes
        # Both planes in one product: block-diag([G; out G]) maps [x_az, u_az, x_el, u_el]
        # to [x_az+, y_az+, x_el+, y_el+]; a plane with an event is redone in substeps.
        ma = az._choose(voltage_azimuth_v, self._ts)
        me = el._choose(voltage_elevation_v, self._ts)
        key = (id(ma), id(me))
        joint = self._joint.get(key)
        if joint is None:
            joint = scipy.linalg.block_diag(ma.fused, me.fused)
            self._joint[key] = joint
        xu = self._xu
        na, ne = az.nx, el.nx
        xu[:na] = az.x
        xu[na : na + 3] = az.u
        xu[na + 3 : na + 3 + ne] = el.x
        xu[na + 3 + ne :] = el.u
        z = joint @ xu
        for plane, lo, n, voltage in (
            (az, 0, na, voltage_azimuth_v),
            (el, na + 8, ne, voltage_elevation_v),
        ):
            y = z[lo + n : lo + n + 8].tolist()
            if plane._events(y):
                plane._advance_fine(voltage, self._t)
            else:
                plane.x = z[lo : lo + n]
                plane.y = y
        self._k += 1
        self._t = self._k * self._ts
        return self._sample()

    def _sample(self) -> Sample:
        az, el = self._planes
        ya, ye = az.y, el.y
        theta_el = el.angle
        axial = self._weight * math.sin(theta_el)
        for p in self._planes:
            if p.mu and p.in_contact:
                slide = p.side * p.reach * p.y[4]
                axial -= p.mu * p.normal_force * math.tanh(slide / 1e-4)
        ft = self._sensor.read((ye[1], ya[1], axial, -ya[0], ye[0], 0.0))
        theta_az = az.angle
        self._truth.append(
            (
                self._t,
                theta_az,
                theta_el,
                float(az.in_contact),
                float(el.in_contact),
                az.normal_force,
                el.normal_force,
                ya[5],
                ye[5],
                ya[0],
                ye[0],
            )
        )
        counts = (
            math.floor(theta_az / (2 * math.pi) * self._cpr),
            math.floor(theta_el / (2 * math.pi) * self._cpr),
        )
        return Sample(self._t, counts, ft)

    def ground_truth(self) -> GroundTruth:
        """Everything recorded since :meth:`reset`."""
        a = np.asarray(self._truth)
        az, el = self._planes
        in_contact = a[:, 3:5] > 0.5
        points = np.where(in_contact, np.array([az.s_c, el.s_c])[None, :], np.nan)
        return GroundTruth(
            time_s=a[:, 0],
            motor_angle_rad=a[:, 1:3],
            in_contact=in_contact,
            contact_force_n=a[:, 5:7],
            contact_point_m=points,
            tip_deflection_m=a[:, 7:9],
            coupling_torque_nm=a[:, 9:11],
            first_contact_s=(az.first_contact, el.first_contact),
        )

    def energy_j(self) -> tuple[float, float]:
        """Kinetic + elastic energy of each plane (J), without gravity or contact springs."""
        az, el = self._planes
        return az.model.energy_j(az.x), el.model.energy_j(el.x)

    def angular_momentum_nms(self) -> tuple[float, float]:
        """Angular momentum of motor and rod about each motor axis (N m s)."""
        az, el = self._planes
        return (
            float(az.model.M[0] @ az.x[az.nq :]),
            float(el.model.M[0] @ el.x[el.nq :]),
        )

    def set_state(self, axis: Axis, x: FloatArray) -> None:
        """Overwrite one plane's state ``[q, q']`` (for validation experiments)."""
        plane = self._planes[AXIS_ORDER.index(axis)]
        if x.shape != plane.x.shape:
            raise ValueError(f"state shape {x.shape} != {plane.x.shape}")
        plane.x = np.array(x, dtype=float)
        plane.stuck = False
        plane.direction = 0.0
        plane.y = plane._evaluate(plane._mode(plane.ts))
