"""How close to the clamp a sweep can meet an object and still stop within the force limit.

Near the clamp the rod is stiff: pinned at ``l_c`` it resists a motor angle ``d`` beyond
the touch with ``F = 3 EI d / l_c^2`` at the contact.  A sweep at ``v`` is detected about
``DETECTION_SAMPLES`` samples after the touch and then brakes at the drive's saturation
torque, ``a = K_t V_sat / (J + rho L^3 / 3)``, so the motor runs on by
``d = v t_d + v^2 / (2 a)`` and the contact force reaches ``3 EI d / l_c^2``.  The contact
points where that exceeds the force limit, ``l_c < sqrt(3 EI d / F_lim)``, are beyond what
the reaction (the force-limit reflex, ``docs/safety.md``) can help: only a slower approach
keeps the force under the limit there.  Checked against the twin in ``tests/test_safety.py``.
"""

from __future__ import annotations

import math

from ..params.robot import RobotParams
from .settings import Axis, ExperimentSettings, axis_index

__all__ = [
    "DETECTION_SAMPLES",
    "braking_deceleration_rad_s2",
    "closest_stoppable_contact_nd",
    "fastest_stoppable_sweep_rad_s",
    "overtravel_rad",
    "stopping_time_s",
]

DETECTION_SAMPLES = 2
"""Samples from the touch to full braking: the detector fires on the first sample after it,
and the voltage acts over the next."""


def overtravel_rad(robot: RobotParams, axis: Axis, settings: ExperimentSettings) -> float:
    """How far the sweeping motor runs on past the touch before it stops (rad).

    Parameters
    ----------
    robot : RobotParams
        The rod and the motors.
    axis : {"azimuth", "elevation"}
        The sweeping axis.
    settings : ExperimentSettings
        The sweep speed.
    """
    decel = braking_deceleration_rad_s2(robot, axis)
    v = settings.sweep_speed_rad_s
    return v * DETECTION_SAMPLES * robot.control.sample_time_s + v * v / (2 * decel)


def braking_deceleration_rad_s2(robot: RobotParams, axis: Axis) -> float:
    """The drive's deceleration at full reverse voltage, ``K_t V_sat / (J + rho L^3 / 3)``
    (rad/s^2): the motor and the rod it carries, back-EMF aside (it only helps).

    Parameters
    ----------
    robot : RobotParams
        The rod and the motors.
    axis : {"azimuth", "elevation"}
        The axis.
    """
    motor = (robot.azimuth, robot.elevation)[axis_index(axis)]
    beam = robot.beam
    inertia = motor.inertia_output_kg_m2 + beam.linear_density_kg_m * beam.length_m**3 / 3
    return motor.torque_constant_output_nm_per_v * motor.saturation_v / inertia


def stopping_time_s(robot: RobotParams, axis: Axis, speed_rad_s: float) -> float:
    """How long the drive needs to stop from ``speed_rad_s`` once a stop is called: one
    sample for the reverse voltage to act, then braking at
    :func:`braking_deceleration_rad_s2` (s).

    Parameters
    ----------
    robot : RobotParams
        The rod and the motors.
    axis : {"azimuth", "elevation"}
        The axis.
    speed_rad_s : float
        The motor's speed when the stop is called (rad/s).
    """
    ts = robot.control.sample_time_s
    return ts + abs(speed_rad_s) / braking_deceleration_rad_s2(robot, axis)


def fastest_stoppable_sweep_rad_s(
    robot: RobotParams, axis: Axis, settings: ExperimentSettings, contact_nd: float
) -> float:
    """The fastest sweep whose impact at ``contact_nd`` stays within ``force_limit_n``: the
    overtravel ``v t_d + v^2 / (2 a)`` equal to ``F_lim l_c^2 / (3 EI)`` (rad/s), the inverse
    of :func:`closest_stoppable_contact_nd`.

    Parameters
    ----------
    robot : RobotParams
        The rod and the motors.
    axis : {"azimuth", "elevation"}
        The sweeping axis.
    settings : ExperimentSettings
        The force limit.
    contact_nd : float
        The contact point ``lambda_c``.
    """
    beam = robot.beam
    lc_m = contact_nd * beam.length_m
    d_max = settings.force_limit_n * lc_m**2 / (3 * beam.flexural_rigidity_nm2)
    a = braking_deceleration_rad_s2(robot, axis)
    t_d = DETECTION_SAMPLES * robot.control.sample_time_s
    return a * (math.sqrt(t_d * t_d + 2 * d_max / a) - t_d)


def closest_stoppable_contact_nd(
    robot: RobotParams, axis: Axis, settings: ExperimentSettings
) -> float:
    """The contact point ``lambda_c`` nearest the clamp at which the sweep's impact stays
    within ``force_limit_n`` (module docstring); closer contacts exceed it whatever the
    reaction.

    Parameters
    ----------
    robot : RobotParams
        The rod and the motors.
    axis : {"azimuth", "elevation"}
        The sweeping axis.
    settings : ExperimentSettings
        The sweep speed and the force limit.
    """
    beam = robot.beam
    d = overtravel_rad(robot, axis, settings)
    lc_m = math.sqrt(3 * beam.flexural_rigidity_nm2 * d / settings.force_limit_n)
    return lc_m / beam.length_m
