"""The three-stage supervisor (Sec. 6, 7.2) and the loop that runs it on a Backend.

Stages: ``tare`` (at rest: zero the F/T offsets), ``sweep`` (stage 1: programmed motion
until the impact detector fires), ``hold`` (stage 2: push on a little, hold for the
window, estimate the contact point), ``force`` (stage 3: PI force control with
``Gamma* = F* l_c``), then ``done``.  Safety limits (torque or force over a limit, the
sensor saturated or invalid, the motor beyond its range, contact lost in stage 3, no
contact in the sweep) end the run with a ``retract``: the reference ramps back, away from
the object.  This module never imports the twin: it sees only :class:`~flexantenna.backend.Sample`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..backend import Backend, Sample, coupling_torques_nm, shear_forces_n
from ..design.inner_loop import design_inner_loop, smooth_ramp
from ..design.tables import DesignTables
from ..params import SystemParams
from ..units import DEG
from .estimator import ContactEstimate, estimate_contact, is_consistent
from .force import DiscreteForcePI
from .impact import ImpactDetector, gravity_torque_nm
from .inner import DiscreteInnerLoop

__all__ = ["STAGES", "ExperimentSettings", "RunLog", "Stage", "Supervisor", "run_on_backend"]

Stage = Literal["tare", "sweep", "hold", "force", "retract", "done"]
STAGES: tuple[Stage, ...] = ("tare", "sweep", "hold", "force", "retract", "done")
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ExperimentSettings:
    """What the experiment does (the paper's procedure, Sec. 7).

    Parameters
    ----------
    axis : {"azimuth", "elevation"}
        The axis that sweeps and pushes.
    direction : {+1, -1}
        Sweep direction (towards the object).
    force_n : float
        Force target ``|F*|`` (N), > 0 pushes on the object.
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
    interpolate_fft : bool
        Interpolate the FFT peak in the estimator.
    consistency_fraction : float or None
        The frequency estimate is trusted only within this fraction of ``L`` of the static
        one (:func:`~.estimator.is_consistent`); beyond it, the static estimate is used.
        A rod that bounced off the object after the impact rings, early in the window, at
        another frequency than the pinned one, and the table then returns a point far from
        the lever arm.  0.2 is about three times the largest static error over the paper's
        grid (33 mm).  Not in the paper; None (or ``inf``, in a TOML file) gives the
        paper's procedure.
    """

    axis: Literal["azimuth", "elevation"] = "azimuth"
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
    interpolate_fft: bool = True
    consistency_fraction: float | None = 0.2

    def __post_init__(self) -> None:
        if self.axis not in ("azimuth", "elevation"):
            raise ValueError(f"{self.axis=} must be 'azimuth' or 'elevation'")
        if self.direction not in (1, -1):
            raise ValueError(f"{self.direction=} must be +1 or -1")
        for name in (
            "sweep_speed_rad_s",
            "push_time_s",
            "tare_s",
            "force_s",
            "sweep_timeout_s",
            "torque_limit_nm",
            "force_limit_n",
            "angle_limit_rad",
            "retract_s",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ExperimentSettings: {name}={v!r} must be > 0")
        if not math.isfinite(self.force_n):
            raise ValueError(f"{self.force_n=} must be finite")
        frac = self.consistency_fraction
        if frac is not None and not frac > 0:
            raise ValueError(f"ExperimentSettings: consistency_fraction={frac!r} must be > 0")


@dataclass
class RunLog:
    """Time series recorded by the supervisor, one row per tick (lists while running)."""

    columns: dict[str, list[float]] = field(default_factory=dict)

    def add(self, **values: float) -> None:
        """Append one row."""
        for k, v in values.items():
            self.columns.setdefault(k, []).append(v)

    def arrays(self) -> dict[str, FloatArray]:
        """The columns as arrays."""
        return {k: np.asarray(v, dtype=float) for k, v in self.columns.items()}


class Supervisor:
    """The controller of one experiment: call :meth:`tick` once per sample.

    Parameters
    ----------
    params : SystemParams
        The robot as the controller knows it.
    settings : ExperimentSettings
        The procedure.
    tables : DesignTables, optional
        Runtime tables (computed from ``params`` if not given).
    """

    def __init__(
        self,
        params: SystemParams,
        settings: ExperimentSettings,
        *,
        tables: DesignTables | None = None,
    ) -> None:
        self.params = params
        self.settings = settings
        self.tables = tables if tables is not None else DesignTables.compute(params)
        ts = params.control.sample_time_s
        self.ts = ts
        self.inner = [
            DiscreteInnerLoop(design_inner_loop(m, params.control), ts)
            for m in (params.azimuth, params.elevation)
        ]
        self.k_axis = 0 if settings.axis == "azimuth" else 1
        self.detector = ImpactDetector(params, with_gravity=settings.axis == "elevation")
        self.stage: Stage = "tare"
        self.final_state = "running"
        self.log = RunLog()
        self.impact_time_s: float | None = None
        self.estimate: ContactEstimate | None = None
        self.estimate_source = ""
        self.force_start_s: float | None = None
        self.torque_reference_nm = 0.0
        self._t_stage = 0.0
        self._tare: list[tuple[float, ...]] = []
        self._offset: tuple[float, ...] = (0.0,) * 6
        self._start: tuple[float, float] | None = None
        self._ref = [0.0, 0.0]
        self._window_t: list[float] = []
        self._window_f: list[float] = []
        self._force_pi: DiscreteForcePI | None = None
        self._lost = 0
        self._over = 0
        self._retract_from = 0.0
        self._hold_from = 0.0
        self._hold_target = 0.0
        self._cpr = 1
        # The sensor's range, as the DAQ configuration knows it (a reading at it is invalid).
        rng = params.twin.sensor
        self._ranges = tuple(
            r * (1 - 1e-9) for r in (*rng.range_force_n, *([rng.range_torque_nm] * 3))
        )

    # ------------------------------------------------------------------ measurement
    def _angles(self, s: Sample) -> tuple[float, float]:
        k = 2 * math.pi / self._cpr
        return s.encoder_counts[0] * k, s.encoder_counts[1] * k

    def _expected_static(self, elevation: float) -> tuple[float, ...]:
        """The F/T load of the rod at rest (its weight), in the sensor frame."""
        m, g = self.params.beam.mass_kg, self.params.gravity_m_s2
        tg = gravity_torque_nm(self.params, elevation)
        return (m * g * math.cos(elevation), 0.0, m * g * math.sin(elevation), 0.0, tg, 0.0)

    def _axis_signals(self, ft: tuple[float, ...], elevation: float) -> tuple[float, float, float]:
        """Coupling torque, and gravity-corrected torque and force of the axis (tared ``ft``)."""
        torque = coupling_torques_nm(ft)[self.k_axis]
        force = shear_forces_n(ft)[self.k_axis]
        if self.k_axis == 1:  # eq. (85)-(86): remove the rod's weight
            torque_c = torque - gravity_torque_nm(self.params, elevation)
            force_c = force - self.params.beam.mass_kg * self.params.gravity_m_s2 * math.cos(
                elevation
            )
        else:
            torque_c, force_c = torque, force
        return torque, torque_c, force_c

    # --------------------------------------------------------------------- the tick
    def start(self, backend: Backend, first: Sample) -> None:
        """Bind to a backend's first sample."""
        self._cpr = backend.counts_per_rev
        self._start = self._angles(first)
        self._ref = list(self._start)
        self.detector.reset(self._start[self.k_axis])
        for loop in self.inner:
            loop.reset()

    def _is(self, stage: Stage) -> bool:
        return self.stage == stage

    def _enter(self, stage: Stage, t: float) -> None:
        self.stage = stage
        self._t_stage = t

    def _retract(self, reason: str, t: float) -> None:
        if self.stage in ("retract", "done"):
            return
        self.final_state = reason
        self._retract_from = self._ref[self.k_axis]
        self._enter("retract", t)

    def _start_force(self, t: float, angles: tuple[float, float], k: int, sigma: int) -> None:
        """Stage 2 ends: take the estimate, schedule the gains, start the force loop."""
        st = self.settings
        assert self.estimate is not None
        lc_m = self.estimate.contact_m
        if not (math.isfinite(lc_m) and 0 < lc_m <= self.params.beam.length_m * 1.05):
            self._retract("estimation_failed", t)
        else:
            lc_nd = min(lc_m / self.params.beam.length_m, 1.0)
            pi = self.tables.gains(lc_nd, angles[k] if k == 1 else 0.0)
            self._force_pi = DiscreteForcePI(pi, self.ts)
            self.torque_reference_nm = sigma * st.force_n * lc_m
            self._hold_from = self._ref[k]
            self.force_start_s = t
            self._enter("force", t)

    def tick(self, s: Sample) -> tuple[float, float]:
        """One controller step: a sample in, the two motor voltages out."""
        assert self._start is not None, "call start() first"
        st = self.settings
        t = s.time_s
        angles = self._angles(s)
        elevation = angles[1]
        k = self.k_axis
        sigma = st.direction
        ft = tuple(v - o for v, o in zip(s.ft, self._offset, strict=True))  # tared
        torque, torque_c, force_c = self._axis_signals(ft, elevation)
        tau_stage = t - self._t_stage
        detected = False
        if self.stage == "tare":
            self._tare.append(s.ft)
            if tau_stage >= st.tare_s:
                mean = np.mean(np.asarray(self._tare), axis=0)
                expected = self._expected_static(elevation)
                self._offset = tuple(float(m - e) for m, e in zip(mean, expected, strict=True))
                self._enter("sweep", t)
                tau_stage = 0.0
        elif self.stage != "done":
            valid = all(math.isfinite(v) for v in s.ft)
            saturated = any(abs(v) >= r for v, r in zip(s.ft, self._ranges, strict=True))
            if self.stage != "retract":
                if not valid or saturated:
                    self._retract("invalid_sensor", t)
                elif abs(torque_c) > st.torque_limit_nm or abs(force_c) > st.force_limit_n:
                    self._over += 1
                    if self._over >= st.limit_samples:
                        self._retract("force_limit", t)
                else:
                    self._over = 0
                if not self._is("retract") and abs(angles[k] - self._start[k]) > st.angle_limit_rad:
                    self._retract("motor_limit", t)
        if self.stage == "sweep":
            self._ref[k] = self._start[k] + sigma * float(
                smooth_ramp(
                    tau_stage, speed_rad_s=st.sweep_speed_rad_s, ramp_time_s=st.sweep_ramp_s
                )
            )
            detected = self.detector.update(angles[k], torque, elevation)
            if detected:
                self.impact_time_s = t
                # Push on from the angle at which contact was detected (Sec. 6): the
                # reference leads the motor by the tracking lag, the measurement does not.
                self._hold_from = angles[k]
                self._hold_target = angles[k] + sigma * st.push_rad
                self._enter("hold", t)
            elif tau_stage > st.sweep_timeout_s:
                self._retract("no_contact", t)
        elif self.stage == "hold":
            x = min(tau_stage / st.push_time_s, 1.0)
            blend = 3 * x * x - 2 * x**3
            self._ref[k] = self._hold_from + (self._hold_target - self._hold_from) * blend
            self._window_t.append(torque_c)
            self._window_f.append(force_c)
            if tau_stage >= self.params.control.window_s:
                est = estimate_contact(
                    self.tables,
                    np.asarray(self._window_t),
                    np.asarray(self._window_f),
                    self.ts,
                    interpolate=st.interpolate_fft,
                )
                frac = st.consistency_fraction
                L = self.params.beam.length_m
                if not est.candidates_m:
                    self.estimate_source = "static (no frequency candidate)"
                elif frac is not None and not is_consistent(est, L, frac):
                    est = dataclasses.replace(est, contact_m=est.static_m)
                    self.estimate_source = "static (frequency inconsistent)"
                else:
                    self.estimate_source = "frequency"
                self.estimate = est
                self._start_force(t, angles, k, sigma)
        elif self.stage == "force":
            assert self._force_pi is not None
            error = self.torque_reference_nm - torque_c
            self._ref[k] = self._hold_from + self._force_pi.update(error)
            if (
                sigma * torque_c < st.contact_lost_fraction * abs(self.torque_reference_nm)
                and tau_stage > 0.2
            ):
                self._lost += 1
                if self._lost >= st.contact_lost_samples:
                    self._retract("contact_lost", t)
            else:
                self._lost = 0
            if self.stage == "force" and tau_stage >= st.force_s:
                self.final_state = "completed"
                self._enter("done", t)
        elif self.stage == "retract":
            x = min(tau_stage / st.retract_s, 1.0)
            self._ref[k] = self._retract_from - sigma * st.retract_rad * (3 * x * x - 2 * x**3)
            if x >= 1.0:
                self._enter("done", t)
        # Inner loops: both axes, each compensating its own measured coupling torque.
        tq = coupling_torques_nm(ft)
        volts = (
            self.inner[0].update(self._ref[0], angles[0], tq[0]),
            self.inner[1].update(self._ref[1], angles[1], tq[1]),
        )
        self.log.add(
            time_s=t,
            stage=float(STAGES.index(self.stage)),
            reference_rad=self._ref[k],
            angle_rad=angles[k],
            torque_measured_nm=torque_c,
            torque_predicted_nm=self.detector.predicted_nm
            if self.stage in ("tare", "sweep")
            else math.nan,
            residual_rate_nm_s=self.detector.rate_nm_s,
            force_measured_n=force_c,
            torque_reference_nm=self.torque_reference_nm,
            voltage_azimuth_v=volts[0],
            voltage_elevation_v=volts[1],
        )
        return volts


def run_on_backend(
    backend: Backend,
    supervisor: Supervisor,
    *,
    max_time_s: float,
    on_tick: Callable[[Sample], None] | None = None,
) -> Supervisor:
    """Run the supervisor on a backend until it is done or ``max_time_s`` passes."""
    sample = backend.reset()
    supervisor.start(backend, sample)
    n = round(max_time_s / backend.sample_time_s)
    for _ in range(n):
        volts = supervisor.tick(sample)
        if on_tick is not None:
            on_tick(sample)
        if supervisor.stage == "done":
            break
        sample = backend.step(*volts)
    else:
        supervisor.final_state = (
            "timeout" if supervisor.final_state == "running" else supervisor.final_state
        )
    return supervisor
