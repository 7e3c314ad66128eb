"""The runtime at Ts: inner loops, impact detector, contact estimator, force loop, the stages
and procedures, and the supervisor that runs them.

It talks only to :class:`flexantenna.backend.Backend`; it never imports the twin.
"""

from .calibrate import ThresholdCalibration, calibrate_threshold
from .context import Outcome, RunContext
from .estimator import ContactEstimate, estimate_contact, is_consistent, peak_frequency_hz
from .force import DiscreteForcePI
from .force_stage import Force
from .impact import ImpactDetector, gravity_torque_nm
from .inner import DiscreteInnerLoop
from .log import RunLog
from .loop import run_on_backend
from .procedure import END, Procedure, Step, paper_procedure, sweep_procedure
from .retract import Retract
from .safety import SafetyMonitor
from .settings import (
    AXES,
    ESTIMATE_SOURCES,
    FINAL_STATES,
    STAGES,
    Axis,
    EstimateSource,
    ExperimentSettings,
    FinalState,
    SettingsError,
    StageName,
    axis_index,
)
from .stage_settings import (
    ForceSettings,
    HoldSettings,
    RetractSettings,
    SafetySettings,
    SweepSettings,
)
from .stages import Hold, Stage, Sweep, Tare
from .supervisor import Supervisor

__all__ = [
    "AXES",
    "END",
    "ESTIMATE_SOURCES",
    "FINAL_STATES",
    "STAGES",
    "Axis",
    "ContactEstimate",
    "DiscreteForcePI",
    "DiscreteInnerLoop",
    "EstimateSource",
    "ExperimentSettings",
    "FinalState",
    "Force",
    "ForceSettings",
    "Hold",
    "HoldSettings",
    "ImpactDetector",
    "Outcome",
    "Procedure",
    "Retract",
    "RetractSettings",
    "RunContext",
    "RunLog",
    "SafetyMonitor",
    "SafetySettings",
    "SettingsError",
    "Stage",
    "StageName",
    "Step",
    "Supervisor",
    "Sweep",
    "SweepSettings",
    "Tare",
    "ThresholdCalibration",
    "axis_index",
    "calibrate_threshold",
    "estimate_contact",
    "gravity_torque_nm",
    "is_consistent",
    "paper_procedure",
    "peak_frequency_hz",
    "run_on_backend",
    "sweep_procedure",
]
