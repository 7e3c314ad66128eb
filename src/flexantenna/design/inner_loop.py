"""The motor position inner loop (Sec. 6.1).

Plant (output side of the 1:100 gear, Table 1 reflected): ``J theta'' + B theta' =
n Km V - Gamma_coup`` with ``J = n^2 J0``, ``B = n^2 v``.  The beam's coupling torque is a
disturbance; a compensator feeds its estimate forward, and a dead-zone compensator adds
``sign(V) V_f``.

Controller (two degrees of freedom, polynomial form)::

    V = [T(s) theta* - R(s) theta] / (s (tau s + 1)),
    R(s) = k2 s^2 + k1 s + k0           (a PID with a derivative filter tau),
    T(s) = (k0 / p_m^2) (s - p_m)^2     (the part that places the two zeros at p_m).

``s (J s + B) s (tau s + 1) + n Km R(s) = J tau (s - p_m)^4`` fixes ``tau, k2, k1, k0``
algebraically (coefficients of s^3 ... s^0), so the four closed-loop poles sit at ``p_m``;
``T`` then makes ``theta / theta* = n Km T / (J tau (s - p_m)^4) = 1/(1 + eps s)^2``.

Discretisation: the controller polynomials are sampled with Tustin (bilinear) at ``Ts``;
:func:`discrete_check` shows the sampled loop keeps the designed poles and step response.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import UserError
from ..lazy import lazy_module
from ..params.robot import ControlParams, MotorParams

if TYPE_CHECKING:
    import control
else:
    control = lazy_module("control")

__all__ = [
    "DiscreteCheck",
    "InnerLoopDesign",
    "VoltageCheck",
    "compensate_dead_zone",
    "design_inner_loop",
    "discrete_check",
    "required_voltage",
    "smooth_ramp",
    "smooth_ramp_at",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class InnerLoopDesign:
    """The designed inner loop of one motor.

    Attributes
    ----------
    motor : MotorParams
        The motor (Table 1, motor side).
    pole_rad_s : float
        ``p_m`` (1/s, negative).
    tau_s : float
        Derivative filter time constant (s).
    k0, k1, k2 : float
        ``R(s) = k2 s^2 + k1 s + k0`` (V/rad s^-1, V/rad, V s/rad).
    """

    motor: MotorParams
    pole_rad_s: float
    tau_s: float
    k0: float
    k1: float
    k2: float

    @property
    def eps_s(self) -> float:
        """``eps = -1 / p_m`` (s)."""
        return -1.0 / self.pole_rad_s

    @property
    def kp_v_per_rad(self) -> float:
        """Proportional gain of ``R/(s(tau s+1)) = Kp + Ki/s + Kd s/(tau s+1)`` (V/rad)."""
        return self.k1 - self.k0 * self.tau_s

    @property
    def ki_v_per_rad_s(self) -> float:
        """Integral gain (V / (rad s))."""
        return self.k0

    @property
    def kd_v_s_per_rad(self) -> float:
        """Derivative gain (V s / rad)."""
        return self.k2 - self.kp_v_per_rad * self.tau_s

    @property
    def t_poly(self) -> FloatArray:
        """``T(s)`` coefficients, highest first."""
        p = self.pole_rad_s
        return (self.k0 / p**2) * np.array([1.0, -2.0 * p, p * p])

    def plant(self) -> control.TransferFunction:
        """``theta / V = n Km / (s (J s + B))`` (rad / V, output side)."""
        m = self.motor
        return control.tf(
            [m.torque_constant_output_nm_per_v],
            [m.inertia_output_kg_m2, m.viscous_friction_output_nm_s, 0.0],
        )

    def feedback_controller(self) -> control.TransferFunction:
        """``R(s) / (s (tau s + 1))`` acting on the measured angle (V / rad)."""
        return control.tf([self.k2, self.k1, self.k0], [self.tau_s, 1.0, 0.0])

    def reference_controller(self) -> control.TransferFunction:
        """``T(s) / (s (tau s + 1))`` acting on the reference (V / rad)."""
        return control.tf(list(self.t_poly), [self.tau_s, 1.0, 0.0])

    def closed_loop(self) -> control.TransferFunction:
        """``theta / theta*`` of the linear loop; equals ``1/(1 + eps s)^2``."""
        plant = self.plant()
        loop = control.feedback(plant, self.feedback_controller())
        return control.minreal(control.series(self.reference_controller(), loop), verbose=False)

    def disturbance_response(self) -> control.TransferFunction:
        """``theta / Gamma_coup`` (rad / N m) without compensation: integral action -> 0 at DC."""
        m = self.motor
        plant_torque = control.tf(
            [1.0], [m.inertia_output_kg_m2, m.viscous_friction_output_nm_s, 0.0]
        )
        c = control.series(
            self.feedback_controller(), control.tf([m.torque_constant_output_nm_per_v], [1.0])
        )
        return -control.feedback(plant_torque, c)


def design_inner_loop(motor: MotorParams, control_params: ControlParams) -> InnerLoopDesign:
    """Place the four closed-loop poles and the two zeros at ``p_m`` (algebraic design).

    Parameters
    ----------
    motor : MotorParams
        The motor and its gear.
    control_params : ControlParams
        The inner-loop pole ``p_m``.
    """
    J = motor.inertia_output_kg_m2
    B = motor.viscous_friction_output_nm_s
    g = motor.torque_constant_output_nm_per_v
    p = control_params.inner_pole_rad_s
    if -4.0 * p * J <= B:
        raise UserError(
            f"inner_pole_rad_s={p} is too slow for this motor: need -4 p_m J > B "
            f"(J={J:.3g} kg m^2, B={B:.3g} N m s) for a positive derivative filter"
        )
    tau = J / (-4.0 * p * J - B)
    k2 = (6.0 * p * p * J * tau - B) / g
    k1 = -4.0 * p**3 * J * tau / g
    k0 = p**4 * J * tau / g
    return InnerLoopDesign(motor, p, tau, k0, k1, k2)


def compensate_dead_zone(
    voltage_v: ArrayLike, dead_zone_v: float, *, band_v: float = 0.01
) -> FloatArray:
    """Add ``sign(V) V_f`` so that the drive's dead zone is cancelled.

    Inside ``|V| < band_v`` the compensation ramps linearly through zero, so a command that
    hovers around zero does not chatter between ``+V_f`` and ``-V_f``.

    Parameters
    ----------
    voltage_v : array_like
        The controller's output (V).
    dead_zone_v : float
        The drive's dead zone ``V_f`` (V).
    band_v : float
        Half-width of the linear ramp through zero (V).
    """
    v = np.asarray(voltage_v, dtype=float)
    out: FloatArray = v + dead_zone_v * np.clip(v / band_v, -1.0, 1.0)
    return out


@dataclass(frozen=True)
class DiscreteCheck:
    """The inner loop sampled at ``Ts``.

    Attributes
    ----------
    sample_time_s : float
        ``Ts`` (s).
    method : str
        How the controller was sampled (``"tustin"``); the plant is ZOH-sampled.
    poles_z : ndarray, shape (k,)
        Closed-loop poles of the sampled loop (complex).
    designed_pole_z : float
        ``exp(p_m Ts)``, where the designed poles map.
    max_step_error : float
        Largest |discrete - continuous| step response over 0.3 s (of a unit step).
    time_s : ndarray, shape (N,)
        The sample times of the step responses (s).
    step_sampled, step_continuous : ndarray, shape (N,)
        The unit step response of the sampled loop and of the continuous design (-).
    """

    sample_time_s: float
    method: str
    poles_z: NDArray[np.complex128]
    designed_pole_z: float
    max_step_error: float
    time_s: FloatArray
    step_sampled: FloatArray
    step_continuous: FloatArray


def discrete_check(design: InnerLoopDesign, sample_time_s: float) -> DiscreteCheck:
    """Sample the controller (Tustin) and the plant (ZOH); compare with the continuous loop.

    Parameters
    ----------
    design : InnerLoopDesign
        The continuous design.
    sample_time_s : float
        ``Ts`` (s).
    """
    method = "tustin"
    plant_d = control.sample_system(design.plant(), sample_time_s, method="zoh")
    fb_d = control.sample_system(design.feedback_controller(), sample_time_s, method=method)
    ref_d = control.sample_system(design.reference_controller(), sample_time_s, method=method)
    cl_d = control.series(ref_d, control.feedback(plant_d, fb_d))
    n = round(0.3 / sample_time_s)
    t: FloatArray = np.arange(n, dtype=np.float64) * sample_time_s
    y_d = np.asarray(control.step_response(cl_d, T=t).outputs, dtype=float)
    y_c = np.asarray(control.step_response(design.closed_loop(), T=t).outputs, dtype=float)
    return DiscreteCheck(
        sample_time_s=sample_time_s,
        method=method,
        poles_z=np.asarray(control.feedback(plant_d, fb_d).poles(), dtype=complex),
        designed_pole_z=math.exp(design.pole_rad_s * sample_time_s),
        max_step_error=float(np.max(np.abs(y_d - y_c))),
        time_s=t,
        step_sampled=y_d,
        step_continuous=y_c,
    )


def smooth_ramp(t_s: ArrayLike, *, speed_rad_s: float, ramp_time_s: float) -> FloatArray:
    """A sweep reference: from rest to ``speed_rad_s`` with a smoothstep acceleration (rad).

    Parameters
    ----------
    t_s : array_like
        Times since the start (s).
    speed_rad_s : float
        The cruise speed (rad/s).
    ramp_time_s : float
        Duration of the smooth start (s).
    """
    t = np.asarray(t_s, dtype=float)
    tr = ramp_time_s
    x = np.clip(t / tr, 0.0, 1.0)
    # velocity = speed * (3x^2 - 2x^3) during the ramp; integrate for position.
    ramp_pos = speed_rad_s * tr * (x**3 - 0.5 * x**4)
    out: FloatArray = np.where(t < tr, ramp_pos, speed_rad_s * tr * 0.5 + speed_rad_s * (t - tr))
    return out


def smooth_ramp_at(t_s: float, *, speed_rad_s: float, ramp_time_s: float) -> float:
    """:func:`smooth_ramp` at one time, in plain floats (the sweep's tick; rad).

    Parameters
    ----------
    t_s : float
        Time since the start (s).
    speed_rad_s : float
        The cruise speed (rad/s).
    ramp_time_s : float
        Duration of the smooth start (s).
    """
    tr = ramp_time_s
    if t_s >= tr:
        return speed_rad_s * tr * 0.5 + speed_rad_s * (t_s - tr)
    x = max(0.0, t_s / tr)
    return speed_rad_s * tr * (x**3 - 0.5 * x**4)


@dataclass(frozen=True)
class VoltageCheck:
    """Voltage the inner loop asks for along a reference.

    Attributes
    ----------
    peak_v : float
        Largest |V| including the dead-zone compensation (V).
    saturation_v : float
        The drive's limit (V).
    saturates : bool
        ``peak_v > saturation_v``.
    """

    peak_v: float
    saturation_v: float
    saturates: bool


def required_voltage(
    design: InnerLoopDesign,
    t_s: FloatArray,
    reference_rad: FloatArray,
    *,
    disturbance_nm: FloatArray | float = 0.0,
) -> VoltageCheck:
    """Voltage of the ideal loop (``theta = G_M theta*``) along ``reference_rad``.

    ``V = (J theta'' + B theta' + Gamma) / (n Km) + V_f sign``: the inverse plant along the
    designed response, plus the coupling-torque and dead-zone compensations.

    Parameters
    ----------
    design : InnerLoopDesign
        The loop.
    t_s : ndarray, shape (N,)
        Times (s).
    reference_rad : ndarray, shape (N,)
        The reference along them (rad).
    disturbance_nm : ndarray or float
        A load torque at the output (N m).
    """
    theta = control.forced_response(design.closed_loop(), T=t_s, U=reference_rad).outputs
    theta = np.asarray(theta, dtype=float)
    vel = np.gradient(theta, t_s)
    acc = np.gradient(vel, t_s)
    m = design.motor
    v = m.inertia_output_kg_m2 * acc + m.viscous_friction_output_nm_s * vel + disturbance_nm
    v = v / m.torque_constant_output_nm_per_v
    v_total = compensate_dead_zone(v, m.dead_zone_v)
    peak = float(np.max(np.abs(v_total)))
    return VoltageCheck(peak, m.saturation_v, peak > m.saturation_v)
