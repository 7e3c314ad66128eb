"""Objects the antenna touches: cylinders, placed by position.

A cylinder blocks one plane: a vertical cylinder the azimuth sweep, a horizontal one the
elevation sweep.  Its axis crosses the plane at ``center_m = (X, Y)``: ``X`` along the
rod's zero direction, ``Y`` along positive angles.  The undeformed rod at angle ``theta``
touches it where the distance from the axis to the rod line equals ``R + r_rod``; the
contact point along the rod is then ``s_c = sqrt(|center|^2 - (R + r_rod)^2)`` and the
touching angle ``theta_e = atan2(Y, X) - side * asin((R + r_rod) / |center|)``.  Both are
results of where the object stands; :func:`place_cylinder` solves the inverse problem for
scenarios ("touch at lc with the rod at theta_e").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..backend import Axis
from ..errors import UserError
from ..params import SystemParams

__all__ = ["Axis", "Cylinder", "place_cylinder"]


@dataclass(frozen=True)
class Cylinder:
    """A cylinder in one plane of motion.

    Attributes
    ----------
    axis : {"azimuth", "elevation"}
        The plane whose sweep it blocks.
    center_m : tuple of float
        ``(X, Y)`` of its axis in that plane (m), from the rod's base.
    radius_m : float
        Radius (m).
    side : {+1, -1}
        +1: reached by increasing angle; -1: by decreasing angle.
    stiffness_n_m : float or None
        Contact stiffness (N/m); None for the twin's rigid default.
    damping_n_s_m : float or None
        Contact damping (N s/m); None for critical damping of the rod's local mass.
    friction_coefficient : float or None
        Coulomb friction along the rod; None for the twin's default.
    """

    axis: Axis
    center_m: tuple[float, float]
    radius_m: float
    side: int = 1
    stiffness_n_m: float | None = None
    damping_n_s_m: float | None = None
    friction_coefficient: float | None = None

    def __post_init__(self) -> None:
        if self.axis not in ("azimuth", "elevation"):
            raise UserError(f"Cylinder: axis={self.axis!r} must be 'azimuth' or 'elevation'")
        if not (self.radius_m > 0 and math.isfinite(self.radius_m)):
            raise UserError(f"Cylinder: radius_m={self.radius_m!r} must be > 0")
        if self.side not in (1, -1):
            raise UserError(f"Cylinder: side={self.side!r} must be +1 or -1")
        for name in ("stiffness_n_m", "damping_n_s_m", "friction_coefficient"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise UserError(f"Cylinder: {name}={v!r} must be >= 0")

    def reach_m(self, rod_radius_m: float) -> float:
        """``R + r_rod``: axis-to-rod-axis distance at touch (m)."""
        return self.radius_m + rod_radius_m

    def contact_point_m(self, rod_radius_m: float) -> float:
        """Where along the rod the undeformed rod touches (m)."""
        d = math.hypot(*self.center_m)
        reach = self.reach_m(rod_radius_m)
        if d <= reach:
            raise UserError(f"Cylinder at {self.center_m} overlaps the rod's base")
        return math.sqrt(d * d - reach * reach)

    def touch_angle_rad(self, rod_radius_m: float) -> float:
        """Angle of the undeformed rod when it touches (rad): the surface angle ``theta_e``."""
        d = math.hypot(*self.center_m)
        return math.atan2(self.center_m[1], self.center_m[0]) - self.side * math.asin(
            self.reach_m(rod_radius_m) / d
        )


def place_cylinder(
    params: SystemParams,
    axis: Axis,
    contact_nd: float,
    *,
    theta_e_rad: float = 0.0,
    radius_m: float = 0.01,
    side: int = 1,
    stiffness_n_m: float | None = None,
    damping_n_s_m: float | None = None,
    friction_coefficient: float | None = None,
) -> Cylinder:
    """A cylinder that the undeformed rod touches at ``lc`` when at angle ``theta_e``.

    Parameters
    ----------
    params : SystemParams
        The antenna (rod length and diameter).
    axis : {"azimuth", "elevation"}
        The plane.
    contact_nd : float
        Requested contact point ``lc`` in (0, 1].
    theta_e_rad : float
        Rod angle at touch (rad).
    radius_m : float
        Cylinder radius (m).
    side : {+1, -1}
        Reached by increasing (+1) or decreasing (-1) angle.
    stiffness_n_m, damping_n_s_m, friction_coefficient : float or None
        Contact law (None: the twin's defaults).
    """
    if not 0 < contact_nd <= 1:
        raise UserError(f"{contact_nd=} must lie in (0, 1]")
    s_c = contact_nd * params.beam.length_m
    reach = radius_m + params.beam.diameter_m / 2
    c, s = math.cos(theta_e_rad), math.sin(theta_e_rad)
    center = (s_c * c - side * reach * s, s_c * s + side * reach * c)
    return Cylinder(
        axis, center, radius_m, side, stiffness_n_m, damping_n_s_m, friction_coefficient
    )
