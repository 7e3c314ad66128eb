"""The supervisor's safety checks, one unit: sensor validity, force and torque limits, travel.

Each sample of stages 1-3 goes through :meth:`SafetyMonitor.check`, which returns the name
of the limit that tripped (the run's final state) or None.  The reaction (a retract away
from the object) is the supervisor's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from .settings import ExperimentSettings, FinalState

__all__ = ["RANGE_MARGIN", "SafetyMonitor"]

RANGE_MARGIN = 1e-9
"""A reading within this fraction of the sensor's range counts as saturated (the sensor
clips at its range, so a reading exactly at it says nothing of the true load)."""


class SafetyMonitor:
    """The limits of one run.

    Parameters
    ----------
    settings : ExperimentSettings
        The limits (``torque_limit_nm``, ``force_limit_n``, ``limit_samples``,
        ``angle_limit_rad``).
    sensor_range : sequence of float, shape (6,)
        Saturation of the six F/T channels (N, N m).
    """

    def __init__(self, settings: ExperimentSettings, sensor_range: Sequence[float]) -> None:
        self.settings = settings
        self._ranges = tuple(r * (1 - RANGE_MARGIN) for r in sensor_range)
        self._over = 0

    def check(
        self, ft_raw: Sequence[float], torque_nm: float, force_n: float, travel_rad: float
    ) -> FinalState | None:
        """Check one sample; return the limit that tripped, or None.

        Parameters
        ----------
        ft_raw : sequence of float, shape (6,)
            The F/T reading as the sensor gave it (N, N m), before taring.
        torque_nm, force_n : float
            The axis's gravity-corrected coupling torque (N m) and shear force (N).
        travel_rad : float
            How far the sweeping axis is from where it started (rad).
        """
        st = self.settings
        valid = all(math.isfinite(v) for v in ft_raw)
        saturated = any(abs(v) >= r for v, r in zip(ft_raw, self._ranges, strict=True))
        if not valid or saturated:
            return "invalid_sensor"
        if abs(torque_nm) > st.torque_limit_nm or abs(force_n) > st.force_limit_n:
            self._over += 1
            if self._over >= st.limit_samples:
                return "force_limit"
        else:
            self._over = 0
        if abs(travel_rad) > st.angle_limit_rad:
            return "motor_limit"
        return None
