"""The range of every numeric experiment setting, and the error a value out of it raises."""

from __future__ import annotations

import math
from typing import Literal

from ..errors import UserError

__all__ = ["SETTING_RANGES", "RangeKind", "SettingsError", "check_range"]


class SettingsError(UserError):
    """An experiment setting is out of its range; the message names it and the range."""


RangeKind = Literal["float", "int"]

SETTING_RANGES: dict[str, tuple[float, float, RangeKind]] = {
    "force_n": (0.0, 10.0, "float"),
    "sweep_speed_rad_s": (0.0, 10.0, "float"),
    "sweep_ramp_s": (0.0, 10.0, "float"),
    "push_rad": (0.0, 0.2, "float"),
    "push_time_s": (0.0, 10.0, "float"),
    "tare_s": (0.0, 60.0, "float"),
    "force_s": (0.0, 600.0, "float"),
    "profile_time_s": (0.0, 600.0, "float"),
    "profile_amplitude_n": (0.0, 10.0, "float"),
    "profile_frequency_hz": (0.0, 2.0, "float"),
    "sweep_timeout_s": (0.0, 600.0, "float"),
    "torque_limit_nm": (0.0, 10.0, "float"),
    "force_limit_n": (0.0, 100.0, "float"),
    "limit_samples": (1, 100, "int"),
    "angle_limit_rad": (0.0, math.pi, "float"),
    "contact_lost_fraction": (0.0, 1.0, "float"),
    "contact_lost_samples": (1, 10_000, "int"),
    "retract_rad": (0.0, math.pi / 2, "float"),
    "retract_s": (0.0, 10.0, "float"),
    "release_torque_nm": (0.0, 10.0, "float"),
    "speed_limit_rad_s": (0.0, 100.0, "float"),
    "max_stale_samples": (1, 100, "int"),
    "max_stuck_samples": (2, 100_000, "int"),
    "max_late_ticks": (1, 1000, "int"),
    "drift_limit_nm": (0.0, 10.0, "float"),
    "false_alarm_rate_per_s": (0.0, 1.0, "float"),
    "probe_move_s": (0.0, 10.0, "float"),
    "probe_settle_s": (0.0, 10.0, "float"),
    "probe_average_s": (0.0, 10.0, "float"),
    "drift_budget_pct": (0.0, 100.0, "float"),
}
"""The range of every numeric setting: a float must lie in ``(lo, hi]``, an integer in
``[lo, hi]``.  Beyond them a run is unsafe (a negative retract goes into the object, a
force target of zero pushes on nothing) or meaningless (a sweep faster than the motors)."""


def check_range(
    owner: str, name: str, value: object, lo: float, hi: float, *, kind: RangeKind = "float"
) -> None:
    """Refuse ``value`` unless it is a number in ``(lo, hi]`` (an integer in ``[lo, hi]``).

    Parameters
    ----------
    owner : str
        The class or section (for the message).
    name : str
        The setting (for the message).
    value : object
        The value.
    lo, hi : float
        The range.
    kind : {"float", "int"}
        An integer setting refuses fractions.
    """
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise SettingsError(f"{owner}: {name}={value!r} must be an integer in [{lo}, {hi}]")
        return
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SettingsError(f"{owner}: {name}={value!r} must be a number in ({lo:g}, {hi:g}]")
    if not (math.isfinite(value) and lo < value <= hi):
        raise SettingsError(f"{owner}: {name}={value!r} must lie in ({lo:g}, {hi:g}]")
