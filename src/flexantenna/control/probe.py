"""The static probe: after the hold, a second load on the same contact (a larger one, or,
where the hold already presses near its cap, a lighter one), measured, and back to the
hold's load; the lever arm and the rotational compliance between the two
loads, fused with the ring's frequency (:mod:`.channels`), become the contact estimate the
force stage uses.

The press is designed from the hold and the rod's model: the force the hold's push gave
per radian beyond the detected contact angle, and the rigid rod's pinned at the estimate,
say how far to turn for the probe's force (the softer of the two to press, the stiffer to
unload).  Back at the hold's load, it may be measured again
(``probe_return_average_s``): the two, interpolated to the press's instant, cancel a
linear drift.  It stops short where the measured force reaches the hold's own cap
(:data:`~.constants.PUSH_FORCE_FRACTION` of the force limit), and the safety layer guards
every tick.  The fit and the fusion run beside the loop (:mod:`.background`) while the
motor goes back to the hold's reference, so that the force stage starts where it would
without the probe.
"""

from __future__ import annotations

import dataclasses
import math
from array import array

import numpy as np

from .background import BackgroundJob
from .channels import (
    ContactChannels,
    interpolated_level,
    load_level,
    static_channels,
    weight_shift_rad,
)
from .constants import PUSH_FORCE_FRACTION
from .context import Outcome, RunContext
from .estimator import ContactEstimate, ring_frequency_std_rad_s
from .fusion import fuse_contact
from .measure import Measure
from .retract import smoothstep
from .settings import EstimateSource, StageName
from .stage_settings import ProbeSettings
from .stages import StageBase

__all__ = ["Probe", "probe_channels"]

HOLD_LEVEL_S = 0.3
"""The hold's load is measured over the last 0.3 s of its window (the ring has decayed
most there)."""
PRESS_MARGIN = 0.5
"""Where the hold already presses harder than the probe's force, the probe presses this
fraction of its force more than the hold."""
UNLOAD_FLOOR = 0.25
"""Where the hold presses too near the cap to press more, the probe's second load is a
lighter one, down to this fraction of the hold's (the contact kept)."""


class Probe(StageBase):
    """Press to a second load (or unload to one), measure it, go back; fuse the channels.

    Parameters
    ----------
    settings : ProbeSettings
        The press and its timing.
    """

    kind: StageName = "probe"
    guarded = True

    def __init__(self, settings: ProbeSettings) -> None:
        self.settings = settings
        self._from = self._to = self._reached = 0.0
        self._capped = False
        self._torque, self._force, self._angle = array("d"), array("d"), array("d")
        self._first_s = self._last_s = math.nan
        self._press: _Window | None = None
        self._job: BackgroundJob[ContactChannels | None] | None = None
        self._back_s = math.inf
        self._move_s = settings.probe_move_s
        self._hold_mid_s = 0.0

    def enter(self, ctx: RunContext, m: Measure) -> Outcome | None:
        """Design the press from the hold's load.

        Parameters
        ----------
        ctx : RunContext
            The run (its ``estimate``, ``hold_window``, ``hold_angle_rad`` and
            ``contact_angle_rad``).
        m : Measure
            The sample at which the probe begins.
        """
        st, k = self.settings, ctx.axis_index
        est, window, angles = ctx.estimate, ctx.hold_window, ctx.hold_angle_rad
        if est is None or window is None or angles is None:
            return Outcome("estimation_failed")
        n = max(3, round(HOLD_LEVEL_S / ctx.sample_time_s))
        force_a = st.direction * float(np.mean(window[1][-n:]))
        angle_a = float(np.mean(angles[-n:]))
        cap = PUSH_FORCE_FRACTION * st.force_limit_n
        wanted = max(st.probe_force_n, force_a + PRESS_MARGIN * st.probe_force_n) - force_a
        up = min(wanted, cap - force_a)
        down = min(wanted, (1.0 - UNLOAD_FLOOR) * force_a)
        # Where the hold already presses near the cap (near the clamp its push does), the
        # second load is a lighter one: the two loads need only differ.
        unload = up < wanted and down > up
        target = force_a - down if unload else force_a + max(up, 0.0)
        # The force per radian beyond the detected contact, as the hold found it, and the
        # rod's model pinned at the estimate (a rigid object: no stiffer can it be).  The
        # smaller to press (near the clamp the hold's turn is a few milliradians, and the
        # angle the impact was detected at lies a detection delay past the touch, which
        # makes the hold's stiffness several times too large and the press that much too
        # small); the larger to unload (never more than planned, so the contact stays).
        beyond = (
            st.direction * (angle_a - ctx.contact_angle_rad)
            if ctx.contact_angle_rad is not None
            else math.nan
        )
        held = force_a / beyond if beyond > 0 and force_a > 0 else math.nan
        lc = est.contact_m if math.isfinite(est.contact_m) else est.static_m
        beam = ctx.robot.beam
        compliance = lc**2 / (3.0 * beam.flexural_rigidity_nm2) + beam.clamp_compliance_rad_per_nm
        rigid = 1.0 / compliance if compliance > 0 else math.nan  # (NaN: no estimate)
        finite = [x for x in (held, rigid) if math.isfinite(x) and x > 0]
        per_rad = (max(finite) if unload else min(finite)) if finite else math.nan
        if not (math.isfinite(per_rad) and per_rad > 0):
            return Outcome("done")  # no press can be designed: the hold's estimate stands
        self._from = ctx.reference_rad[k]
        self._to = self._from + st.direction * (target - force_a) / per_rad
        self._reached = self._to
        # A smoothstep's top speed is 1.5 x its mean: no faster than the sweep.
        self._move_s = max(st.probe_move_s, 1.5 * abs(self._to - self._from) / st.sweep_speed_rad_s)
        self._capped = False
        self._torque, self._force, self._angle = array("d"), array("d"), array("d")
        self._first_s = self._last_s = math.nan
        self._press = None
        self._job = None
        self._back_s = math.inf
        self._hold_mid_s = -0.5 * n * ctx.sample_time_s  # the hold's level, before the probe
        return None

    def _record(self, m: Measure, k: int, tau_s: float) -> None:
        """One sample of a load's measurement."""
        if not self._torque:
            self._first_s = tau_s
        self._last_s = tau_s
        self._torque.append(m.torque_c)
        self._force.append(m.force_c)
        self._angle.append(m.angles[k])

    def _recorded(self) -> _Window:
        """The measurement recorded so far, and its middle (s since the probe began); the
        record starts afresh."""
        window = _Window(
            (
                np.frombuffer(self._torque),
                np.frombuffer(self._force),
                np.frombuffer(self._angle),
            ),
            0.5 * (self._first_s + self._last_s),
        )
        self._torque, self._force, self._angle = array("d"), array("d"), array("d")
        return window

    def _start(self, ctx: RunContext, again: _Window | None) -> None:
        """The fit and the fusion, beside the loop."""
        assert self._press is not None
        fraction = math.nan
        if again is not None:
            span = again.middle_s - self._hold_mid_s
            fraction = (self._press.middle_s - self._hold_mid_s) / span
        inputs = _ProbeInputs.of(
            ctx, self._press.signals, self.settings,
            again=again.signals if again is not None else None, fraction=fraction,
        )  # fmt: skip
        self._job = BackgroundJob(inputs.run, "flexantenna-probe")

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        """Move, settle, measure; go back (and measure the hold's load again, if set) while
        the channels are fused.

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            This tick's sample.
        tau_s : float
            Time since the probe began (s).
        """
        st, k, move_s = self.settings, ctx.axis_index, self._move_s
        if tau_s < move_s:
            if not self._capped:
                blend = smoothstep(tau_s / move_s)
                ctx.reference_rad[k] = self._from + (self._to - self._from) * blend
                self._capped = abs(m.force_c) > PUSH_FORCE_FRACTION * st.force_limit_n
                if self._capped:  # pressing harder than the hold may: stay where it is
                    self._reached = ctx.reference_rad[k] = m.angles[k]
            return None
        measured_from = move_s + st.probe_settle_s
        if tau_s < measured_from:
            ctx.reference_rad[k] = self._reached
            return None
        if self._press is None:
            self._record(m, k, tau_s)
            if tau_s < measured_from + st.probe_average_s:
                return None
            self._press = self._recorded()
            self._back_s = tau_s
            if st.probe_return_average_s <= 0.0:
                self._start(ctx, None)
        # Back to the hold's reference (while the job runs, if it already does).
        back = min((tau_s - self._back_s) / move_s, 1.0)
        ctx.reference_rad[k] = self._reached + (self._from - self._reached) * smoothstep(back)
        again_from = self._back_s + move_s + st.probe_settle_s
        if back < 1.0 or tau_s < again_from:
            return None  # back, and the ring of the move let decay
        if self._job is None:  # the hold's load, measured again
            self._record(m, k, tau_s)
            if tau_s < again_from + st.probe_return_average_s:
                return None
            self._start(ctx, self._recorded())
        assert self._job is not None
        if not self._job.due():
            return None
        channels = self._job.result()
        if channels is not None:
            channels = dataclasses.replace(channels, ready_s=m.t)
            ctx.channels = channels
            ctx.estimate, ctx.estimate_source = _adopted(ctx.estimate, channels)
        return Outcome("done")


@dataclasses.dataclass(frozen=True)
class _Window:
    """One load's measurement: torque, force and angle, and its middle (s since the probe
    began)."""

    signals: tuple[np.ndarray, np.ndarray, np.ndarray]
    middle_s: float


@dataclasses.dataclass(frozen=True)
class _ProbeInputs:
    """What the job beside the loop reads (the loop changes none of it meanwhile)."""

    estimate: ContactEstimate
    hold: tuple[np.ndarray, np.ndarray, np.ndarray]
    press: tuple[np.ndarray, np.ndarray, np.ndarray]
    sample_time_s: float
    contact_grid_m: np.ndarray
    w1_rad_s: np.ndarray
    flexural_rigidity_nm2: float
    flexural_rigidity_rel_std: float
    clamp_compliance_rad_per_nm: float
    length_m: float
    weight_n_per_m: float
    tip_weight_n: float
    softest_object_n_per_m: float
    again: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    fraction: float

    @classmethod
    def of(
        cls,
        ctx: RunContext,
        press: tuple[np.ndarray, np.ndarray, np.ndarray],
        st: ProbeSettings,
        *,
        again: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
        fraction: float = math.nan,
    ) -> _ProbeInputs:
        assert ctx.estimate is not None and ctx.hold_window is not None
        assert ctx.hold_angle_rad is not None
        tables = ctx.config.tables
        n = max(3, round(HOLD_LEVEL_S / ctx.sample_time_s))
        torque, force = ctx.hold_window
        hold = (torque, force, ctx.hold_angle_rad)
        w1 = tables.w1_exact_rad_s if st.estimator == "exact" else tables.w1_rad_s
        beam = ctx.robot.beam
        g = ctx.robot.gravity_m_s2 if ctx.axis_index == 1 else 0.0
        return cls(
            estimate=ctx.estimate,
            hold=(hold[0], hold[1][-n:], hold[2][-n:]),
            press=press,
            sample_time_s=ctx.sample_time_s,
            contact_grid_m=tables.contact_nd * tables.params.beam.length_m,
            w1_rad_s=w1,
            flexural_rigidity_nm2=beam.flexural_rigidity_nm2,
            flexural_rigidity_rel_std=beam.flexural_rigidity_rel_std,
            clamp_compliance_rad_per_nm=beam.clamp_compliance_rad_per_nm,
            length_m=beam.length_m,
            weight_n_per_m=beam.linear_density_kg_m * g,
            tip_weight_n=beam.tip_mass_kg * g,
            softest_object_n_per_m=st.probe_softest_object_n_per_m,
            again=again,
            fraction=fraction,
        )

    def run(self) -> ContactChannels | None:
        return probe_channels(
            self.estimate,
            self.hold,
            self.press,
            self.sample_time_s,
            self.contact_grid_m,
            self.w1_rad_s,
            self.flexural_rigidity_nm2,
            length_m=self.length_m,
            weight_n_per_m=self.weight_n_per_m,
            tip_weight_n=self.tip_weight_n,
            flexural_rigidity_rel_std=self.flexural_rigidity_rel_std,
            clamp_compliance_rad_per_nm=self.clamp_compliance_rad_per_nm,
            softest_object_n_per_m=self.softest_object_n_per_m,
            hold_again=self.again,
            hold_again_fraction=self.fraction,
        )


def probe_channels(
    estimate: ContactEstimate,
    hold: tuple[np.ndarray, np.ndarray, np.ndarray],
    press: tuple[np.ndarray, np.ndarray, np.ndarray],
    sample_time_s: float,
    contact_grid_m: np.ndarray,
    w1_rad_s: np.ndarray,
    flexural_rigidity_nm2: float,
    *,
    length_m: float = math.nan,
    weight_n_per_m: float = 0.0,
    tip_weight_n: float = 0.0,
    flexural_rigidity_rel_std: float = 0.0,
    clamp_compliance_rad_per_nm: float = 0.0,
    softest_object_n_per_m: float = math.inf,
    hold_again: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    hold_again_fraction: float = math.nan,
) -> ContactChannels | None:
    """The probe's channels and their fusion (beside the loop).

    Parameters
    ----------
    estimate : ContactEstimate
        The hold's estimate (its frequency and candidates).
    hold : tuple of ndarray
        The hold window's whole torque (for the frequency's deviation), and its last part's
        force and angle; the torque's last part is taken to match them.
    press : tuple of ndarray
        The probe's torque (N m), force (N) and angle (rad) over its measurement.
    sample_time_s : float
        Sampling time (s).
    contact_grid_m, w1_rad_s : ndarray, shape (C,)
        The frequency table: contact points (m) and first pinned frequencies (rad/s).
    flexural_rigidity_nm2 : float
        The rod's ``EI`` of the controller's model (N m^2).
    length_m : float
        Its length (m), for the weight's share.
    weight_n_per_m : float
        Its weight per length where the probe turns it against gravity (the elevation's
        ``rho g``; N/m), 0 where not: the sag the weight's change between the loads
        takes away from the turn (:func:`~.channels.weight_shift_rad`) is given back.
    tip_weight_n : float
        The tip mass's weight there (N; 0: none, or not the elevation).
    flexural_rigidity_rel_std : float
        How uncertain that ``EI`` is (relative standard deviation; 0: exact).
    clamp_compliance_rad_per_nm : float
        The clamp's ``1 / k`` in the controller's model (rad / N m; 0: rigid): the
        compliance channel takes it off.
    softest_object_n_per_m : float
        The softest object expected (N/m; ``inf``: rigid only): what an object read as
        rigid may still yield (:func:`~.fusion.fuse_contact`'s ``compliance_softness_m3``).
    """
    torque_hold, force_hold, angle_hold = hold
    n = force_hold.size
    w = 2 * math.pi * estimate.frequency_hz
    a = load_level(torque_hold[-n:], force_hold, angle_hold, sample_time_s, w)
    if hold_again is not None:
        a = interpolated_level(a, load_level(*hold_again, sample_time_s, w), hold_again_fraction)
    b = load_level(*press, sample_time_s, w)
    rod = {
        "flexural_rigidity_rel_std": flexural_rigidity_rel_std,
        "clamp_compliance_rad_per_nm": clamp_compliance_rad_per_nm,
    }
    static = static_channels(a, b, flexural_rigidity_nm2, **rod)
    if weight_n_per_m or tip_weight_n:
        # The weight's sag at the contact the compliance gives, once (its share is small).
        ca, cb = math.cos(a.angle_rad), math.cos(b.angle_rad)
        shift = weight_shift_rad(
            static.contact_compliance_m, length_m, flexural_rigidity_nm2,
            weight_n_per_m * ca, weight_n_per_m * cb,
            tip_weight_a_n=tip_weight_n * ca, tip_weight_b_n=tip_weight_n * cb,
            clamp_compliance_rad_per_nm=clamp_compliance_rad_per_nm,
        )  # fmt: skip
        if math.isfinite(shift):
            static = static_channels(
                a, b, flexural_rigidity_nm2, weight_shift_rad=shift, **rod
            )  # fmt: skip
    sigma_w = (
        ring_frequency_std_rad_s(torque_hold, sample_time_s, w)
        if math.isfinite(w) and w > 0
        else math.nan
    )
    # All three channels on an object that reads as rigid; where they disagree, the
    # frequency is left out first (a soft or moving contact shifts the ring, whose table
    # pins the rod rigidly), then the compliance (it holds the object's too): the lever
    # arm, which holds neither, is left.  A compliant object: the lever arm alone.
    rigid = static.object_rigid
    lever = {"lever_m": static.lever_m, "lever_std_m": static.lever_std_m}
    # An object read as rigid may still be as soft as the softest one expected, or as
    # the press's bound on its compliance allows, whichever is stiffer.
    bound = static.object_stiffness_min_n_per_m
    c_max = min(1.0 / softest_object_n_per_m, 1.0 / bound if bound > 0 else math.inf)
    compliance = {
        "compliance_m": static.contact_compliance_m,
        "compliance_std_m": static.contact_compliance_std_m,
        "compliance_softness_m3": 3.0 * flexural_rigidity_nm2 * c_max,
    }
    frequency = {"frequency_rad_s": w, "frequency_std_rad_s": sigma_w}
    tries = [{**frequency, **lever, **compliance}, {**lever, **compliance}] if rigid else []
    fusion = None
    for channels in [*tries, lever]:
        fusion = fuse_contact(contact_grid_m, w1_rad_s, **channels)
        if fusion.agree:
            break
    assert fusion is not None
    if not math.isfinite(fusion.contact_m):
        return None
    cands = estimate.candidates_m
    freq_contact = min(cands, key=lambda c: abs(c - fusion.contact_m)) if cands else math.nan
    return ContactChannels(a, b, static, fusion, freq_contact, sigma_w, math.nan)


def _adopted(
    estimate: ContactEstimate | None, channels: ContactChannels
) -> tuple[ContactEstimate | None, EstimateSource]:
    """The hold's estimate with the fused contact point and its uncertainty."""
    fusion = channels.fusion
    source: EstimateSource = (
        "fused" if channels.static.object_rigid else "lever arm (compliant object)"
    )
    if estimate is None:
        return None, "none"
    return (
        dataclasses.replace(
            estimate, contact_m=fusion.contact_m, uncertainty_m=fusion.uncertainty_m
        ),
        source,
    )
