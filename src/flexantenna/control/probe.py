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
from .channels import ContactChannels
from .constants import PUSH_FORCE_FRACTION
from .context import Outcome, RunContext
from .estimator import ContactEstimate
from .measure import Measure
from .probe_fusion import HOLD_LEVEL_S, ProbeInputs, probe_channels
from .ramp import RAMP_PERIODS
from .retract import smoothstep
from .settings import EstimateSource, StageName
from .stage_settings import ProbeSettings
from .stages import StageBase

__all__ = ["Probe", "probe_channels"]

PRESS_MARGIN = 0.5
"""Where the hold already presses harder than the probe's force, the probe presses this
fraction of its force more than the hold."""
RAMP_PICKUP_S = 0.1
"""Along the turn, the estimate is taken up this long after the turn's measurement ends:
the fit's time on its own thread (a pick-up sooner would wait for it and hold the loop)."""
HELD_FRACTION = 0.1
"""A hold pressing less than this fraction of the probe's force is not taken to have
settled on the contact (its force per radian is not used to design the press)."""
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
        self._adopted = False
        self._return_s = settings.probe_move_s
        self._unload = False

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
        if st.probe_ramp:  # measured while the ring still rides on the load: room for it
            cap -= 0.5 * float(np.ptp(window[1][-n:]))
        wanted = max(st.probe_force_n, force_a + PRESS_MARGIN * st.probe_force_n) - force_a
        up = min(wanted, cap - force_a)
        down = min(wanted, (1.0 - UNLOAD_FLOOR) * force_a)
        # Where the hold already presses near the cap (near the clamp its push does), the
        # second load is a lighter one: the two loads need only differ.
        unload = up < wanted and down > up
        target = force_a - down if unload else force_a + max(up, 0.0)
        self._unload = unload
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
        # (A hold that presses less than a tenth of the probe's force has not settled on
        # the contact, e.g. still bouncing: its stiffness says nothing.)
        settled = force_a > HELD_FRACTION * st.probe_force_n
        held = force_a / beyond if beyond > 0 and settled else math.nan
        lc = est.contact_m if math.isfinite(est.contact_m) else est.static_m
        beam = ctx.robot.beam
        lc = min(lc, beam.length_m)  # (a short hold's estimate may lie beyond the rod)
        # The turn per newton of the contact force (rad/N): the rod's, and the clamp's
        # turn under the force's moment.
        ei, c_clamp = beam.flexural_rigidity_nm2, beam.clamp_compliance_rad_per_nm
        compliance = lc**2 / (3.0 * ei) + lc * c_clamp
        rigid = 1.0 / compliance if compliance > 0 else math.nan  # (NaN: no estimate)
        finite = [x for x in (held, rigid) if math.isfinite(x) and x > 0]
        per_rad = (max(finite) if unload else min(finite)) if finite else math.nan
        if not (math.isfinite(per_rad) and per_rad > 0):
            return Outcome("done")  # no press can be designed: the hold's estimate stands
        # Never softer than the softest object expected on this rod (or twice as soft as
        # the rigid one's, if rigid only): a hold that read too soft would turn the motor
        # on and on where the drive no longer follows.
        softest = st.probe_softest_object_n_per_m
        softest_c = 1.0 / (softest * lc) if math.isfinite(softest) else compliance
        per_rad = max(per_rad, 1.0 / (compliance + softest_c))
        self._from = ctx.reference_rad[k]
        self._to = self._from + st.direction * (target - force_a) / per_rad
        self._reached = self._to
        # A smoothstep's top speed is 1.5 x its mean: no faster than the sweep (or the
        # probe's own top speed).  Measured along the turn, it spans a few ring periods.
        self._move_s = max(st.probe_move_s, 1.5 * abs(self._to - self._from) / st.top_speed_rad_s)
        if st.probe_ramp:
            self._move_s = max(self._move_s, RAMP_PERIODS * 2.0 * math.pi / _slowest_ring(ctx))
        self._adopted = False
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
        inputs = ProbeInputs.of(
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
        measured_from = move_s + st.probe_settle_s
        if st.probe_ramp and self._press is None and tau_s < measured_from:
            self._record(m, k, tau_s)  # along the turn and its settling
        if tau_s < move_s:
            if not self._capped:
                blend = smoothstep(tau_s / move_s)
                ctx.reference_rad[k] = self._from + (self._to - self._from) * blend
                # (Unloading, the turn moves off the object: the ring's peaks end nothing.)
                over = abs(m.force_c) > PUSH_FORCE_FRACTION * st.force_limit_n
                self._capped = over and not self._unload
                if self._capped:  # pressing harder than the hold may: stay, the turn ends
                    self._reached = ctx.reference_rad[k] = m.angles[k]
                    self._move_s = tau_s
            return None
        if tau_s < measured_from:
            ctx.reference_rad[k] = self._reached
            return None
        if self._press is None:
            if not st.probe_ramp:
                self._record(m, k, tau_s)
                if tau_s < measured_from + st.probe_average_s:
                    return None
            self._press = self._recorded()
            self._back_s = tau_s
            turn = abs(self._reached - self._from)
            self._return_s = max(st.probe_move_s, 1.5 * turn / st.top_speed_rad_s)
            if st.probe_ramp or st.probe_return_average_s <= 0.0:
                self._start(ctx, None)
        # Back to the hold's reference (while the job runs, if it already does).
        back = min((tau_s - self._back_s) / self._return_s, 1.0)
        ctx.reference_rad[k] = self._reached + (self._from - self._reached) * smoothstep(back)
        if st.probe_ramp and self._job is not None and self._job.due():
            if tau_s >= self._back_s + RAMP_PICKUP_S:  # the fit's time on its thread
                self._adopt(ctx, m)  # ready soon after the turn's end, not once back
        again_from = self._back_s + self._return_s + st.probe_settle_s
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
        self._adopt(ctx, m)
        return Outcome("done")

    def _adopt(self, ctx: RunContext, m: Measure) -> None:
        """The job's channels into the run's estimate (once)."""
        if self._adopted or self._job is None:
            return
        self._adopted = True
        channels = self._job.result()
        if channels is not None:
            channels = dataclasses.replace(channels, ready_s=m.t)
            ctx.channels = channels
            ctx.estimate, ctx.estimate_source = _adopted(ctx.estimate, channels)


@dataclasses.dataclass(frozen=True)
class _Window:
    """One load's measurement: torque, force and angle, and its middle (s since the probe
    began)."""

    signals: tuple[np.ndarray, np.ndarray, np.ndarray]
    middle_s: float


def _slowest_ring(ctx: RunContext) -> float:
    """The slowest pinned ring the contact may have (rad/s): the table's, beyond half the
    hold's static estimate (a short hold's frequency may be far off; its lever arm less)."""
    tables, est = ctx.config.tables, ctx.estimate
    w1 = tables.w1_exact_rad_s if ctx.settings.estimator == "exact" else tables.w1_rad_s
    contact_m = tables.contact_nd * tables.params.beam.length_m
    near = 0.5 * est.static_m if est is not None and math.isfinite(est.static_m) else 0.0
    beyond = w1[contact_m >= near]
    return float(np.min(beyond if beyond.size else w1))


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
