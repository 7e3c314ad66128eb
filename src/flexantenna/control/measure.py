"""One sample as the supervisor's stages use it: tared, and without the rod's weight."""

from __future__ import annotations

import math
from typing import NamedTuple

from ..backend import Sample, coupling_torques_nm, shear_forces_n
from ..params.robot import RobotParams
from .impact import gravity_torque_nm

__all__ = ["Measure", "measure", "rod_weight_load"]


class Measure(NamedTuple):
    """One sample as the stages use it.

    Attributes
    ----------
    t : float
        Time (s).
    angles : tuple of float, shape (2,)
        Azimuth and elevation from the encoders (rad).
    ft : tuple of float, shape (6,)
        The tared F/T reading (N, N m).
    torque : float
        The axis's coupling torque, tared (N m).
    torque_c, force_c : float
        The axis's torque and shear force without the rod's weight (eq. 85-86; N m, N).
    raw_ft : tuple of float, shape (6,)
        The reading as the sensor gave it, before the tare (N, N m).
    """

    t: float
    angles: tuple[float, float]
    ft: tuple[float, ...]
    torque: float
    torque_c: float
    force_c: float
    raw_ft: tuple[float, ...]


def measure(
    s: Sample,
    angles: tuple[float, float],
    offset: tuple[float, ...],
    k_axis: int,
    robot: RobotParams,
) -> Measure:
    """Tare ``s`` and take the rod's weight out of the axis's torque and force.

    Parameters
    ----------
    s : Sample
        The backend's sample.
    angles : tuple of float, shape (2,)
        Its encoder counts as angles (rad).
    offset : tuple of float, shape (6,)
        The tare (N, N m).
    k_axis : int
        0 azimuth, 1 elevation.
    robot : RobotParams
        The rod's mass and length, gravity.
    """
    elevation = angles[1]
    ft = tuple(v - o for v, o in zip(s.ft, offset, strict=True))
    torque = coupling_torques_nm(ft)[k_axis]
    force = shear_forces_n(ft)[k_axis]
    if k_axis == 1:  # eq. (85)-(86): remove the rod's weight
        torque_c = torque - gravity_torque_nm(robot, elevation)
        weight = (robot.beam.mass_kg + robot.beam.tip_mass_kg) * robot.gravity_m_s2
        force_c = force - weight * math.cos(elevation)
    else:
        torque_c, force_c = torque, force
    return Measure(s.time_s, angles, ft, torque, torque_c, force_c, s.ft)


def rod_weight_load(robot: RobotParams, elevation_rad: float) -> tuple[float, ...]:
    """The F/T load of the rod at rest, its weight, in the sensor frame (N, N m).

    Parameters
    ----------
    robot : RobotParams
        The rod's mass and length, gravity.
    elevation_rad : float
        The elevation angle (rad).
    """
    m, g = robot.beam.mass_kg + robot.beam.tip_mass_kg, robot.gravity_m_s2
    tg = gravity_torque_nm(robot, elevation_rad)
    return (m * g * math.cos(elevation_rad), 0.0, m * g * math.sin(elevation_rad), 0.0, tg, 0.0)
