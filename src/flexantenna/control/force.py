"""Stage 3's force laws at Ts: the paper's PI (Sec. 6.4) and the fast controller.

A law turns the measured torque into a :class:`ForceCommand`: an offset of the motor
reference (through the inner loop's reference path), a planned motor motion (through its
feedback path) and the voltage that drives that motion.  The paper's law,
``theta_m* = theta_hold + C(z) (Gamma* - Gamma)`` with ``Gamma* = F* l_c``, uses the first
only; :class:`FastForce` (``docs/force-control.md``) all three.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..design.config import ControllerConfig
from ..design.damping import DamperTable, damper_biquad
from ..design.fast_force import FastForceDesign, design_fast_force
from ..design.force_pi import ForcePI
from .estimator import lever_arm_drifted
from .procedure import CONTACT_LOST_GRACE_S, TARGET_BAND
from .settings import ExperimentSettings, FinalState

__all__ = [
    "INTEGRATOR_DEAD_BAND",
    "DiscreteForcePI",
    "FastForce",
    "ForceCommand",
    "PaperForce",
    "force_law",
    "missed_target",
    "stage3_verdict",
]


@dataclass(frozen=True)
class ForceCommand:
    """What a force law asks of the pushing axis's inner loop for one sample.

    Attributes
    ----------
    offset_rad : float
        Added to the held motor reference (the loop's reference path, ``1/(1 + eps s)^2``).
    track_rad : float
        A planned motion the motor follows without the loop's lag: subtracted from the
        measured angle in the loop's feedback path, its voltage fed forward.
    feedforward_v : float
        The voltage that drives ``track_rad`` (V).
    friction_direction : float or None
        While ``track_rad`` moves, its direction in [-1, 1]: where the inner loop
        compensates the drive's dead zone (None: where its own output points).
    hold : bool
        The force is where it should be: the inner loop's state is held.
    """

    offset_rad: float
    track_rad: float = 0.0
    feedforward_v: float = 0.0
    friction_direction: float | None = None
    hold: bool = False


class DiscreteForcePI:
    """``u_k = u_{k-1} + K_c [(1 + a_c Ts/2) e_k - (1 - a_c Ts/2) e_{k-1}]`` (rad).

    Parameters
    ----------
    pi : ForcePI
        Gains.
    sample_time_s : float
        ``Ts`` (s).
    """

    def __init__(self, pi: ForcePI, sample_time_s: float) -> None:
        self.pi = pi
        h = pi.ac_per_s * sample_time_s / 2
        self._b0 = pi.kc_rad_per_nm * (1 + h)
        self._b1 = pi.kc_rad_per_nm * (1 - h)
        self.u = 0.0
        self._e = 0.0

    def update(self, error_nm: float) -> float:
        """One sample: the correction to the motor reference (rad)."""
        self.u += self._b0 * error_nm - self._b1 * self._e
        self._e = error_nm
        return self.u


class PaperForce:
    """The paper's law: the PI on ``Gamma* - Gamma``, the reference a step to ``Gamma*``.

    Parameters
    ----------
    pi : ForcePI
        The gains at the estimated contact.
    sample_time_s : float
        ``Ts`` (s).
    target_nm : float
        ``Gamma* = F* l_c`` (signed, N m).
    """

    def __init__(self, pi: ForcePI, sample_time_s: float, target_nm: float) -> None:
        self._pi = DiscreteForcePI(pi, sample_time_s)
        self.target_nm = target_nm

    def update(self, torque_nm: float, time_s: float, saturated: bool = False) -> ForceCommand:
        """One sample.

        Parameters
        ----------
        torque_nm : float
            The measured coupling torque (N m).
        time_s : float
            Time since stage 3 began (s); the PI does not use it.
        saturated : bool
            Whether the inner loop saturated on the last sample; the PI does not use it.
        """
        return ForceCommand(self._pi.update(self.target_nm - torque_nm))


INTEGRATOR_DEAD_BAND = 0.02
"""The fast controller's integrator rests while the torque error, averaged over one pinned
period, is within this share of the target (the 5 % settling band's 40 %)."""


class FastForce:
    """The fast controller (:mod:`flexantenna.design.fast_force`) as it runs.

    The motor follows the shaped transition ``q(t)``; the torque the model predicts along
    it, ``Gamma_plan = Gamma_hold + G(0) q``, is compared with the measured one and the
    integral loop corrects the reference by what is left.  The integrator holds while the
    inner loop saturates (anti-windup).

    Parameters
    ----------
    design : FastForceDesign
        The transition and the gain.
    sample_time_s : float
        ``Ts`` (s).
    """

    def __init__(self, design: FastForceDesign, sample_time_s: float) -> None:
        self.design = design
        self.target_nm = design.target_torque_nm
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
        q = d.move.at(time_s)[0]
        moving = time_s < d.move.end_s
        # While the motor moves, the torque lags the plan by the rod's own dynamics: the
        # integral loop waits for the move to end, then corrects what the model missed.
        error = self.target_nm - torque_nm
        if len(self._errors) == self._errors.maxlen:
            self._error_sum -= self._errors[0]
        self._errors.append(error)
        self._error_sum += error
        # The error averaged over one pinned period: inside the dead band the integrator
        # rests, so that the motor, held by its stiction, is not made to hunt.
        mean = self._error_sum / len(self._errors)
        resting = abs(mean) <= INTEGRATOR_DEAD_BAND * abs(self.target_nm)
        if not (saturated or moving or resting):
            self._u += d.ki_rad_per_nm_s * self._ts * error
        # The voltage is held over the next sample: the motion's mean over it.
        _, v, a = d.move.at(time_s + self._ts / 2)
        volts = (d.inertia_kg_m2 * a + d.viscous_nm_s * v) / d.torque_per_volt_nm_v
        if self._biquad is not None:  # the damper, on what the plan did not predict
            b0, b1, b2, a1, a2 = self._biquad
            e = torque_nm - (d.hold_torque_nm + d.static_gain_nm_per_rad * q)
            damp = b0 * e + b1 * self._e1 + b2 * self._e2 - a1 * self._v1 - a2 * self._v2
            self._e2, self._e1, self._v2, self._v1 = self._e1, e, self._v1, damp
            # Inside the dead-zone compensation: it decides where the drive breaks away
            # (outside, a damper's tenths of a volt never move a motor held by stiction).
            volts += damp
        direction = math.copysign(1.0, d.move.distance) if moving else None
        return ForceCommand(self._u, q, volts, direction, resting and not moving)


def force_law(
    config: ControllerConfig,
    settings: ExperimentSettings,
    axis: int,
    contact: tuple[float, float],
    target_nm: float,
    frequency_hz: float,
    hold_torque_nm: Sequence[float],
    dampers: DamperTable | None = None,
    noise_nm: float = 0.0,
) -> PaperForce | FastForce:
    """Stage 3's law for the estimated contact, as ``settings.controller`` says.

    Parameters
    ----------
    config : ControllerConfig
        The controller's tables and inner loops.
    settings : ExperimentSettings
        The procedure (controller, shaper, speed limit).
    axis : {0, 1}
        The pushing axis.
    contact : (float, float)
        The estimated contact point (fraction of L) and the surface angle (rad).
    target_nm : float
        ``Gamma* = F* l_c``, signed (N m).
    frequency_hz : float
        The measured pinned frequency (Hz); NaN for a static estimate (the model's is used).
    hold_torque_nm : sequence of float
        The torque measured over stage 2's window (N m); its last pinned period is the
        torque the transition starts from.
    dampers : DamperTable, optional
        The pushing drive's damper table (None: no active damping).
    noise_nm : float
        The torque noise the tare measured (N m): the damper's noise budget uses it.
    """
    lc_nd, theta_e = contact
    tables, ts = config.tables, config.robot.control.sample_time_s
    if settings.controller == "paper":
        return PaperForce(tables.gains(lc_nd, theta_e), ts, target_nm)
    w = 2 * math.pi * frequency_hz
    if not (math.isfinite(w) and w > 0):
        w = float(np.interp(lc_nd, tables.contact_nd, tables.w1_rad_s))
    window = list(hold_torque_nm)[-max(1, round(2 * math.pi / (w * ts))) :]
    design = design_fast_force(
        tables.static_gain_nm_per_rad(lc_nd, theta_e),
        config.inner[axis].motor,
        pinned_rad_s=w,
        hold_torque_nm=float(np.mean(window)),  # the ring averaged out over one period
        target_torque_nm=target_nm,
        shaper=settings.shaper,
        sample_time_s=ts,
        max_speed_rad_s=settings.speed_limit_rad_s,
        damper=dampers.choose(lc_nd, noise_nm) if dampers is not None else None,
    )
    return FastForce(design, ts)


def missed_target(
    torque_nm: Sequence[float],
    torque_target_nm: float,
    force_n: Sequence[float],
    force_target_n: float,
    direction: int,
    band: float,
    allowance_n: float,
) -> tuple[float, float] | None:
    """Whether stage 3 missed its target: the mean torque outside ``band`` of its target,
    or the mean measured force (signed by ``direction``) outside ``band`` of its target
    widened by three standard errors and ``allowance_n``.  Returns (value, limit) of the
    missed one, or None.

    Parameters
    ----------
    torque_nm, torque_target_nm : sequence of float, float
        The recent measured torque and its target (N m).
    force_n, force_target_n : sequence of float, float
        The recent measured force and the target force, > 0 (N).
    direction : {+1, -1}
        The push direction.
    band : float
        The relative band (0.05).
    allowance_n : float
        The force channel's drift allowance (N).
    """
    mean = float(np.mean(torque_nm))
    if abs(mean - torque_target_nm) > band * abs(torque_target_nm):
        return mean, torque_target_nm
    f = np.asarray(force_n, dtype=float) * direction
    error = 3.0 * float(np.std(f)) / math.sqrt(f.size) if f.size > 1 else 0.0
    if abs(float(np.mean(f)) - force_target_n) > band * force_target_n + error + allowance_n:
        return float(np.mean(f)), force_target_n
    return None


def stage3_verdict(
    settings: ExperimentSettings,
    tau_s: float,
    torque_nm: deque[float],
    force_n: deque[float],
    torque_target_nm: float,
    lever_m: float,
    length_m: float,
) -> tuple[FinalState, float, float] | None:
    """Whether stage 3 must stop now: ``(state, value, limit)``, or None to go on.

    ``estimate_inconsistent`` when the static lever arm has drifted from the estimate
    (:func:`~.estimator.lever_arm_drifted`, once the recent window is full and the grace
    time is over); at the end of stage 3 (``tau_s >= force_s``), ``target_not_reached``
    when :func:`missed_target` says so.

    Parameters
    ----------
    settings : ExperimentSettings
        The procedure.
    tau_s : float
        Time in stage 3 (s).
    torque_nm, force_n : deque of float
        The recent measured torque (N m) and force (N), bounded by ``maxlen``.
    torque_target_nm : float
        ``Gamma*`` (N m).
    lever_m : float
        The contact estimate stage 3 is scheduled on (m).
    length_m : float
        The rod's length (m).
    """
    st = settings
    full = len(force_n) == force_n.maxlen
    frac = st.consistency_fraction if full and tau_s >= CONTACT_LOST_GRACE_S else None
    if lever_arm_drifted(torque_nm, force_n, st.direction, lever_m, frac, length_m):
        lever = float(np.mean(torque_nm)) / float(np.mean(force_n))
        return "estimate_inconsistent", lever, lever_m
    if tau_s >= st.force_s:
        # Completed only if the torque and the measured force got to their targets.
        missed = missed_target(
            torque_nm, torque_target_nm, force_n, st.force_n, st.direction, TARGET_BAND,
            st.force_check_n,
        )  # fmt: skip
        if missed is not None:
            return "target_not_reached", *missed
    return None
