"""The stages a procedure is built from (Sec. 6, 7.2 of the paper, and more).

A stage is one thing the robot does: :class:`Tare` (zero the F/T offsets at rest),
:class:`Sweep` (stage 1: programmed motion until the impact detector fires), :class:`Hold`
(stage 2: push on, hold for the window, confirm the contact and estimate the contact
point), :class:`~.force_stage.Force` (stage 3) and :class:`~.retract.Retract`.  Each one
satisfies :class:`Stage`: ``enter`` when the procedure reaches it, ``tick`` once per sample
until it returns an :class:`~.context.Outcome`, ``exit`` when it ends.  A stage reads and
writes only the run's :class:`~.context.RunContext`; the safety layer checks every tick of
a guarded stage before the stage sees it (:class:`~.supervisor.Supervisor`).

A stage's state lives from its ``enter`` to its end, so one stage object can appear in a
procedure more than once and a procedure can serve many runs one after another.
"""

from __future__ import annotations

from array import array
from typing import Protocol

import numpy as np

from ..backend import AXIS_CHANNELS
from ..design.inner_loop import smooth_ramp_at
from .background import BackgroundJob
from .constants import PUSH_FORCE_FRACTION
from .context import Outcome, RunContext
from .cusum import noise_from_samples, rest_spread_nm
from .estimator import ContactEstimate, choose_estimate, estimate_window
from .measure import Measure, rod_weight_load
from .retract import smoothstep
from .settings import EstimateSource, StageName
from .stage_settings import HoldSettings, SweepSettings

__all__ = ["Hold", "Stage", "StageBase", "Sweep", "Tare", "tare_offset"]


class Stage(Protocol):
    """One step of a procedure.

    Attributes
    ----------
    kind : StageName
        What it is, for the run's ``stage`` column.
    guarded : bool
        The safety monitor checks every tick of it (all but the tare, which stands still,
        and the retract, which is the safety layer's own reaction).
    """

    kind: StageName
    guarded: bool

    def enter(self, ctx: RunContext, m: Measure) -> Outcome | None:
        """Begin at this sample; an outcome refuses to start (e.g. a stop).

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            The sample at which the stage begins.
        """
        ...

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        """One sample: write the references; an outcome ends the stage.

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            This tick's sample.
        tau_s : float
            Time since the stage began (s).
        """
        ...

    def exit(self, ctx: RunContext) -> None:
        """The stage has ended (its outcome is being acted on).

        Parameters
        ----------
        ctx : RunContext
            The run.
        """
        ...


class StageBase:
    """A stage with nothing to undo when it ends (the :class:`Stage` protocol's ``exit``)."""

    def exit(self, ctx: RunContext) -> None:
        """Nothing to undo.

        Parameters
        ----------
        ctx : RunContext
            The run.
        """


class Tare(StageBase):
    """Average the reading at rest and zero the F/T offsets against the rod's known weight.

    Parameters
    ----------
    tare_s : float
        How long (s).
    """

    kind: StageName = "tare"
    guarded = False

    def __init__(self, tare_s: float) -> None:
        self.tare_s = tare_s
        self._rows = array("d")  # the raw readings, flat (made an array at once at the end)

    def enter(self, ctx: RunContext, m: Measure) -> Outcome | None:
        """Start averaging.

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            The first sample.
        """
        self._rows = array("d")
        return None

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        """Add the raw reading; at the end, set the offsets and learn the torque noise.

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            This tick's sample.
        tau_s : float
            Time since the tare began (s).
        """
        rows = self.averaged(m, tau_s)
        if rows is None:
            return None
        torque = rows[:, AXIS_CHANNELS[ctx.axis_index][1]]
        ctx.torque_noise_nm = noise_from_samples(torque)
        ctx.detector.learn_noise(rest_spread_nm(torque))
        ctx.offset = tare_offset(ctx, rows, m)
        return Outcome("done", handover=True)

    def averaged(self, m: Measure, tau_s: float) -> np.ndarray | None:
        """Add the raw reading; once ``tare_s`` has passed, every reading (rows of six).

        Parameters
        ----------
        m : Measure
            This tick's sample.
        tau_s : float
            Time since the tare began (s).
        """
        self._rows.extend(m.raw_ft)
        if tau_s < self.tare_s:
            return None
        return np.frombuffer(self._rows).reshape(-1, len(m.raw_ft))


def tare_offset(ctx: RunContext, rows: np.ndarray, m: Measure) -> tuple[float, ...]:
    """The F/T offsets of readings at rest: their mean less the rod's known weight at the
    elevation of ``m`` (N, N m).

    Parameters
    ----------
    ctx : RunContext
        The run (the robot).
    rows : ndarray, shape (n, 6)
        The raw readings.
    m : Measure
        The sample the tare ended at.
    """
    expected = rod_weight_load(ctx.robot, m.angles[1])
    return tuple(float(a - e) for a, e in zip(np.mean(rows, axis=0), expected, strict=True))


class Sweep(StageBase):
    """Stage 1: a smooth ramp from the axis's reference at the sweep speed until the impact
    detector fires (``done``; the impact's time and angle are left in the context) or the
    timeout (``no_contact``).

    Parameters
    ----------
    settings : SweepSettings
        Direction, speed, ramp and timeout.
    """

    kind: StageName = "sweep"
    guarded = True

    def __init__(self, settings: SweepSettings) -> None:
        self.settings = settings
        self._origin = 0.0

    def enter(self, ctx: RunContext, m: Measure) -> Outcome | None:
        """Start from the pushing axis's reference (bumpless), the detector's rod at rest
        on the motor where it is.

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            The sample at which the sweep begins.
        """
        self._origin = ctx.reference_rad[ctx.axis_index]
        ctx.detector.reset(m.angles[ctx.axis_index])
        return None

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        """Move on; feed the detector.

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            This tick's sample.
        tau_s : float
            Time since the sweep began (s).
        """
        st, k = self.settings, ctx.axis_index
        ramp = smooth_ramp_at(tau_s, speed_rad_s=st.sweep_speed_rad_s, ramp_time_s=st.sweep_ramp_s)
        ctx.reference_rad[k] = self._origin + st.direction * ramp
        if ctx.detector.update(m.angles[k], m.torque, m.angles[1], steps=ctx.steps):
            ctx.impact_time_s = m.t
            ctx.contact_angle_rad = m.angles[k]
            return Outcome("done")
        if tau_s > st.sweep_timeout_s:
            return Outcome("no_contact", tau_s, st.sweep_timeout_s)
        return None


class Hold(StageBase):
    """Stage 2: push ``push_rad`` beyond where the motor is, hold for the estimator's
    window, confirm the contact (a static load over the window's second half, else
    ``false_impact``) and estimate the contact point (left in the context): beside the
    loop (:mod:`.background`), holding on meanwhile.

    Parameters
    ----------
    settings : HoldSettings
        The push, the contact's confirmation and the estimator.
    """

    kind: StageName = "hold"
    guarded = True

    def __init__(self, settings: HoldSettings) -> None:
        self.settings = settings
        self._from = self._to = 0.0
        self._capped = False
        self._torque, self._force = array("d"), array("d")  # the window (see Tare)
        self._angle = array("d")
        self._job: BackgroundJob[tuple[ContactEstimate, EstimateSource]] | None = None

    def enter(self, ctx: RunContext, m: Measure) -> Outcome | None:
        """Push on from the motor's angle (the reference leads it by the tracking lag).

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            The sample at which the hold begins (the impact's, after a sweep).
        """
        k = ctx.axis_index
        self._from = m.angles[k]
        self._to = m.angles[k] + self.settings.direction * self.settings.push_rad
        self._capped = False
        self._torque, self._force = array("d"), array("d")
        self._angle = array("d")
        self._job = None
        return None

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        """Push, record the window; at its end, confirm and estimate.

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            This tick's sample.
        tau_s : float
            Time since the hold began (s).
        """
        st, k = self.settings, ctx.axis_index
        if not self._capped:
            blend = smoothstep(min(tau_s / st.push_time_s, 1.0))
            ctx.reference_rad[k] = self._from + (self._to - self._from) * blend
            # A stiff contact (near the clamp): the push stops short of the limit, where the
            # motor is (the reference leads it by the tracking lag, which near the clamp is
            # worth more than the limit).
            self._capped = abs(m.force_c) > PUSH_FORCE_FRACTION * st.force_limit_n
            if self._capped:
                ctx.reference_rad[k] = m.angles[k]
        if self._job is not None:  # the window is over: the estimate is being computed
            if not self._job.due():
                return None
            ctx.estimate, ctx.estimate_source = self._job.result()
            return Outcome("done")
        self._torque.append(m.torque_c)
        self._force.append(m.force_c)
        self._angle.append(m.angles[k])
        if tau_s < ctx.robot.control.window_s:
            return None
        # Confirm the contact: the rod must bear a static load over the window's second
        # half (in the air, after a false impact, the torque is noise about zero).
        torque, force = np.frombuffer(self._torque), np.frombuffer(self._force)
        load = st.direction * float(np.mean(torque[torque.size // 2 :]))
        if load < st.release_torque_nm:
            return Outcome("false_impact", load, st.release_torque_nm)
        window = ctx.hold_window = torque, force
        ctx.hold_angle_rad = np.frombuffer(self._angle)
        tables, ts, L = ctx.config.tables, ctx.sample_time_s, ctx.robot.beam.length_m

        def estimate() -> tuple[ContactEstimate, EstimateSource]:
            est = estimate_window(tables, *window, ts, st)
            est, source = choose_estimate(est, L, st.consistency_fraction)
            return est, source

        self._job = BackgroundJob(estimate, "flexantenna-estimate")  # the hold goes on
        return None
