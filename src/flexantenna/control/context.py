"""What the stages of one run share: the robot's measurements, the loops, the results.

A :class:`RunContext` is made by the :class:`~.supervisor.Supervisor` for one run and handed
to every stage's ``enter``, ``tick`` and ``exit``.  The stages read the measurement of the
tick (:class:`~.measure.Measure`), write the references of the two inner loops
(``reference_rad``) and the force law's command (``command``), and leave what they found
(the impact, the estimate) for the stages after them.  The safety monitor, the inner
loops, the impact detector and the log belong to the run, not to a stage.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..design.config import ControllerConfig
from ..design.damper_table import DamperTable
from ..params.robot import RobotParams
from .channels import ContactChannels
from .estimator import ContactEstimate
from .force import ForceCommand
from .impact import ImpactDetector
from .inner import DiscreteInnerLoop
from .log import RunLog
from .safety import SafetyMonitor, Trip
from .settings import EstimateSource, ExperimentSettings, FinalState

__all__ = ["Outcome", "RunContext"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Outcome:
    """How a stage ended.

    Attributes
    ----------
    name : str
        ``"done"`` (the stage did what it was for: the procedure goes on to its next step),
        another name the procedure routes (``Step.next``), or a :data:`~.settings.FinalState`
        that stops the run (a retract, then the end) where the procedure does not route it.
    value, limit : float
        For a stop: what was read and the limit it crossed (units of the limit).
    handover : bool
        The next stage runs on this same sample (a stage that only listened, as the tare,
        leaves the sample's command to the next).
    """

    name: str
    value: float = float("nan")
    limit: float = float("nan")
    handover: bool = False

    @property
    def stopped_at(self) -> tuple[float, float]:
        """``(value, limit)``."""
        return self.value, self.limit


@dataclass(eq=False)
class RunContext:
    """The state one run's stages share (one per run; never reused).

    Attributes
    ----------
    config : ControllerConfig
        The controller.
    settings : ExperimentSettings
        The procedure's settings as given (the stages take their own groups).
    axis_index : int
        The axis that sweeps and pushes (0 azimuth, 1 elevation).
    inner : list of DiscreteInnerLoop, length 2
        The inner loops of both axes.
    detector : ImpactDetector
        The impact detector of the pushing axis.
    safety : SafetyMonitor
        The limits every guarded stage runs inside.
    dampers : DamperTable or None
        The fast controller's damper table (made before the run).
    log : RunLog
        One row per tick.
    reference_rad : list of float, length 2
        The inner loops' references (rad); the stages write them.
    command : ForceCommand
        What the force law asks of the pushing axis's inner loop.
    start_rad : tuple of float, shape (2,)
        Both angles at the first sample (rad).
    offset : tuple of float, shape (6,)
        The tare (N, N m).
    torque_noise_nm : float
        The torque noise measured in the tare (N m).
    prev_angle_rad : float
        The pushing axis's angle at the last tick (rad).
    rest_samples : int
        Samples in a row with both motors within one count (at rest).
    sample_index : int
        The index of this tick's sample (0: the first after ``reset``).
    steps : int
        Sample times since the last tick (more than 1 after a late one).
    trip : Trip or None
        Why the run was stopped.
    final_state : FinalState
        How it ended (``running`` while it runs).
    impact_time_s, contact_angle_rad : float or None
        The last detected impact and the angle it was detected at (s, rad).
    hold_window : tuple of ndarray, shape (n,) each, or None
        The last hold's torque and force (N m, N).
    hold_angle_rad : ndarray, shape (n,), or None
        The pushing axis's angle over the last hold (rad).
    channels : ContactChannels or None
        The last static probe's channels and their fusion.
    estimate : ContactEstimate or None
        The last contact estimate (``estimate_source`` says which).
    estimate_lever_m : float
        The lever arm the force law uses (m).
    force_start_s : float or None
        When the last force stage began (s).
    torque_reference_nm : float
        The force law's torque reference (N m).
    retract_released : bool or None
        Whether the last retract ended with the rod released.
    force_end_s : float or None
        When the last force stage ended (s).
    sensor_distrusted : bool
        A retract found the sensor reading a load after backing off as far as it may: its
        torque is no longer fed forward.
    bias_drift : tuple of float, shape (6,), or None
        The F/T bias drift a tare with the rod free found at the end (N, N m).
    drift_force_error, drift_force_allowance : float
        The force stage 3 ended with, read on the shear with that drift taken out, as an
        error relative to ``F*``, and that reading's noise allowance (NaN: not measured).
    """

    config: ControllerConfig
    settings: ExperimentSettings
    axis_index: int
    inner: list[DiscreteInnerLoop]
    detector: ImpactDetector
    safety: SafetyMonitor
    dampers: DamperTable | None
    log: RunLog = field(default_factory=RunLog)
    reference_rad: list[float] = field(default_factory=lambda: [0.0, 0.0])
    command: ForceCommand = field(default_factory=lambda: ForceCommand(0.0))
    start_rad: tuple[float, float] = (0.0, 0.0)
    offset: tuple[float, ...] = (0.0,) * 6
    torque_noise_nm: float = 0.0
    prev_angle_rad: float = 0.0
    rest_samples: int = 0
    sample_index: int = -1
    steps: int = 1
    trip: Trip | None = None
    final_state: FinalState = "running"
    impact_time_s: float | None = None
    contact_angle_rad: float | None = None
    hold_window: tuple[FloatArray, FloatArray] | None = None
    hold_angle_rad: FloatArray | None = None
    channels: ContactChannels | None = None
    estimate: ContactEstimate | None = None
    estimate_source: EstimateSource = "none"
    estimate_lever_m: float = float("nan")
    force_start_s: float | None = None
    torque_reference_nm: float = 0.0
    retract_released: bool | None = None
    force_end_s: float | None = None
    sensor_distrusted: bool = False
    bias_drift: tuple[float, ...] | None = None
    drift_force_error: float = float("nan")
    drift_force_allowance: float = float("nan")

    @property
    def robot(self) -> RobotParams:
        """The robot as its controller knows it."""
        return self.config.robot

    @property
    def sample_time_s(self) -> float:
        """The control period ``Ts`` (s)."""
        return self.config.robot.control.sample_time_s
