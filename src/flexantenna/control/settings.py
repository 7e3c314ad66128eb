"""What an experiment does (the paper's procedure, Sec. 7), and the names of its states.

The scenario (:class:`~flexantenna.experiments.scenario.Scenario`) is the world: where the
object stands and which axis meets it.  The settings are the procedure: the force target,
the speeds, the windows and the safety limits.  No value is in both.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal, TypeVar, get_args

from ..backend import AXES, Axis
from ..units import DEG
from .ranges import SETTING_RANGES, SettingsError, check_range
from .stage_settings import (
    ForceSettings,
    HoldSettings,
    ProbeSettings,
    RetractSettings,
    SafetySettings,
    SweepSettings,
    check_probe_speed,
    check_return_average,
)

__all__ = [
    "AXES",
    "ESTIMATE_SOURCES",
    "FINAL_STATES",
    "SETTING_RANGES",
    "STAGES",
    "Axis",
    "EstimateSource",
    "ExperimentSettings",
    "FinalState",
    "SettingsError",
    "StageName",
    "axis_index",
    "check_range",
]


StageName = Literal["tare", "sweep", "hold", "force", "retract", "done", "probe"]
STAGES: tuple[StageName, ...] = get_args(StageName)
"""The kinds of stage (:mod:`.stages`); a run's ``stage`` column holds the index into this
tuple (``done``: the procedure has ended; new kinds are added at the end, so that the
codes of a stored run keep their meaning)."""

FinalState = Literal[
    "running",
    "completed",
    "timeout",
    "no_contact",
    "force_limit",
    "motor_limit",
    "speed_limit",
    "invalid_sensor",
    "sensor_saturated",
    "sensor_stale",
    "unexpected_load",
    "late_loop",
    "false_impact",
    "contact_lost",
    "estimation_failed",
    "estimate_inconsistent",
    "target_not_reached",
    "retract_failed",
    "link_lost",
    "sensor_drift",
    "sensor_stuck",
]
"""How a run ended: ``completed``, or the reason it was stopped (``running`` while it runs)."""
FINAL_STATES: tuple[FinalState, ...] = get_args(FinalState)

EstimateSource = Literal[
    "none",
    "frequency",
    "static (no frequency candidate)",
    "static (frequency inconsistent)",
    "fused",
    "lever arm (compliant object)",
]
"""Which estimate of the contact point stage 3 used (``none``: stage 2 never ended)."""
ESTIMATE_SOURCES: tuple[EstimateSource, ...] = get_args(EstimateSource)


def axis_index(axis: str) -> int:
    """0 for ``"azimuth"``, 1 for ``"elevation"``.

    Parameters
    ----------
    axis : str
        The axis name.
    """
    if axis not in AXES:
        raise SettingsError(f"axis={axis!r} must be 'azimuth' or 'elevation'")
    return AXES.index(axis)


@dataclass(frozen=True)
class ExperimentSettings:
    """What the experiment does (the paper's procedure, Sec. 7).

    Parameters
    ----------
    direction : {+1, -1}
        Sweep direction (towards the object).
    force_n : float
        Force target ``|F*|`` (N), > 0 pushes on the object (the scenario says where the
        object is; the settings, how hard to push on it).
    sweep_speed_rad_s : float
        Sweep speed (rad/s).
    sweep_ramp_s : float
        Smooth start of the sweep (s).
    push_rad : float
        Post-impact push beyond the detected angle (rad).
    push_time_s : float
        Duration of the push ramp (s).
    tare_s : float
        Time at rest to zero the sensor before moving (s).
    force_s : float
        Duration of stage 3 (s).
    sweep_timeout_s : float
        Stage 1 gives up (no contact) after this (s).
    torque_limit_nm, force_limit_n : float
        Safety limits on the measured bending torque and transverse force.
    limit_samples : int
        A limit trips when exceeded for this many consecutive samples (an impact spike,
        shorter than a couple of samples, does not trip it; a sustained overload does).
    angle_limit_rad : float
        Largest travel of the sweeping axis from its start (rad).
    contact_lost_fraction : float
        In stage 3, contact counts as lost when the torque stays below this fraction of
        ``Gamma*`` for ``contact_lost_samples`` samples.
    contact_lost_samples : int
        See above.
    retract_rad, retract_s : float
        The retract: how far back, and how fast.
    speed_limit_rad_s : float
        Largest speed of either motor (rad/s); beyond it (a runaway, or an encoder jump)
        the drives are switched off at once.
    max_stale_samples : int
        Samples in a row that may repeat the last one (a DAQ dropout, a frozen reading)
        before the sensor counts as stale.
    max_late_ticks : int
        The loop may be late (a sample more than 1.5 sample times after the last) for this
        many ticks in a row, or lose this many samples in one stall, before it stops
        (``late_loop``); meanwhile the drives hold the last command.  A general-purpose OS
        stalls for a millisecond or two now and then (``docs/hardware.md``).
    max_stuck_samples : int
        New samples in a row in which a channel the pushing axis reads (its shear or its
        torque) may repeat its value exactly before it counts as stuck (``sensor_stuck``):
        clipped below the range the DAQ believes, or dead.  The prototype's noise is three
        to four quantisation steps, so 50 repeats do not happen by chance.
    drift_limit_nm : float
        In the free sweep, the detector's residual (measured minus predicted torque) may
        not exceed this: beyond it the rod is loaded when the model says it is free (a
        contact too gentle for the detector, or the sensor's bias drifted since the tare).
    release_torque_nm : float
        A retract ends only when the measured torque is below this (out of contact), with
        the motor at rest; 10 x the torque noise of the prototype's sensor.
    force_check_n : float
        Stage 3 completes only if the measured force (the shear, not the torque over the
        estimated lever arm) is within the 5 % band of ``force_n`` widened by three
        standard errors of its mean and by this (N): how far the shear channel's bias may
        drift after the tare (the twin's: 1 mN per root second).  A lever arm estimated
        wrong, which the torque loop cannot see, then stops the run
        (``target_not_reached``) instead of completing at the wrong force.  Not in the
        paper; ``inf`` gives the paper's procedure.
    interpolate_fft : bool
        Interpolate the FFT peak in the estimator.
    estimator : {"exact", "paper"}
        Invert the measured pinned frequency through the exact beam's ``w1(lc)``, or
        through the controller's lumped model as the paper does (its Fig. 4: 0.7-3 mm of
        model error at lc 0.45-0.95 on the nominal rod; docs/reproduction.md).
    detector : {"cusum", "paper"}
        The impact test on the free-model residual: a two-sided CUSUM with a one-sample
        jump test (:class:`~.impact.CusumTest`, the default), its thresholds set from
        ``false_alarm_rate_per_s`` and the torque noise measured during the tare, with the
        free model's error (calibrated on free sweeps of the robot,
        ``control.impact_model_error_nm``) added; or the paper's ``|d|r|/dt| >
        threshold``, the threshold calibrated on free sweeps.  The CUSUM test comes nearer
        the earliest an impact can be seen, follows a change of the sensor's noise, and
        has fewer false impacts on rods unlike the model (docs/estimation.md).
    controller : {"paper", "fast"}
        Stage 3's force law: the paper's PI with its double pole at ``p_F``, designed on the
        first-mode truncation and started as a step; or the fast controller
        (:class:`~.force.FastForce`, ``docs/force-control.md``): the move from the hold
        force to the target as one shaped, drive-limited transition fed forward through
        the full model's DC gain, the motor made to follow it by feeding its acceleration
        forward, and an integral loop on what the model did not predict.
    shaper : {"zv", "zvd", "none"}
        The fast controller's input shaper at the measured pinned frequency: zero
        vibration (two impulses half a period apart), ZVD (three, a period; robust to a
        frequency error about twice as large), or none.
    active_damping : bool
        The fast controller also damps the pinned mode: a filtered derivative of the
        torque's deviation from the plan, added to the motor voltage, tuned on the model
        within the drive's noise budget (:mod:`flexantenna.design.damping`).
    force_profile : {"step", "ramp", "sine"}
        Stage 3's force reference (:class:`~.profile.ForceProfile`): a step to ``force_n``
        (the paper's); a ramp from the hold force to it over ``profile_time_s`` (its ends
        smoothed); or the step, then from ``profile_time_s`` on a sine of
        ``profile_amplitude_n`` (below ``force_n / 2``) at ``profile_frequency_hz`` (up
        to 2 Hz) about it.  The run reports how well the force tracked it.
    profile_time_s, profile_amplitude_n, profile_frequency_hz : float
        The profile's parameters (s, N, Hz).
    false_alarm_rate_per_s : float
        The CUSUM detector's design rate of false impacts in free motion (1/s).
    consistency_fraction : float or None
        The frequency estimate is trusted only within this fraction of ``L`` of the static
        one (:func:`~.estimator.is_consistent`); beyond it, the static estimate is used.
        A rod that bounced off the object after the impact rings, early in the window, at
        another frequency than the pinned one, and the table then returns a point far from
        the lever arm.  0.2 lies well above the static estimate's own error over the
        paper's grid (docs/reproduction.md).  Not in the paper; None (or ``inf``, in a TOML
        file) gives the paper's procedure.
    probe_force_n, probe_move_s, probe_settle_s, probe_average_s : float
        The static probe after the hold (:class:`~.stage_settings.ProbeSettings`): the
        press's shear force (N; 0: no probe), its shortest move, settling and measurement
        (s).
    probe_return_average_s : float
        How long the hold's load is measured again once the probe is back at it (s; 0:
        not again).  The hold's two measurements, interpolated to the press's instant,
        cancel a drift of the sensor's bias that is linear in time, and average its noise
        down: the lever arm, which carries the contact point on a compliant object, gains
        most.  It delays the estimate by the time taken.
    probe_softest_object_n_per_m : float
        The softest object the probe may meet (N/m; ``inf``: rigid objects only).  An
        object whose compliance the probe cannot resolve reads as rigid, and the
        compliance then places the contact up to ``3 EI / (k lc^2)`` beyond it; the fusion
        allows for that much (and no more than the press's own bound on the object's
        compliance), at the cost of the compliance's precision on a rigid object.
    probe_ramp : bool
        Measure the lever arm and the compliance along the press's turn, as slopes through
        its ring (:mod:`~.ramp`), rather than between two settled loads: the estimate is
        ready at the turn's end.  The turn then spans at least a few periods of the
        pinned ring, and ``probe_average_s`` and ``probe_return_average_s`` are not used.
    probe_speed_rad_s : float
        The press's top speed (rad/s; 0: the sweep's), below ``speed_limit_rad_s``.
    release_at_end : bool
        After stage 3, back off the object and tare again with the rod free
        (:mod:`~.release`): the bias drift over the run, and ``sensor_drift`` past
        ``drift_budget_pct``.  Not in the paper (False: its experiment, which ends pushing).
    drift_budget_pct : float
        The largest force error the measured drift may have caused (% of ``force_n``).
    """

    direction: int = 1
    force_n: float = 0.15
    sweep_speed_rad_s: float = 1.0
    sweep_ramp_s: float = 0.15
    push_rad: float = 1.0 * DEG
    push_time_s: float = 0.1
    tare_s: float = 0.3
    force_s: float = 1.5
    sweep_timeout_s: float = 5.0
    torque_limit_nm: float = 0.4
    force_limit_n: float = 1.5
    limit_samples: int = 5
    angle_limit_rad: float = 0.6
    contact_lost_fraction: float = 0.2
    contact_lost_samples: int = 40
    retract_rad: float = 3.0 * DEG
    retract_s: float = 0.3
    speed_limit_rad_s: float = 3.0
    max_stale_samples: int = 2
    max_late_ticks: int = 3
    max_stuck_samples: int = 50
    drift_limit_nm: float = 0.02
    release_torque_nm: float = 0.005
    force_check_n: float = 0.01
    interpolate_fft: bool = True
    estimator: Literal["exact", "paper"] = "exact"
    detector: Literal["cusum", "paper"] = "cusum"
    controller: Literal["fast", "paper"] = "paper"
    shaper: Literal["none", "zv", "zvd"] = "zv"
    active_damping: bool = True
    force_profile: Literal["step", "ramp", "sine"] = "step"
    profile_time_s: float = 0.5
    profile_amplitude_n: float = 0.02
    profile_frequency_hz: float = 1.0
    false_alarm_rate_per_s: float = 1e-4
    consistency_fraction: float | None = 0.2
    probe_force_n: float = 0.0
    probe_move_s: float = 0.05
    probe_settle_s: float = 0.05
    probe_average_s: float = 0.15
    probe_return_average_s: float = 0.0
    probe_softest_object_n_per_m: float = math.inf
    probe_ramp: bool = False
    probe_speed_rad_s: float = 0.0
    release_at_end: bool = True
    drift_budget_pct: float = 5.0

    def __post_init__(self) -> None:
        owner = "ExperimentSettings"
        if isinstance(self.direction, bool) or self.direction not in (1, -1):
            raise SettingsError(f"{owner}: direction={self.direction!r} must be +1 or -1")
        for name, (lo, hi, kind) in SETTING_RANGES.items():
            check_range(owner, name, getattr(self, name), lo, hi, kind=kind)
        if not self.force_n < self.force_limit_n:
            raise SettingsError(
                f"{owner}: force_n={self.force_n!r} must be below "
                f"force_limit_n={self.force_limit_n!r} (the target would trip the limit)"
            )
        probe = self.probe_force_n
        if isinstance(probe, bool) or not isinstance(probe, int | float):
            raise SettingsError(f"{owner}: probe_force_n={probe!r} must be a number (N)")
        if probe != 0 and not 0 < probe < self.force_limit_n:
            raise SettingsError(
                f"{owner}: probe_force_n={probe!r} must be 0 (no probe) or lie in "
                f"(0, force_limit_n={self.force_limit_n!r})"
            )
        check_return_average(owner, self.probe_return_average_s)
        check_probe_speed(owner, self.probe_speed_rad_s, self.speed_limit_rad_s)
        for flag in ("probe_ramp", "release_at_end"):
            if not isinstance(getattr(self, flag), bool):
                raise SettingsError(f"{owner}: {flag}={getattr(self, flag)!r} must be a bool")
        soft = self.probe_softest_object_n_per_m
        if isinstance(soft, bool) or not isinstance(soft, int | float) or not soft > 0:
            raise SettingsError(
                f"{owner}: probe_softest_object_n_per_m={soft!r} must be a stiffness > 0 "
                "(N/m; inf: rigid objects only)"
            )
        if not self.release_torque_nm < self.torque_limit_nm:
            raise SettingsError(
                f"{owner}: release_torque_nm={self.release_torque_nm!r} must be below "
                f"torque_limit_nm={self.torque_limit_nm!r}"
            )
        if self.estimator not in ("exact", "paper"):
            raise SettingsError(f"{owner}: estimator={self.estimator!r} must be 'exact' or 'paper'")
        if self.detector not in ("cusum", "paper"):
            raise SettingsError(f"{owner}: detector={self.detector!r} must be 'cusum' or 'paper'")
        if self.controller not in ("fast", "paper"):
            raise SettingsError(
                f"{owner}: controller={self.controller!r} must be 'fast' or 'paper'"
            )
        if not isinstance(self.active_damping, bool):
            raise SettingsError(f"{owner}: active_damping={self.active_damping!r} must be a bool")
        if self.shaper not in ("none", "zv", "zvd"):
            raise SettingsError(f"{owner}: shaper={self.shaper!r} must be 'none', 'zv' or 'zvd'")
        if self.force_profile not in ("step", "ramp", "sine"):
            raise SettingsError(
                f"{owner}: force_profile={self.force_profile!r} must be 'step', 'ramp' or 'sine'"
            )
        if self.force_profile == "sine" and not self.profile_amplitude_n < self.force_n / 2:
            raise SettingsError(
                f"{owner}: profile_amplitude_n={self.profile_amplitude_n!r} must be below "
                f"force_n / 2 = {self.force_n / 2!r} (the rod would leave the object)"
            )
        if self.force_profile != "step" and not self.profile_time_s < self.force_s:
            raise SettingsError(
                f"{owner}: profile_time_s={self.profile_time_s!r} must be below "
                f"force_s={self.force_s!r}"
            )
        if not isinstance(self.interpolate_fft, bool):
            raise SettingsError(f"{owner}: interpolate_fft={self.interpolate_fft!r} must be bool")
        check = self.force_check_n
        if isinstance(check, bool) or not isinstance(check, int | float) or not check > 0:
            raise SettingsError(
                f"{owner}: force_check_n={check!r} must be a number > 0 (N; inf: the "
                "paper's procedure)"
            )
        frac = self.consistency_fraction
        if frac is not None and (isinstance(frac, bool) or not isinstance(frac, int | float)):
            raise SettingsError(f"{owner}: consistency_fraction={frac!r} must be a number or None")
        if frac is not None and not frac > 0:
            raise SettingsError(
                f"{owner}: consistency_fraction={frac!r} must be > 0 (inf: the paper's procedure)"
            )

    def _group(self, cls: type[_G]) -> _G:
        names = (f.name for f in dataclasses.fields(cls))
        return cls(**{name: getattr(self, name) for name in names})

    @property
    def sweep(self) -> SweepSettings:
        """Stage 1's settings."""
        return self._group(SweepSettings)

    @property
    def hold(self) -> HoldSettings:
        """Stage 2's settings."""
        return self._group(HoldSettings)

    @property
    def probe(self) -> ProbeSettings | None:
        """The static probe's settings (None: no probe)."""
        return self._group(ProbeSettings) if self.probe_force_n else None

    @property
    def force(self) -> ForceSettings:
        """Stage 3's settings."""
        return self._group(ForceSettings)

    @property
    def retract(self) -> RetractSettings:
        """The retract's settings."""
        return self._group(RetractSettings)

    @property
    def safety(self) -> SafetySettings:
        """The safety limits."""
        return self._group(SafetySettings)


_G = TypeVar(
    "_G", SweepSettings, HoldSettings, ProbeSettings, ForceSettings, RetractSettings, SafetySettings
)
