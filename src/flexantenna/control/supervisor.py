"""The three-stage supervisor (Sec. 6, 7.2).

Stages: ``tare`` (at rest: zero the F/T offsets), ``sweep`` (stage 1: programmed motion
until the impact detector fires), ``hold`` (stage 2: push on a little, hold for the
window, confirm the contact, estimate the contact point), ``force`` (stage 3: the force law
of :mod:`.laws`, the paper's PI or the fast controller, towards ``Gamma* = F* l_c``), then
``done``.  Every sample of stages 1-3 goes through
the safety layer (:mod:`.safety`); a stop is a force-limit reflex, a ``retract``
(:mod:`.retract`) or the drives switched off, by stop category (``docs/safety.md``); the
loop that runs it is :mod:`.loop`.  Built from a ``ControllerConfig``, it sees only
``Sample``s: it designs nothing and never imports the twin.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..backend import AXIS_CHANNELS, Backend, Sample, coupling_torques_nm
from ..design.config import ControllerConfig
from ..design.damper_table import damper_table
from ..design.inner_loop import smooth_ramp
from .cusum import noise_from_samples
from .estimator import ContactEstimate, choose_estimate, estimate_window
from .force import ForceCommand, stage3_verdict
from .impact import impact_detector
from .inner import DiscreteInnerLoop, drive
from .laws import FastForce, PaperForce, force_law
from .log import RunLog
from .measure import Measure, measure, rod_weight_load
from .procedure import (
    COAST_MAX_S,
    CONTACT_LOST_GRACE_S,
    MAX_CONTACT_FRACTION,
    PUSH_FORCE_FRACTION,
    REFLEX_CLEAR_SAMPLES,
    REFLEX_MAX_S,
    REFLEX_RELEASE,
    TARGET_CHECK_S,
)
from .retract import REST_SAMPLES, RetractPlan, smoothstep
from .safety import REACTIONS, SafetyMonitor, Trip
from .settings import (
    STAGES,
    AxisName,
    EstimateSource,
    ExperimentSettings,
    FinalState,
    SettingsError,
    Stage,
    axis_index,
)

__all__ = ["Supervisor"]

FloatArray = NDArray[np.float64]


class Supervisor:
    """The controller of one experiment: call :meth:`tick` once per sample.

    Parameters
    ----------
    config : ControllerConfig
        The controller (model, tables, inner loops, sensor range, impact threshold).
    settings : ExperimentSettings
        The procedure.
    axis : {"azimuth", "elevation"}
        The axis that sweeps and pushes.
    estimate_scale : float
        Fault injection: stage 3 uses the contact estimate times this (1: as estimated).
    """

    def __init__(
        self,
        config: ControllerConfig,
        settings: ExperimentSettings,
        *,
        axis: AxisName,
        estimate_scale: float = 1.0,
    ) -> None:
        if type(estimate_scale) not in (int, float) or not 0 < estimate_scale < math.inf:
            raise SettingsError(f"Supervisor: estimate_scale={estimate_scale!r} must be > 0")
        self._estimate_scale = float(estimate_scale)
        self.config = config
        self.robot = config.robot
        self.settings = settings
        self.axis = axis
        self.k_axis = axis_index(axis)
        self.ts = self.robot.control.sample_time_s
        self.inner = [DiscreteInnerLoop(d, self.ts) for d in config.inner]
        self.detector = impact_detector(self.robot, settings, self.k_axis)
        fast = settings.controller == "fast" and settings.active_damping  # tabulated now
        self._dampers = damper_table(self.robot, config.inner[self.k_axis].motor) if fast else None
        self.torque_noise_nm = 0.0
        watched = AXIS_CHANNELS[self.k_axis]  # its shear and torque: checked for stuck values
        self.safety = SafetyMonitor(settings, config.sensor_range, self.ts, watched)
        self.trip: Trip | None = None
        self._sample = -1
        self._prev_angles, self._prev_t, self._steps = (0.0, 0.0), 0.0, 1
        self.stage: Stage = "tare"
        self.final_state: FinalState = "running"
        self.log = RunLog()
        self.impact_time_s: float | None = None
        self.estimate: ContactEstimate | None = None
        self.hold_window: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self.estimate_source: EstimateSource = "none"
        self.force_start_s: float | None = None
        self.torque_reference_nm = 0.0
        self._t_stage = 0.0
        self._tare: list[tuple[float, ...]] = []
        self._offset: tuple[float, ...] = (0.0,) * 6
        self._start: tuple[float, float] = (0.0, 0.0)
        self._started = False
        self._ref = [0.0, 0.0]
        self._window_t: list[float] = []
        self._window_f: list[float] = []
        self._law: PaperForce | FastForce | None = None
        self._cmd = ForceCommand(0.0)  # the force law's last command (its motion, voltage)
        self._lost = 0
        self._plan: RetractPlan | None = None
        self._reflex = False
        self._push_capped = False
        self._recent: deque[float] = deque(maxlen=max(1, round(TARGET_CHECK_S / self.ts)))
        self._recent_f: deque[float] = deque(maxlen=self._recent.maxlen)
        self.estimate_lever_m = math.nan
        self._reflex_ok = 0
        self._reflex_from = 0.0
        self._prev_angle = 0.0
        self._contact_angle: float | None = None
        self._rest = 0
        self._rest_counts: tuple[int, int] = (0, 0)
        self.retract_released: bool | None = None
        self._hold_from = 0.0
        self._hold_target = 0.0
        self._cpr = 1
        self._stages: dict[Stage, Callable[[Measure, float], None]] = {
            "sweep": self._sweep,
            "hold": self._hold,
            "force": self._force,
            "retract": self._retracting,
        }

    # ------------------------------------------------------------------ measurement
    def _angles(self, s: Sample) -> tuple[float, float]:
        k = 2 * math.pi / self._cpr
        return s.encoder_counts[0] * k, s.encoder_counts[1] * k

    def _measure(self, s: Sample) -> Measure:
        """Tare the reading; the axis's torque, and torque and force without the rod's weight."""
        return measure(s, self._angles(s), self._offset, self.k_axis, self.robot)

    def start(self, backend: Backend, first: Sample) -> None:
        """Bind to a backend's first sample.

        Parameters
        ----------
        backend : Backend
            The robot (its encoder resolution is read).
        first : Sample
            The sample :meth:`Backend.reset` returned.
        """
        self._cpr = backend.counts_per_rev
        self._start = self._angles(first)
        self._prev_angles, self._prev_t = self._start, first.time_s
        self._rest_counts = first.encoder_counts
        self._started = True
        self._ref = list(self._start)
        self._prev_angle = self._start[self.k_axis]
        self.detector.reset(self._start[self.k_axis])
        for loop in self.inner:
            loop.reset()

    def _enter(self, stage: Stage, t: float) -> None:
        self.stage = stage
        self._t_stage = t
        if stage == "retract":  # bumpless: the retract resets the loop where the motor is
            self._cmd = ForceCommand(0.0)

    def _retract(
        self, reason: FinalState, m: Measure, value: float = math.nan, limit: float = math.nan
    ) -> None:
        """Stop the experiment: a bumpless, smooth retract from where the motor is.

        A stop the safety monitor did not call (no contact, contact lost, a failed
        estimate) is recorded as a trip too, with what was read and its limit.
        """
        if self.stage in ("retract", "done"):
            return
        if self.trip is None:
            self.trip = Trip(
                reason, REACTIONS.get(reason, "retract"), self._sample, m.t, value, limit
            )
        self.final_state = reason
        self._enter("retract", m.t)
        if reason == "force_limit":
            # A reflex first: full reverse voltage until the load is off (then the retract).
            self._reflex_from = m.angles[self.k_axis]
            self._reflex = True
        else:
            self._plan_retract(m)

    def _plan_retract(self, m: Measure) -> None:
        """Start the smooth retract from where the motor is and how fast it moves."""
        k = self.k_axis
        speed = (m.angles[k] - self._prev_angle) / self.ts
        self._plan = RetractPlan.begin(self.settings, m.angles[k], speed, self._contact_angle)
        # The loop's state is set to rest there, whatever it was doing (saturated included).
        self.inner[k].hold(m.angles[k])
        self._t_stage = m.t

    # ------------------------------------------------------------------- the stages
    def _tare_step(self, s: Sample, m: Measure, tau: float) -> float:
        """Average the reading at rest; at the end, set the offsets and start the sweep."""
        self._tare.append(s.ft)
        if tau < self.settings.tare_s:
            return tau
        tare = np.asarray(self._tare)
        self.detector.learn_noise(tare[:, AXIS_CHANNELS[self.k_axis][1]])
        self.torque_noise_nm = noise_from_samples(tare[:, AXIS_CHANNELS[self.k_axis][1]])
        mean = np.mean(tare, axis=0)
        expected = rod_weight_load(self.robot, m.angles[1])
        self._offset = tuple(float(a - e) for a, e in zip(mean, expected, strict=True))
        self._enter("sweep", m.t)
        return 0.0

    def _sweep(self, m: Measure, tau: float) -> None:
        """Stage 1: the programmed motion, until the detector fires (or the timeout)."""
        st, k = self.settings, self.k_axis
        ramp = smooth_ramp(tau, speed_rad_s=st.sweep_speed_rad_s, ramp_time_s=st.sweep_ramp_s)
        self._ref[k] = self._start[k] + st.direction * float(ramp)
        if self.detector.update(m.angles[k], m.torque, m.angles[1], steps=self._steps):
            self.impact_time_s = m.t
            self._contact_angle = m.angles[k]
            # Push on from the angle at which contact was detected (Sec. 6): the
            # reference leads the motor by the tracking lag, the measurement does not.
            self._hold_from = m.angles[k]
            self._hold_target = m.angles[k] + st.direction * st.push_rad
            self._enter("hold", m.t)
        elif tau > st.sweep_timeout_s:
            self._retract("no_contact", m, tau, st.sweep_timeout_s)

    def _hold(self, m: Measure, tau: float) -> None:
        """Stage 2: push on, record the window, then estimate and start stage 3."""
        st = self.settings
        k = self.k_axis
        if not self._push_capped:
            blend = smoothstep(min(tau / st.push_time_s, 1.0))
            self._ref[k] = self._hold_from + (self._hold_target - self._hold_from) * blend
            # A stiff contact (near the clamp): the push stops short of the limit, where the
            # motor is (the reference leads it by the tracking lag, which near the clamp is
            # worth more than the limit: 0.75 N grew to 1.57 N at lc = 0.1).
            self._push_capped = abs(m.force_c) > PUSH_FORCE_FRACTION * st.force_limit_n
            if self._push_capped:
                self._ref[k] = m.angles[k]
        self._window_t.append(m.torque_c)
        self._window_f.append(m.force_c)
        if tau < self.robot.control.window_s:
            return
        # Confirm the contact before pushing with force control: the rod must bear a static
        # load over the window's second half (in the air, after a false impact, the
        # torque is noise about zero).
        half = self._window_t[len(self._window_t) // 2 :]
        load = st.direction * float(np.mean(half))
        if load < st.release_torque_nm:
            self._retract("false_impact", m, load, st.release_torque_nm)
            return
        window = self.hold_window = np.asarray(self._window_t), np.asarray(self._window_f)
        est = estimate_window(self.config.tables, *window, self.ts, st)
        L = self.robot.beam.length_m
        est, self.estimate_source = choose_estimate(est, L, st.consistency_fraction)
        if self._estimate_scale != 1.0:
            est = dataclasses.replace(est, contact_m=est.contact_m * self._estimate_scale)
        self.estimate = est
        self._start_force(m, est)

    def _start_force(self, m: Measure, est: ContactEstimate) -> None:
        """Stage 2 ends: schedule the gains on the estimate and start the force loop."""
        k, L = self.k_axis, self.robot.beam.length_m
        lc_m = est.contact_m
        if not (math.isfinite(lc_m) and 0 < lc_m <= L * MAX_CONTACT_FRACTION):
            self._retract("estimation_failed", m, lc_m, L * MAX_CONTACT_FRACTION)
            return
        lc_nd = min(lc_m / L, 1.0)
        theta_e = m.angles[k] if k == 1 else 0.0
        self.torque_reference_nm = target = self.settings.direction * self.settings.force_n * lc_m
        self._law = force_law(
            self.config, self.settings, k, (lc_nd, theta_e), target, est.frequency_hz,
            self._window_t, self._dampers, self.torque_noise_nm,
        )  # fmt: skip
        self.estimate_lever_m = lc_m
        self._hold_from = self._ref[k]
        self.force_start_s = m.t
        self._enter("force", m.t)

    def _force(self, m: Measure, tau: float) -> None:
        """Stage 3: the force law (``settings.controller``) for ``force_s``; watch for a lost
        contact, a drifted lever arm and, at the end, the target."""
        st = self.settings
        law = self._law
        if law is None:  # pragma: no cover - _start_force sets it before entering stage 3
            raise RuntimeError("Supervisor: stage 3 without a force loop")
        self._cmd = law.update(m.torque_c, tau, self.inner[self.k_axis].saturated)
        self._ref[self.k_axis] = self._hold_from + self._cmd.offset_rad
        self.torque_reference_nm = law.reference_nm
        low = st.direction * m.torque_c < st.contact_lost_fraction * abs(self.torque_reference_nm)
        if low and tau > CONTACT_LOST_GRACE_S:
            self._lost += 1
            if self._lost >= st.contact_lost_samples:
                limit = st.contact_lost_fraction * abs(self.torque_reference_nm)
                self._retract("contact_lost", m, st.direction * m.torque_c, limit)
                return
        else:
            self._lost = 0
        self._recent.append(m.torque_c)
        self._recent_f.append(m.force_c)
        verdict = stage3_verdict(
            st, tau, self._recent, self._recent_f, law.mean_reference_nm,
            self.estimate_lever_m, self.robot.beam.length_m,
            law.mean_reference_force_n(self.estimate_lever_m),
        )  # fmt: skip
        if verdict is not None:
            self._retract(verdict[0], m, verdict[1], verdict[2])
            return
        if tau >= st.force_s:
            self.final_state = "completed"
            self._enter("done", m.t)

    def _retracting(self, m: Measure, tau: float) -> None:
        """The retract (:class:`~.retract.RetractPlan`) until the motors rest and the rod is
        released; with the force sensor in doubt (a category-1 stop) only the encoders
        decide."""
        st, k = self.settings, self.k_axis
        if self.trip is not None and self.trip.reaction == "power_off":
            if self._rest >= REST_SAMPLES or tau >= COAST_MAX_S:
                self._enter("done", m.t)
            return
        if self._reflex:
            below = (
                abs(m.force_c) < REFLEX_RELEASE * st.force_limit_n
                and abs(m.torque_c) < REFLEX_RELEASE * st.torque_limit_nm
            )
            self._reflex_ok = self._reflex_ok + 1 if below else 0
            backed = st.direction * (self._reflex_from - m.angles[k]) > st.retract_rad
            if self._reflex_ok >= REFLEX_CLEAR_SAMPLES or backed or tau > REFLEX_MAX_S:
                self._reflex = False
                self._plan_retract(m)
            return
        plan = self._plan
        if plan is None:  # pragma: no cover - _plan_retract makes one first
            raise RuntimeError("Supervisor: a retract without a plan")
        tau = m.t - self._t_stage
        self._ref[k] = plan.reference(tau, m.angles[k])
        trusted = self.trip is None or self.trip.reaction == "retract"
        released = not trusted or abs(m.torque_c) < self.settings.release_torque_nm
        verdict = plan.verdict(tau, self._rest >= REST_SAMPLES, released)
        if verdict == "again":
            self._plan = RetractPlan(
                self.settings, self._ref[k], 0.0, self.settings.retract_rad, plan.ramps + 1
            )
            self._enter("retract", m.t)
        elif verdict != "going":
            self.retract_released = released
            self._enter("done", m.t)

    # --------------------------------------------------------------------- the tick
    def tick(self, s: Sample) -> tuple[float, float]:
        """One controller step: a sample in, the two motor voltages out.

        Parameters
        ----------
        s : Sample
            The backend's newest sample.
        """
        if not self._started:
            raise RuntimeError("Supervisor.tick: call start() first")
        m = self._measure(s)
        tau = m.t - self._t_stage
        k = self.k_axis
        self._sample += 1
        dt = max(m.t - self._prev_t, self.ts)  # a late tick: its samples lost in between
        speed = max(abs(a - b) for a, b in zip(m.angles, self._prev_angles, strict=True)) / dt
        self._prev_angles, self._prev_t, self._steps = m.angles, m.t, max(1, round(dt / self.ts))
        counts = s.encoder_counts  # at rest: within one count of where it stopped
        if max(abs(a - b) for a, b in zip(counts, self._rest_counts, strict=True)) <= 1:
            self._rest += 1
        else:
            self._rest, self._rest_counts = 0, counts
        if self.stage == "tare":
            tau = self._tare_step(s, m, tau)
        elif self.stage not in ("done", "retract"):
            trip = self.safety.check(
                self._sample,
                m.t,
                s.ft,
                m.torque_c,
                m.force_c,
                m.angles[k] - self._start[k],
                speed,
                self.detector.residual_nm if self.stage == "sweep" else None,
            )
            if trip is not None:
                self.trip = trip
                if trip.reaction == "power_off":
                    # The drives off (below); the run goes on, unpowered, until the motors
                    # have come to rest, so its end is a state that can be checked.
                    self.final_state = trip.state
                    self._enter("retract", m.t)
                    tau = 0.0
                else:
                    self._retract(trip.state, m)
                    tau = 0.0  # the retract starts now, whatever the last stage's clock said
        stage_step = self._stages.get(self.stage)
        if stage_step is not None:
            stage_step(m, tau)
        self._prev_angle = m.angles[k]
        # Inner loops: both axes, each compensating its own measured coupling torque.
        tq = coupling_torques_nm(m.ft)
        if self.trip is not None and self.trip.reaction != "retract":
            tq = (0.0, 0.0)  # the force sensor is not to be trusted: no feed-forward from it
        volts = drive(self.inner, self._ref, m.angles, tq, self._cmd, k)
        if self.trip is not None and self.trip.reaction == "power_off":
            volts = (0.0, 0.0)  # category 0: the drives off at once
        elif self._reflex:  # full reverse on the pushing axis, bypassing its loop
            reverse = -self.settings.direction * self.inner[k].v_sat
            volts = (reverse, volts[1]) if k == 0 else (volts[0], reverse)
        self.log.add(
            time_s=m.t,
            stage=float(STAGES.index(self.stage)),
            reference_rad=self._ref[k],
            angle_rad=m.angles[k],
            torque_measured_nm=m.torque_c,
            torque_predicted_nm=self.detector.predicted_nm
            if self.stage in ("tare", "sweep")
            else math.nan,
            residual_rate_nm_s=self.detector.rate_nm_s,
            residual_nm=self.detector.residual_nm if self.stage == "sweep" else math.nan,
            force_measured_n=m.force_c,
            torque_reference_nm=self.torque_reference_nm,
            voltage_azimuth_v=volts[0],
            voltage_elevation_v=volts[1],
        )
        return volts
