"""The settings of each stage: the procedure's settings split the way the stages are.

:class:`~.settings.ExperimentSettings` is the flat, validated form a file or the command
line gives (one value per name, the paper's experiment); each stage of a
:class:`~.procedure.Procedure` takes only its own group, made by
:meth:`~.settings.ExperimentSettings.sweep` and its siblings.  A procedure that sweeps twice
at two speeds takes two :class:`SweepSettings`: ``dataclasses.replace(settings.sweep,
sweep_speed_rad_s=0.5)``.  A group checks its own values as the flat form does.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

from .ranges import SETTING_RANGES, SettingsError, check_range

__all__ = [
    "ForceSettings",
    "HoldSettings",
    "ProbeSettings",
    "RetractSettings",
    "SafetySettings",
    "SweepSettings",
]


def check_return_average(owner: str, value: object) -> None:
    """Refuse a ``probe_return_average_s`` that is not 0 (not again) or in ``(0, 10]`` s."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SettingsError(f"{owner}: probe_return_average_s={value!r} must be a number (s)")
    if not 0.0 <= value <= 10.0:
        raise SettingsError(
            f"{owner}: probe_return_average_s={value!r} must be 0 (not again) or lie in (0, 10] s"
        )


def check_probe_speed(owner: str, value: object, limit_rad_s: float) -> None:
    """Refuse a ``probe_speed_rad_s`` that is not 0 (the sweep's) or below the speed limit."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SettingsError(f"{owner}: probe_speed_rad_s={value!r} must be a number (rad/s)")
    if not (value == 0.0 or 0.0 < value < limit_rad_s):
        raise SettingsError(
            f"{owner}: probe_speed_rad_s={value!r} must be 0 (the sweep's) or lie in "
            f"(0, speed_limit_rad_s={limit_rad_s!r})"
        )


def _check(group: object) -> None:
    owner = type(group).__name__
    for f in dataclasses.fields(group):  # type: ignore[arg-type]
        value = getattr(group, f.name)
        if f.name == "direction":
            if isinstance(value, bool) or value not in (1, -1):
                raise SettingsError(f"{owner}: direction={value!r} must be +1 or -1")
        elif f.name in SETTING_RANGES:
            lo, hi, kind = SETTING_RANGES[f.name]
            check_range(owner, f.name, value, lo, hi, kind=kind)


@dataclass(frozen=True)
class SweepSettings:
    """Stage 1, the programmed motion towards the object.

    Parameters
    ----------
    direction : {+1, -1}
        Towards the object.
    sweep_speed_rad_s : float
        Cruise speed (rad/s).
    sweep_ramp_s : float
        Smooth start (s).
    sweep_timeout_s : float
        The sweep gives up (``no_contact``) after this (s).
    """

    direction: int
    sweep_speed_rad_s: float
    sweep_ramp_s: float
    sweep_timeout_s: float

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class HoldSettings:
    """Stage 2, the push beyond the detected angle, the hold window and the estimate.

    Parameters
    ----------
    direction : {+1, -1}
        Towards the object.
    push_rad, push_time_s : float
        How far beyond the detected angle (rad), and how long the push takes (s).
    force_limit_n : float
        The push stops growing at ``PUSH_FORCE_FRACTION`` of it (N).
    release_torque_nm : float
        Below this static torque the hold finds no contact (``false_impact``; N m).
    estimator : {"exact", "paper"}
        The ``w1 -> lc`` table (``ExperimentSettings``).
    interpolate_fft : bool
        Interpolate the FFT peak.
    consistency_fraction : float or None
        The frequency estimate is trusted within this fraction of ``L`` of the static one.
    """

    direction: int
    push_rad: float
    push_time_s: float
    force_limit_n: float
    release_torque_nm: float
    estimator: Literal["exact", "paper"]
    interpolate_fft: bool
    consistency_fraction: float | None

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class ProbeSettings:
    """The static probe after the hold: a second, larger load on the same contact, then
    back to the hold's, for the lever arm and the rotational compliance
    (:mod:`.channels`).

    Parameters
    ----------
    direction : {+1, -1}
        Towards the object.
    probe_force_n : float
        The second load's shear force (N), > 0 and below ``force_limit_n``.
    probe_move_s, probe_settle_s, probe_average_s : float
        The shortest move to the second load (s; a longer turn takes longer, see
        ``sweep_speed_rad_s``), how long the ring is let decay there, and how long the load
        is measured (s).
    sweep_speed_rad_s : float
        The press's top speed (rad/s): no faster than the sweep.
    force_limit_n : float
        The safety limit the press stays below (N).
    estimator : {"exact", "paper"}
        The ``w1 -> lc`` table the fusion uses (``ExperimentSettings``).
    probe_softest_object_n_per_m : float
        The softest object the probe may meet (N/m; ``inf``: rigid only).
    probe_return_average_s : float
        How long the hold's load is measured again once back at it (s; 0: not again).
    probe_ramp : bool
        The channels as slopes along the press's turn (:mod:`~.ramp`), not two loads.
    probe_speed_rad_s : float
        The press's top speed (rad/s; 0: the sweep's).
    """

    direction: int
    probe_force_n: float
    probe_move_s: float
    probe_settle_s: float
    probe_average_s: float
    sweep_speed_rad_s: float
    force_limit_n: float
    estimator: Literal["exact", "paper"]
    probe_softest_object_n_per_m: float = math.inf
    probe_return_average_s: float = 0.0
    probe_ramp: bool = False
    probe_speed_rad_s: float = 0.0

    def __post_init__(self) -> None:
        _check(self)
        check_return_average("ProbeSettings", self.probe_return_average_s)
        check_probe_speed("ProbeSettings", self.probe_speed_rad_s, math.inf)
        if not 0.0 < self.probe_force_n < self.force_limit_n:
            raise SettingsError(
                f"ProbeSettings: probe_force_n={self.probe_force_n!r} must lie in "
                f"(0, force_limit_n={self.force_limit_n!r})"
            )

    @property
    def top_speed_rad_s(self) -> float:
        """The press's top speed (rad/s): its own, or the sweep's."""
        return self.probe_speed_rad_s or self.sweep_speed_rad_s


@dataclass(frozen=True)
class ForceSettings:
    """Stage 3, the force law and its checks (see ``ExperimentSettings`` for each).

    Parameters
    ----------
    direction : {+1, -1}
        Towards the object.
    force_n, force_s : float
        The target (N) and how long stage 3 lasts (s).
    contact_lost_fraction : float
        Contact is lost below this fraction of the torque target ...
    contact_lost_samples : int
        ... for this many samples.
    force_check_n : float
        The measured force's allowance at the end (N).
    consistency_fraction : float or None
        The lever arm may drift this fraction of ``L`` from the estimate.
    controller : {"paper", "fast"}
        The force law.
    shaper : {"none", "zv", "zvd"}
        The fast controller's shaper.
    active_damping : bool
        The fast controller's damper.
    force_profile : {"step", "ramp", "sine"}
        The force reference.
    profile_time_s, profile_amplitude_n, profile_frequency_hz : float
        The profile's parameters (s, N, Hz).
    speed_limit_rad_s : float
        The fast controller cruises below it (rad/s).
    """

    direction: int
    force_n: float
    force_s: float
    contact_lost_fraction: float
    contact_lost_samples: int
    force_check_n: float
    consistency_fraction: float | None
    controller: Literal["fast", "paper"]
    shaper: Literal["none", "zv", "zvd"]
    active_damping: bool
    force_profile: Literal["step", "ramp", "sine"]
    profile_time_s: float
    profile_amplitude_n: float
    profile_frequency_hz: float
    speed_limit_rad_s: float

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class RetractSettings:
    """The retract, as a stop or as a step of a procedure.

    Parameters
    ----------
    direction : {+1, -1}
        Towards the object (the retract goes the other way).
    retract_rad, retract_s : float
        How far behind the first contact (rad), and how fast (s).
    sweep_speed_rad_s : float
        The motion it brakes from is clipped to ``BRAKE_RATE_FACTOR`` times this (rad/s).
    release_torque_nm : float
        Out of contact below this torque (N m).
    force_limit_n, torque_limit_nm : float
        A force-limit reflex lasts until the load is below ``REFLEX_RELEASE`` of these.
    """

    direction: int
    retract_rad: float
    retract_s: float
    sweep_speed_rad_s: float
    release_torque_nm: float
    force_limit_n: float
    torque_limit_nm: float

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class SafetySettings:
    """The limits every guarded stage runs inside (``docs/safety.md``).

    Parameters
    ----------
    torque_limit_nm, force_limit_n : float
        The measured torque (N m) and transverse force (N).
    limit_samples : int
        Samples in a row over a limit before it trips.
    angle_limit_rad : float
        Travel of the sweeping axis from its start (rad).
    speed_limit_rad_s : float
        Either motor's speed (rad/s).
    max_stale_samples, max_late_ticks, max_stuck_samples : int
        The sensor's and the loop's health.
    drift_limit_nm : float
        The free sweep's largest residual (N m).
    """

    torque_limit_nm: float
    force_limit_n: float
    limit_samples: int
    angle_limit_rad: float
    speed_limit_rad_s: float
    max_stale_samples: int
    max_late_ticks: int
    max_stuck_samples: int
    drift_limit_nm: float

    def __post_init__(self) -> None:
        _check(self)
