"""The supervisor: it runs a procedure of stages (:mod:`.procedure`) sample by sample.

Each tick it measures (tare, gravity correction), counts rest, checks the safety limits of
a guarded stage (:mod:`.safety`), hands the sample to the current stage, acts on the
stage's outcome (the next step, or a stop: a force-limit reflex, a retract
(:class:`~.retract.Retract`) or the drives switched off, by stop category,
``docs/safety.md``), runs both inner loops and logs the row.  The paper's experiment
(tare, sweep, hold, force) is the default procedure.  Built from a ``ControllerConfig``, it
sees only ``Sample``\\ s: it designs nothing and never imports the twin.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from numpy.typing import NDArray

from ..backend import AXIS_CHANNELS, Backend, Sample, coupling_torques_nm
from ..design.config import ControllerConfig
from ..design.damper_table import damper_table
from .channels import ContactChannels
from .context import Outcome, RunContext
from .estimator import ContactEstimate
from .impact import ImpactDetector, impact_detector
from .inner import DiscreteInnerLoop, drive
from .log import RunLog
from .measure import Measure, measure
from .procedure import END, Procedure, paper_procedure
from .release import Retare
from .retract import Retract
from .safety import REACTIONS, SafetyMonitor, Trip
from .settings import (
    FINAL_STATES,
    STAGES,
    Axis,
    EstimateSource,
    ExperimentSettings,
    FinalState,
    StageName,
    axis_index,
)
from .stages import Stage

__all__ = ["Supervisor"]

FloatArray = NDArray[np.float64]

MAX_HANDOVERS = 8
"""Stages that may end on one sample, handing it on (more is a procedure that loops)."""


class Supervisor:
    """The controller of one run: call :meth:`start`, then :meth:`tick` once per sample.

    Parameters
    ----------
    config : ControllerConfig
        The controller (model, tables, inner loops, sensor range, impact threshold).
    settings : ExperimentSettings
        The settings: the detector's, the safety limits, the stop's retract, and those of
        the default procedure's stages.
    axis : {"azimuth", "elevation"}
        The axis that sweeps and pushes.
    procedure : Procedure, optional
        The stages to run (default: the paper's experiment, :func:`~.procedure.paper_procedure`).
        The supervisor runs its own copy, so one procedure can serve many runs.
    """

    def __init__(
        self,
        config: ControllerConfig,
        settings: ExperimentSettings,
        *,
        axis: Axis,
        procedure: Procedure | None = None,
    ) -> None:
        if procedure is None:
            procedure = paper_procedure(settings)
        self.procedure = copy.deepcopy(procedure)
        self.config = config
        self.robot = config.robot
        self.settings = settings
        self.axis = axis
        self.k_axis = k = axis_index(axis)
        self.ts = self.robot.control.sample_time_s
        # The fast controller's dampers, tabulated now (not on the tick): only for a
        # procedure that has a force stage (a calibration's free sweeps do not).
        fast = settings.controller == "fast" and settings.active_damping
        fast = fast and any(s.stage.kind == "force" for s in self.procedure.steps)
        watched = AXIS_CHANNELS[k]  # its shear and torque: checked for stuck values

        self.ctx = RunContext(
            config=config,
            settings=settings,
            axis_index=k,
            inner=[DiscreteInnerLoop(d, self.ts) for d in config.inner],
            detector=impact_detector(self.robot, settings, k),
            safety=SafetyMonitor(settings.safety, config.sensor_range, self.ts, watched),
            dampers=damper_table(self.robot, config.inner[k].motor) if fast else None,
        )
        self._stop = Retract(settings.retract)
        # After a stop's retract has released the rod (the sensor trusted), a second tare
        # there measures the drift (reported; the stop's state stays the run's).
        self._stop_tare = Retare(settings.tare_s, settings.force_n, settings.drift_budget_pct)
        self._step = 0
        self._current: Stage = self.procedure.steps[0].stage
        self._ended = False
        self._t_stage = 0.0
        self._started = False
        self._cpr = 1
        self._prev_angles, self._prev_t = (0.0, 0.0), 0.0
        self._rest_counts: tuple[int, int] = (0, 0)
        self._sample: Sample | None = None
        self.link_lost: dict[str, str] | None = None
        """When a link was lost (``link_lost``): ``link`` (which) and ``seen`` (what, and
        during which stage or stop); None: none was."""

    # ------------------------------------------------------------- what the run found
    @property
    def stage(self) -> StageName:
        """The kind of the current stage (``done`` once the procedure has ended)."""
        return "done" if self._ended else self._current.kind

    @property
    def step_label(self) -> str:
        """The label of the current step (``retract`` during a stop; ``end`` after)."""
        if self._ended:
            return END
        if self._current is self._stop:
            return "retract"
        if self._current is self._stop_tare:
            return "retare"
        return self.procedure.steps[self._step].label

    @property
    def final_state(self) -> FinalState:
        """How the run ended (``running`` while it runs)."""
        return self.ctx.final_state

    @final_state.setter
    def final_state(self, state: FinalState) -> None:
        self.ctx.final_state = state

    @property
    def trip(self) -> Trip | None:
        """Why the run was stopped (None: it was not)."""
        return self.ctx.trip

    @property
    def log(self) -> RunLog:
        """The run's record, one row per tick."""
        return self.ctx.log

    @property
    def detector(self) -> ImpactDetector:
        """The pushing axis's impact detector."""
        return self.ctx.detector

    @property
    def safety(self) -> SafetyMonitor:
        """The safety monitor."""
        return self.ctx.safety

    @property
    def inner(self) -> list[DiscreteInnerLoop]:
        """Both axes' inner loops."""
        return self.ctx.inner

    @property
    def torque_noise_nm(self) -> float:
        """The torque noise measured in the tare (N m)."""
        return self.ctx.torque_noise_nm

    @property
    def impact_time_s(self) -> float | None:
        """When the last impact was detected (s)."""
        return self.ctx.impact_time_s

    @property
    def estimate(self) -> ContactEstimate | None:
        """The last contact estimate."""
        return self.ctx.estimate

    @property
    def hold_window(self) -> tuple[FloatArray, FloatArray] | None:
        """The last hold's torque and force (N m, N)."""
        return self.ctx.hold_window

    @property
    def channels(self) -> ContactChannels | None:
        """The last static probe's channels and fusion (None: no probe ran to its end)."""
        return self.ctx.channels

    @property
    def estimate_source(self) -> EstimateSource:
        """Which estimate stage 3 used."""
        return self.ctx.estimate_source

    @property
    def force_start_s(self) -> float | None:
        """When the last force stage began (s)."""
        return self.ctx.force_start_s

    @property
    def torque_reference_nm(self) -> float:
        """The force law's torque reference (N m)."""
        return self.ctx.torque_reference_nm

    @property
    def estimate_lever_m(self) -> float:
        """The lever arm the force law uses (m)."""
        return self.ctx.estimate_lever_m

    @property
    def retract_released(self) -> bool | None:
        """Whether the last retract ended with the rod released."""
        return self.ctx.retract_released

    # ------------------------------------------------------------------ the run
    def _angles(self, s: Sample) -> tuple[float, float]:
        k = 2 * math.pi / self._cpr
        return s.encoder_counts[0] * k, s.encoder_counts[1] * k

    def start(self, backend: Backend, first: Sample) -> None:
        """Bind to a backend's first sample and enter the procedure's first step.

        Parameters
        ----------
        backend : Backend
            The robot (its encoder resolution is read).
        first : Sample
            The sample :meth:`Backend.reset` returned.
        """
        ctx = self.ctx
        self._cpr = backend.counts_per_rev
        ctx.start_rad = self._angles(first)
        self._prev_angles, self._prev_t = ctx.start_rad, first.time_s
        self._rest_counts = first.encoder_counts
        self._started = True
        ctx.reference_rad = list(ctx.start_rad)
        ctx.prev_angle_rad = ctx.start_rad[self.k_axis]
        ctx.detector.reset(ctx.start_rad[self.k_axis])
        for loop in ctx.inner:
            loop.reset()
        self._sample = first
        m = measure(first, ctx.start_rad, ctx.offset, self.k_axis, self.robot)
        self._t_stage = first.time_s
        self._act(self._current.enter(ctx, m), m)

    def _leave(self, t: float) -> None:
        """The current stage ends at ``t`` (a force stage's end is noted)."""
        if self._current.kind == "force":
            self.ctx.force_end_s = t
        self._current.exit(self.ctx)

    def _enter_step(self, index: int, m: Measure) -> Outcome | None:
        self._leave(m.t)
        self._step, self._current, self._t_stage = index, self.procedure.steps[index].stage, m.t
        return self._current.enter(self.ctx, m)

    def _end(self, state: FinalState) -> None:
        self._leave(self._sample.time_s if self._sample is not None else 0.0)
        if self.ctx.final_state == "running":
            self.ctx.final_state = state
        self._ended = True

    def _begin_stop(self, state: FinalState, m: Measure) -> None:
        """Stop the run from any stage: the retract, as the trip's reaction says."""
        ctx = self.ctx
        ctx.final_state = state
        self._leave(m.t)
        self._current, self._t_stage = self._stop, m.t
        self._stop.enter(ctx, m)

    def _act(self, outcome: Outcome | None, m: Measure) -> None:
        """Act on a stage's outcome: the next step, a stop, or the end."""
        for _ in range(MAX_HANDOVERS):
            if outcome is None or self._ended:
                return
            ctx = self.ctx
            if self._current is self._stop:  # the stop's retract is over
                trip = ctx.trip
                trusted = trip is not None and trip.reaction == "retract"
                if trusted and ctx.retract_released and self.settings.release_at_end:
                    self._current, self._t_stage = self._stop_tare, m.t
                    outcome = self._stop_tare.enter(ctx, m)
                    continue
                self._end(ctx.final_state)
                return
            if self._current is self._stop_tare:  # the drift measured: the run is over
                self._end(ctx.final_state)
                return
            step = self.procedure.steps[self._step]
            target = step.next.get(outcome.name)
            if target is None and outcome.name == "done":
                nxt = self._step + 1
                target = self.procedure.steps[nxt].label if nxt < len(self.procedure.steps) else END
            if target == END:
                name = outcome.name
                final = name if name in FINAL_STATES and name != "running" else "completed"
                self._end(final)
                return
            if target is not None:
                handover = outcome.handover
                if handover and self._sample is not None:  # measured again: the tare may
                    m = measure(self._sample, m.angles, ctx.offset, self.k_axis, self.robot)
                outcome = self._enter_step(self.procedure.index(target), m)
                if outcome is None and handover:
                    outcome = self._current.tick(ctx, m, 0.0)
                continue
            # An outcome the procedure does not route: a stop.
            if outcome.name not in FINAL_STATES:
                raise RuntimeError(
                    f"Supervisor: step {step.label!r} ended {outcome.name!r}, which procedure "
                    f"{self.procedure.name!r} does not route and is no final state"
                )
            state: FinalState = outcome.name
            if self._current.kind == "retract":  # a retract that failed: no second one
                ctx.trip = Trip(state, "retract", ctx.sample_index, m.t, *outcome.stopped_at)
                self._end(state)
                return
            if ctx.trip is None:
                reaction = REACTIONS.get(state, "retract")
                ctx.trip = Trip(state, reaction, ctx.sample_index, m.t, *outcome.stopped_at)
            self._begin_stop(state, m)
            return
        raise RuntimeError(
            f"Supervisor: procedure {self.procedure.name!r} handed one sample on "
            f"{MAX_HANDOVERS} times (a loop of steps that end at once)"
        )

    def tick(self, s: Sample) -> tuple[float, float]:
        """One controller step: a sample in, the two motor voltages out.

        Parameters
        ----------
        s : Sample
            The backend's newest sample.
        """
        if not self._started:
            raise RuntimeError("Supervisor.tick: call start() first")
        ctx, k = self.ctx, self.k_axis
        angles = self._angles(s)
        self._sample = s
        m = measure(s, angles, ctx.offset, k, self.robot)
        tau = m.t - self._t_stage
        ctx.sample_index += 1
        dt = max(m.t - self._prev_t, self.ts)  # a late tick: its samples lost in between
        speed = max(abs(a - b) for a, b in zip(angles, self._prev_angles, strict=True)) / dt
        self._prev_angles, self._prev_t = angles, m.t
        ctx.steps = max(1, round(dt / self.ts))
        counts = s.encoder_counts  # at rest: within one count of where it stopped
        if max(abs(a - b) for a, b in zip(counts, self._rest_counts, strict=True)) <= 1:
            ctx.rest_samples += 1
        else:
            ctx.rest_samples, self._rest_counts = 0, counts
        stage = self._current
        if not self._ended and stage.guarded:
            residual = ctx.detector.residual_nm if stage.kind == "sweep" else None
            trip = ctx.safety.check(
                ctx.sample_index, m.t, s.ft, m.torque_c, m.force_c,
                angles[k] - ctx.start_rad[k], speed, residual,
            )  # fmt: skip
            if trip is not None:
                ctx.trip = trip
                self._begin_stop(trip.state, m)
                tau = 0.0  # the retract starts now, whatever the last stage's clock said
        elif not self._ended:
            ctx.safety.observe(m.t, s.ft)
        if not self._ended:
            self._act(self._current.tick(ctx, m, tau), m)
        ctx.prev_angle_rad = angles[k]
        return self._drive_and_log(m)

    def lose_link(self, link: str, why: str, *, stopped: bool = False) -> None:
        """A link to the robot was lost: the run ends ``link_lost`` now.

        Parameters
        ----------
        link : str
            Which link (``plant``, ``sensor``, ``motors``).
        why : str
            What was seen (one line, for the summary).
        stopped : bool
            The run already stopped on its own (the safety layer's stop on the encoders
            after a silent sensor): its trip stays as it was, the final state names the
            cause.  False: the run is cut off here, its drives off (the robot's watchdog
            zeroes them where the command cannot reach it).
        """
        ctx = self.ctx
        before = ctx.trip.state if ctx.trip is not None else f"stage {self.step_label}"
        self.link_lost = {"link": link, "seen": f"{why}, during {before}"}
        if not stopped:
            t = self._sample.time_s if self._sample is not None else 0.0
            ctx.trip = Trip("link_lost", "power_off", ctx.sample_index, t, math.nan, math.nan)
            if not self._ended:
                self._leave(t)
                self._ended = True
        ctx.final_state = "link_lost"

    def _drive_and_log(self, m: Measure) -> tuple[float, float]:
        """Both inner loops, each compensating its own measured coupling torque; the
        stop's overrides; the log's row."""
        ctx, k = self.ctx, self.k_axis
        trip = ctx.trip
        tq = coupling_torques_nm(m.ft)
        if (trip is not None and trip.reaction != "retract") or ctx.sensor_distrusted:
            tq = (0.0, 0.0)  # the force sensor is not to be trusted: no feed-forward from it
        volts = drive(ctx.inner, ctx.reference_rad, m.angles, tq, ctx.command, k)
        if trip is not None and trip.reaction == "power_off":
            volts = (0.0, 0.0)  # category 0: the drives off at once
        elif self._stop.reflex:  # full reverse on the pushing axis, bypassing its loop
            reverse = -self.settings.direction * ctx.inner[k].v_sat
            volts = (reverse, volts[1]) if k == 0 else (volts[0], reverse)
        kind = self.stage
        det = ctx.detector
        ctx.log.add(
            time_s=m.t,
            stage=float(STAGES.index(kind)),
            reference_rad=ctx.reference_rad[k],
            angle_rad=m.angles[k],
            torque_measured_nm=m.torque_c,
            torque_predicted_nm=det.predicted_nm if kind in ("tare", "sweep") else math.nan,
            residual_rate_nm_s=det.rate_nm_s,
            residual_nm=det.residual_nm if kind == "sweep" else math.nan,
            force_measured_n=m.force_c,
            torque_reference_nm=ctx.torque_reference_nm,
            voltage_azimuth_v=volts[0],
            voltage_elevation_v=volts[1],
        )
        return volts
