"""Stage 3's force laws: the paper's PI (Sec. 6.4) and the fast controller (an extension).

A law turns the measured torque into a :class:`~.force.ForceCommand`: an offset of the
motor reference (through the inner loop's reference path), a planned motor motion
(through its feedback path) and the voltage that drives that motion.  The paper's law,
``theta_m* = theta_hold + C(z) (Gamma_ref - Gamma)`` with ``Gamma_ref = F* l_c``, uses the
first only; :class:`FastForce` (``docs/force-control.md``) all three.  Both track a
:class:`~.profile.ForceProfile` (a step unless the settings ask for a ramp or a sine).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..design.config import ControllerConfig
from ..design.damper_table import DamperTable
from ..design.damping import damper_biquad
from ..design.fast_force import FastForceDesign, design_fast_force
from ..design.force_pi import ForcePI
from .constants import TARGET_CHECK_S
from .force import DiscreteForcePI, ForceCommand
from .profile import ForceProfile
from .stage_settings import ForceSettings

__all__ = [
    "DAMPER_GATE",
    "INTEGRATOR_DEAD_BAND",
    "PROFILE_SPEED_RAD_S",
    "FastForce",
    "PaperForce",
    "force_law",
]

INTEGRATOR_DEAD_BAND = 0.02
"""The fast controller's integrator rests while the torque error, averaged over one pinned
period, is within this share of the target (the 5 % settling band's 40 %)."""


DAMPER_GATE = 2.0
"""The damper acts while its output's rms over one pinned period exceeds this many times
the rms the sensor's noise alone would give it (a ring stands out of the noise)."""

PROFILE_SPEED_RAD_S = 1e-3
"""Below this asked speed of a profile's motion the dead zone is compensated as at rest."""


class _Tracking:
    """The reference a law tracks, and its mean over the end-of-stage check's window."""

    def __init__(self, profile: ForceProfile, sample_time_s: float) -> None:
        self.profile = profile
        self.target_nm = profile.target_nm
        self.reference_nm = profile.target_nm
        self._recent: deque[float] = deque(maxlen=max(1, round(TARGET_CHECK_S / sample_time_s)))

    def _track(self, time_s: float) -> tuple[float, float, float]:
        ref = self.profile.at(time_s)
        self.reference_nm = ref[0]
        if self.profile.moves_after_transition:
            self._recent.append(ref[0])
        return ref

    @property
    def mean_reference_nm(self) -> float:
        """The reference averaged over the last ``TARGET_CHECK_S`` (the target for a step)."""
        if not self.profile.moves_after_transition or not self._recent:
            return self.target_nm
        return float(np.mean(self._recent))

    def mean_reference_force_n(self, lever_m: float) -> float | None:
        """The force that reference stands for (N), over the lever arm; None for a step
        (whose force target is the settings' own).

        Parameters
        ----------
        lever_m : float
            The estimated contact point (m).
        """
        if not self.profile.moves_after_transition:
            return None
        return abs(self.mean_reference_nm) / lever_m


class PaperForce(_Tracking):
    """The paper's law: the PI on ``Gamma_ref - Gamma``, the reference a step to ``Gamma*``.

    Parameters
    ----------
    pi : ForcePI
        The gains at the estimated contact.
    sample_time_s : float
        ``Ts`` (s).
    profile : ForceProfile
        The reference.
    """

    def __init__(self, pi: ForcePI, sample_time_s: float, profile: ForceProfile) -> None:
        super().__init__(profile, sample_time_s)
        self._pi = DiscreteForcePI(pi, sample_time_s)

    def update(self, torque_nm: float, time_s: float, saturated: bool = False) -> ForceCommand:
        """One sample.

        Parameters
        ----------
        torque_nm : float
            The measured coupling torque (N m).
        time_s : float
            Time since stage 3 began (s).
        saturated : bool
            Whether the inner loop saturated on the last sample; the PI does not use it.
        """
        return ForceCommand(self._pi.update(self._track(time_s)[0] - torque_nm))


class FastForce(_Tracking):
    """The fast controller (:mod:`flexantenna.design.fast_force`) as it runs.

    The motor follows the shaped transition ``q(t)`` and then the profile's own motion
    ``(Gamma_ref - Gamma*) / G(0)``; the integral loop corrects the reference by what the
    model did not predict, once the transition is over and outside its dead band; the
    damper acts on the torque's deviation from the plan.  The integrator holds while the
    inner loop saturates (anti-windup).

    Parameters
    ----------
    design : FastForceDesign
        The transition, the gain and the damper.
    sample_time_s : float
        ``Ts`` (s).
    profile : ForceProfile
        The reference (its target is the transition's end).
    """

    def __init__(
        self, design: FastForceDesign, sample_time_s: float, profile: ForceProfile
    ) -> None:
        super().__init__(profile, sample_time_s)
        self.design = design
        self._ts = sample_time_s
        self._u = 0.0
        n = max(1, round(2 * math.pi / (design.pinned_rad_s * sample_time_s)))
        self._errors: deque[float] = deque(maxlen=n)
        self._error_sum = 0.0
        d = design.damper
        self._biquad = (
            damper_biquad(d.gain_v_s_per_nm, d.filter_rad_s, sample_time_s)
            if d is not None and d.gain_v_s_per_nm > 0
            else None
        )
        self._e1 = self._e2 = self._v1 = self._v2 = 0.0
        self._gate = DAMPER_GATE * d.voltage_rms_v if d is not None else math.inf
        self._damp_sq: deque[float] = deque(maxlen=n)
        self._damp_sum = 0.0

    def _motion(self, time_s: float) -> tuple[float, float, float]:
        """The planned motor motion: the transition plus the profile's own (rad, /s, /s^2)."""
        d = self.design
        q, v, a = d.move.at(time_s)
        if self.profile.moves_after_transition:
            ref, dref, ddref = self.profile.at(time_s)
            g0 = d.static_gain_nm_per_rad
            q += (ref - d.target_torque_nm) / g0
            v += dref / g0
            a += ddref / g0
        return q, v, a

    def update(self, torque_nm: float, time_s: float, saturated: bool = False) -> ForceCommand:
        """One sample.

        Parameters
        ----------
        torque_nm : float
            The measured coupling torque (N m).
        time_s : float
            Time since stage 3 began (s).
        saturated : bool
            Whether the inner loop saturated on the last sample (the integrator holds).
        """
        d = self.design
        reference = self._track(time_s)[0]
        q = self._motion(time_s)[0]
        moving = time_s < d.move.end_s
        # While the motor moves, the torque lags the plan by the rod's own dynamics: the
        # integral loop waits for the move to end, then corrects what the model missed.
        error = reference - torque_nm
        if len(self._errors) == self._errors.maxlen:
            self._error_sum -= self._errors[0]
        self._errors.append(error)
        self._error_sum += error
        # The error averaged over one pinned period: inside the dead band the integrator
        # rests, so that the motor, held by its stiction, is not made to hunt.
        mean = self._error_sum / len(self._errors)
        resting = abs(mean) <= INTEGRATOR_DEAD_BAND * abs(self.target_nm)
        rate = 0.0  # the integral loop's correction speed (rad/s)
        if not (saturated or moving or resting):
            rate = d.ki_rad_per_nm_s * error
            self._u += rate * self._ts
        # The voltage is held over the next sample: the motion's mean over it.
        _, v, a = self._motion(time_s + self._ts / 2)
        volts = (d.inertia_kg_m2 * a + d.viscous_nm_s * v) / d.torque_per_volt_nm_v
        if self._biquad is not None:  # the damper, on what the plan did not predict
            b0, b1, b2, a1, a2 = self._biquad
            e = torque_nm - (d.hold_torque_nm + d.static_gain_nm_per_rad * q)
            damp = b0 * e + b1 * self._e1 + b2 * self._e2 - a1 * self._v1 - a2 * self._v2
            self._e2, self._e1, self._v2, self._v1 = self._e1, e, self._v1, damp
            if len(self._damp_sq) == self._damp_sq.maxlen:
                self._damp_sum -= self._damp_sq[0]
            self._damp_sq.append(damp * damp)
            self._damp_sum += damp * damp
            # Only while a ring stands out of the noise (its rms over one pinned period
            # above DAMPER_GATE times the noise's): on the noise alone, the dead-zone
            # compensation would chatter and shake the force.  Inside that compensation:
            # it decides where the drive breaks away (outside, a damper's tenths of a volt
            # never move a motor held by stiction).
            if self._damp_sum / len(self._damp_sq) > self._gate**2:
                volts += damp
        # The dead zone is compensated where the motor is asked to go: the transition's
        # direction while it runs; with a profile that moves, the direction of its speed
        # plus the integral loop's correction (the profile's alone would hold the
        # compensation against a correction and make the loop hunt); else where the inner
        # loop's own output points.
        if moving:
            direction: float | None = math.copysign(1.0, d.move.distance)
        elif self.profile.moves_after_transition and abs(v + rate) > PROFILE_SPEED_RAD_S:
            direction = math.copysign(1.0, v + rate)
        else:
            direction = None
        still = not (moving or self.profile.moves_after_transition)
        # Once the transition is over, the force loop integrates and the inner loop's
        # integrator is held: wound up against the motor's stiction, it made the motor jump
        # and hunt near the clamp (lc 0.2-0.4: settling up to 1.5 s).
        return ForceCommand(self._u, q, volts, direction, still)


def force_law(
    config: ControllerConfig,
    settings: ForceSettings,
    axis: int,
    contact: tuple[float, float],
    target_nm: float,
    frequency_hz: float,
    hold_torque_nm: Sequence[float] | NDArray[np.float64],
    dampers: DamperTable | None = None,
    noise_nm: float = 0.0,
) -> PaperForce | FastForce:
    """Stage 3's law for the estimated contact, as ``settings.controller`` says.

    Parameters
    ----------
    config : ControllerConfig
        The controller's tables and inner loops.
    settings : ForceSettings
        Stage 3's settings (controller, shaper, speed limit, force profile).
    axis : {0, 1}
        The pushing axis.
    contact : (float, float)
        The estimated contact point (fraction of L) and the surface angle (rad).
    target_nm : float
        ``Gamma* = F* l_c``, signed (N m).
    frequency_hz : float
        The measured pinned frequency (Hz); NaN for a static estimate (the model's is used).
    hold_torque_nm : sequence of float or ndarray, shape (n,)
        The torque measured over stage 2's window (N m); its last pinned period is the
        torque the transition (or a ramp) starts from.
    dampers : DamperTable, optional
        The pushing drive's damper table (None: no active damping).
    noise_nm : float
        The torque noise the tare measured (N m): the damper's noise budget uses it.
    """
    lc_nd, theta_e = contact
    tables, ts = config.tables, config.robot.control.sample_time_s
    w = 2 * math.pi * frequency_hz
    if not (math.isfinite(w) and w > 0):
        w = float(np.interp(lc_nd, tables.contact_nd, tables.w1_rad_s))
    window = list(hold_torque_nm)[-max(1, round(2 * math.pi / (w * ts))) :]
    hold = float(np.mean(window)) if window else 0.0  # the ring averaged out over one period
    lever = lc_nd * config.robot.beam.length_m
    profile = ForceProfile.of(settings, hold, target_nm, lever)
    if settings.controller == "paper":
        return PaperForce(tables.gains(lc_nd, theta_e), ts, profile)
    design = design_fast_force(
        tables.static_gain_nm_per_rad(lc_nd, theta_e),
        config.inner[axis].motor,
        pinned_rad_s=w,
        hold_torque_nm=hold,
        # A ramp is its own transition: the shaped move then goes nowhere.
        target_torque_nm=hold if settings.force_profile == "ramp" else target_nm,
        shaper=settings.shaper,
        sample_time_s=ts,
        max_speed_rad_s=settings.speed_limit_rad_s,
        damper=dampers.choose(lc_nd, noise_nm) if dampers is not None else None,
    )
    return FastForce(design, ts, profile)
