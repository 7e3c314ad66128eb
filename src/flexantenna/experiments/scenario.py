"""One experiment's world: :class:`Scenario`, where the object stands, which axis meets
it, the touch angle and the seed of the sensor's noise.  What the controller does there is
:class:`~flexantenna.control.settings.ExperimentSettings`; what came of it,
:mod:`.results`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..control.settings import Axis
from ..errors import UserError

if TYPE_CHECKING:
    pass

__all__ = [
    "CONTACT_RANGE_ND",
    "KICK_MAX_N_S",
    "TOUCH_ANGLE_RANGE_RAD",
    "Scenario",
    "ScenarioError",
]

FloatArray = NDArray[np.float64]

CONTACT_RANGE_ND = (0.05, 1.0)
"""Where an object may stand, as a contact point (fraction of L)."""
TOUCH_ANGLE_RANGE_RAD = (0.0, math.pi / 2)
"""Where the object may stand, as the rod's angle when it touches (rad, both ends open):
ahead of where the sweep starts, within a quarter turn."""


KICK_MAX_N_S = 0.1
"""The largest impulse a scenario may give the rod (N s): 180 times the prototype rod's own
momentum at a 1 rad/s sweep (5.6e-4 N s); far beyond it the twin's state overflows."""


class ScenarioError(UserError):
    """A scenario value is out of its range."""


@dataclass(frozen=True)
class Scenario:
    """The world of one experiment on the twin.

    Parameters
    ----------
    axis : {"azimuth", "elevation"}
        The plane the object stands in (and so the axis that sweeps to it).
    contact_nd : float
        Where the object stands, as the contact point it makes with the undeformed rod.
    theta_e_rad : float
        Rod angle at which it touches (rad), relative to the start.
    seed : int
        Seed of the twin's sensor noise.
    kick_n_s : float
        A disturbance test: a transverse impulse on the rod during stage 3 (N s, pushing
        the rod further onto the object); 0: none.
    kick_position_nd : float
        Where it strikes (fraction of L).
    kick_after_s : float
        When, after stage 3 began (s).
    """

    axis: Axis = "azimuth"
    contact_nd: float = 0.9
    theta_e_rad: float = 0.08
    seed: int = 0
    kick_n_s: float = 0.0
    kick_position_nd: float = 1.0
    kick_after_s: float = 0.6

    def __post_init__(self) -> None:
        if self.axis not in ("azimuth", "elevation"):
            raise ScenarioError(f"Scenario: axis={self.axis!r} must be 'azimuth' or 'elevation'")
        lo, hi = CONTACT_RANGE_ND
        if not lo <= self.contact_nd <= hi:
            raise ScenarioError(
                f"Scenario: contact_nd={self.contact_nd!r} must lie in [{lo:g}, {hi:g}]"
            )
        lo, hi = TOUCH_ANGLE_RANGE_RAD
        if not lo < self.theta_e_rad < hi:
            raise ScenarioError(
                f"Scenario: theta_e_rad={self.theta_e_rad!r} (the touch angle) must lie in "
                f"({lo:g}, {hi:.4g}) rad: the object ahead of the rod's start, within a "
                "quarter turn"
            )
        if not abs(self.kick_n_s) <= KICK_MAX_N_S:
            raise ScenarioError(
                f"Scenario: kick_n_s={self.kick_n_s!r} must lie within +-{KICK_MAX_N_S:g} N s "
                "(the prototype rod's own momentum at a 1 rad/s sweep is 5.6e-4 N s)"
            )
        if not (
            math.isfinite(self.kick_n_s)
            and 0 < self.kick_position_nd <= 1
            and 0 <= self.kick_after_s < math.inf
        ):
            raise ScenarioError(
                f"Scenario: kick_n_s={self.kick_n_s!r} must be finite, kick_position_nd="
                f"{self.kick_position_nd!r} in (0, 1] and kick_after_s={self.kick_after_s!r} >= 0"
            )
