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
from numpy.typing import NDArray

from ..backend import Backend, Sample
from ..errors import UserError
from ..params import SystemParams
from .objects import Axis, Cylinder
from .plane import PlaneModel
from .sensor import FTSensor
from .stepper import Y_FORCE, Y_OMEGA, Y_SHEAR, Y_TIP, Y_TORQUE, PairStepper, PlaneState

__all__ = ["SLIDE_SMOOTHING_M_S", "DigitalTwin", "GroundTruth"]

SLIDE_SMOOTHING_M_S = 1e-4
"""Coulomb friction along the rod reaches its full value at this sliding speed (m/s)
(``tanh(v / 1e-4)``): a sign that does not chatter when the contact point stands still."""

_TRUTH_COLUMNS = (
    "time_s",
    "angle_az",
    "angle_el",
    "contact_az",
    "contact_el",
    "force_az",
    "force_el",
    "tip_az",
    "tip_el",
    "torque_az",
    "torque_el",
    "force_mean_az",
    "force_mean_el",
    "point_az",
    "point_el",
)
"""The columns of the twin's per-sample record (:meth:`DigitalTwin.ground_truth`)."""

FloatArray = NDArray[np.float64]
_TWO_PI = 2 * math.pi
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
    contact_force_mean_n : ndarray, shape (N, 2)
        The contact force averaged over the sample interval that ends at each sample (N):
        exactly (the integral of the linear model's output along the step, summed over its
        substeps when the sample held an event); 0 for the first sample.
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
    contact_force_mean_n: FloatArray
    contact_point_m: FloatArray
    tip_deflection_m: FloatArray
    coupling_torque_nm: FloatArray
    first_contact_s: tuple[float | None, float | None]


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
    precompute_modes : bool
        Compute every mode the planes can enter (and their joint products) now and at
        every change of an object, not at the first sample that enters each: then no
        sample builds a matrix exponential, as a real-time loop needs (``twin serve``).
        The results are the same either way.
    """

    def __init__(
        self,
        params: SystemParams,
        objects: Sequence[Cylinder] = (),
        *,
        seed: int = 0,
        initial_angles_rad: tuple[float, float] = (0.0, 0.0),
        precompute_modes: bool = False,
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
            PlaneState(params, axis, by_axis.get(axis), angle)
            for axis, angle in zip(AXIS_ORDER, initial_angles_rad, strict=True)
        ]
        self._ts = params.control.sample_time_s
        self._cpr = params.twin.counts_per_rev
        self._weight = (
            params.twin_beam.mass_kg + params.twin_beam.tip_mass_kg
        ) * params.gravity_m_s2
        self._pair = PairStepper(self._planes[0], self._planes[1])
        self._precompute = precompute_modes
        if precompute_modes:
            self._pair.precompute_modes()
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
        self._pair.forget_states()
        self._t = 0.0
        self._k = 0
        self._sensor = FTSensor(
            self.params.twin.sensor, self._ts, np.random.default_rng(self._seed)
        )
        self._truth: list[tuple[float, ...]] = []
        self._active = True
        return self._sample()

    def remove_object(self, axis: Axis) -> None:
        """Take the object away from ``axis``'s plane, now (the rod springs free).

        For fault experiments: an object that is knocked over or moved out of reach during
        a run.  It stays away for the rest of this twin's life, resets included.

        Parameters
        ----------
        axis : {"azimuth", "elevation"}
            The plane whose object goes.
        """
        plane = self._planes[AXIS_ORDER.index(axis)]
        if plane.spring is None:
            raise UserError(f"DigitalTwin.remove_object: there is no object in {axis!r}")
        plane.spring = None
        plane.in_contact = False
        plane.y = plane.evaluate_full_sample()
        self.objects = tuple(o for o in self.objects if o.axis != axis)

    def add_object(self, obj: Cylinder) -> None:
        """Put ``obj`` in its plane now, the rod as it is (for fault experiments: an object
        that appears in the sweep's path).  Its plane must have none; it stays for the rest
        of this twin's life, resets included.

        Parameters
        ----------
        obj : Cylinder
            The object; one placed inside the rod is refused.
        """
        plane = self._planes[AXIS_ORDER.index(obj.axis)]
        if plane.spring is not None:
            raise UserError(
                f"DigitalTwin.add_object: {obj.axis!r} has an object already (move_object moves it)"
            )
        self._retarget(plane, obj)
        self.objects = (*self.objects, obj)

    def move_object(self, obj: Cylinder) -> None:
        """Replace the object of ``obj``'s plane with ``obj``, now: the rod, touching or
        not, starts out of contact with the new one (for fault experiments: an object
        pushed away, or into the rod's path, during a run).

        Parameters
        ----------
        obj : Cylinder
            The object where it now stands; one placed inside the rod is refused.
        """
        plane = self._planes[AXIS_ORDER.index(obj.axis)]
        if plane.spring is None:
            raise UserError(f"DigitalTwin.move_object: there is no object in {obj.axis!r}")
        self._retarget(plane, obj)
        self.objects = (*(o for o in self.objects if o.axis != obj.axis), obj)

    def _retarget(self, plane: PlaneState, obj: Cylinder | None) -> None:
        plane.retarget(obj)
        self._pair.clear()  # the old modes are gone (their ids may be reused)
        if self._precompute:
            self._pair.precompute_modes()

    def close(self) -> None:
        """Deactivate: the twin takes no more steps until :meth:`reset` (its record stays)."""
        self._active = False

    def left_alone(self, duration_s: float, volts: tuple[float, float] = (0.0, 0.0)) -> None:
        """Go on after :meth:`close` with no controller: the robot holds ``volts`` for
        ``duration_s`` (what its own watchdog applies once its controller is gone); the
        record goes on with it.

        Parameters
        ----------
        duration_s : float
            How long (s).
        volts : tuple of float
            The two motor voltages (V).
        """
        active, self._active = self._active, True
        try:
            for _ in range(round(duration_s / self.sample_time_s)):
                self.step(*volts)
        finally:
            self._active = active

    def step(self, voltage_azimuth_v: float, voltage_elevation_v: float) -> Sample:
        """Hold the voltages for one sample time and return the next sample.

        Parameters
        ----------
        voltage_azimuth_v, voltage_elevation_v : float
            The two motor voltages (V).
        """
        if not self._active:
            raise RuntimeError("DigitalTwin.step: the twin is closed; reset() it first")
        self._pair.step(voltage_azimuth_v, voltage_elevation_v, self._t)
        self._k += 1
        self._t = self._k * self._ts
        return self._sample()

    def _sample(self) -> Sample:
        az, el = self._planes
        ya, ye = az.y, el.y
        theta_az = az.angle0 + float(az.x[0])
        theta_el = el.angle0 + float(el.x[0])
        # The normal forces (az.normal_force, el.normal_force), read once.
        force_az = max(0.0, -az.side * ya[Y_FORCE]) if az.in_contact else 0.0
        force_el = max(0.0, -el.side * ye[Y_FORCE]) if el.in_contact else 0.0
        axial = self._weight * math.sin(theta_el)
        if az.mu and az.in_contact:
            slide = az.side * az.reach * ya[Y_OMEGA]
            axial -= az.mu * force_az * math.tanh(slide / SLIDE_SMOOTHING_M_S)
        if el.mu and el.in_contact:
            slide = el.side * el.reach * ye[Y_OMEGA]
            axial -= el.mu * force_el * math.tanh(slide / SLIDE_SMOOTHING_M_S)
        ft = self._sensor.read((ye[Y_SHEAR], ya[Y_SHEAR], axial, -ya[Y_TORQUE], ye[Y_TORQUE], 0.0))
        t = self._t
        self._truth.append(
            (
                t,
                theta_az,
                theta_el,
                float(az.in_contact),
                float(el.in_contact),
                force_az,
                force_el,
                ya[Y_TIP],
                ye[Y_TIP],
                ya[Y_TORQUE],
                ye[Y_TORQUE],
                az.force_mean_n,
                el.force_mean_n,
                az.s_c,
                el.s_c,
            )
        )
        cpr = self._cpr
        counts = (
            math.floor(theta_az / _TWO_PI * cpr),
            math.floor(theta_el / _TWO_PI * cpr),
        )
        return Sample(t, counts, ft)

    def ground_truth(self) -> GroundTruth:
        """Everything recorded since :meth:`reset`."""
        a = np.asarray(self._truth)
        az, el = self._planes

        def pair(name: str) -> FloatArray:
            i = _TRUTH_COLUMNS.index(f"{name}_az")
            return a[:, i : i + 2]

        in_contact = pair("contact") > 0.5
        points = np.where(in_contact, pair("point"), np.nan)
        return GroundTruth(
            time_s=a[:, _TRUTH_COLUMNS.index("time_s")],
            motor_angle_rad=pair("angle"),
            in_contact=in_contact,
            contact_force_n=pair("force"),
            contact_force_mean_n=pair("force_mean"),
            contact_point_m=points,
            tip_deflection_m=pair("tip"),
            coupling_torque_nm=pair("torque"),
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

    def kick(self, axis: Axis, position_m: float, impulse_n_s: float) -> None:
        """Strike the rod: a transverse impulse at ``position_m``, now (a disturbance test).

        The velocities jump by ``M^-1 n impulse`` (``n`` the point's shape vector); a motor
        held by its stiction stays where it is, only the rod's velocities jump.

        Parameters
        ----------
        axis : {'azimuth', 'elevation'}
            The plane of the impulse.
        position_m : float
            Where along the rod, in (0, L] (m).
        impulse_n_s : float
            The impulse (N s), signed like the plane's displacement.
        """
        plane = self._planes[AXIS_ORDER.index(axis)]
        length = plane.model.beam.length_m
        if not (0 < position_m <= length and math.isfinite(impulse_n_s)):
            raise UserError(
                f"DigitalTwin.kick: position_m={position_m!r} must lie in (0, {length}] "
                f"and impulse_n_s={impulse_n_s!r} be finite"
            )
        m, nq = plane.model, plane.nq
        load = m.contact_vector(position_m) * impulse_n_s
        dv = np.zeros(nq)
        if plane.stuck:
            dv[1:] = np.linalg.solve(m.M[1:, 1:], load[1:])
        else:
            dv[:] = np.linalg.solve(m.M, load)
        plane.x = plane.x.copy()
        plane.x[nq:] += dv
        plane.y = plane._evaluate(plane._mode(plane.ts))

    def pinned_damping_ratio(self, axis: Axis) -> tuple[float, float]:
        """The rod's own pinned mode in contact, the motor held: ``(frequency_rad_s, zeta)``.

        The lowest mode of the plane's model with its contact spring and the motor still
        (ground truth for a damping test; the controller never sees it).

        Parameters
        ----------
        axis : {'azimuth', 'elevation'}
            The plane.
        """
        plane = self._planes[AXIS_ORDER.index(axis)]
        if plane.spring is None:
            raise UserError(f"DigitalTwin.pinned_damping_ratio: no object in the {axis} plane")
        A = plane.model._matrices(plane.spring, True)[0]
        nq = plane.nq
        keep = np.r_[1:nq, nq + 1 : 2 * nq]  # without the held motor's angle and speed
        s = np.linalg.eigvals(A[np.ix_(keep, keep)])
        s = s[s.imag > 1e-6]
        low = s[np.argmin(np.abs(s))]
        return float(abs(low)), float(-low.real / abs(low))

    def set_state(self, axis: Axis, x: FloatArray) -> None:
        """Overwrite one plane's state ``[q, q']`` (for validation experiments).

        Parameters
        ----------
        axis : {'azimuth', 'elevation'}
            The plane.
        x : ndarray
            Its state ``[q, q']`` (the plane's shape).
        """
        plane = self._planes[AXIS_ORDER.index(axis)]
        if x.shape != plane.x.shape:
            raise ValueError(f"state shape {x.shape} != {plane.x.shape}")
        plane.x = np.array(x, dtype=float)
        plane.stuck = False
        plane.direction = 0.0
        plane.y = plane._evaluate(plane._mode(plane.ts))
