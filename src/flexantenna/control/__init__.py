"""The runtime at Ts: inner loops, impact detector, contact estimator, force loop, supervisor.

It talks only to :class:`flexantenna.backend.Backend`; it never imports the twin.
"""

from .calibrate import ThresholdCalibration, calibrate_threshold
from .estimator import ContactEstimate, estimate_contact, is_consistent, peak_frequency_hz
from .force import DiscreteForcePI
from .impact import ImpactDetector, gravity_torque_nm
from .inner import DiscreteInnerLoop
from .log import RunLog
from .loop import run_on_backend
from .safety import SafetyMonitor
from .settings import (
    AXES,
    ESTIMATE_SOURCES,
    FINAL_STATES,
    STAGES,
    AxisName,
    EstimateSource,
    ExperimentSettings,
    FinalState,
    SettingsError,
    Stage,
    axis_index,
)
from .supervisor import Supervisor

__all__ = [
    "AXES",
    "ESTIMATE_SOURCES",
    "FINAL_STATES",
    "STAGES",
    "AxisName",
    "ContactEstimate",
    "DiscreteForcePI",
    "DiscreteInnerLoop",
    "EstimateSource",
    "ExperimentSettings",
    "FinalState",
    "ImpactDetector",
    "RunLog",
    "SafetyMonitor",
    "SettingsError",
    "Stage",
    "Supervisor",
    "ThresholdCalibration",
    "axis_index",
    "calibrate_threshold",
    "estimate_contact",
    "gravity_torque_nm",
    "is_consistent",
    "peak_frequency_hz",
    "run_on_backend",
]
