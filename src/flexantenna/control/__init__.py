"""The runtime at Ts: inner loops, impact detector, contact estimator, force loop, supervisor.

It talks only to :class:`flexantenna.backend.Backend`; it never imports the twin.
"""

from .estimator import ContactEstimate, estimate_contact, is_consistent, peak_frequency_hz
from .force import DiscreteForcePI
from .impact import ImpactDetector, gravity_torque_nm
from .inner import DiscreteInnerLoop
from .supervisor import STAGES, ExperimentSettings, RunLog, Supervisor, run_on_backend

__all__ = [
    "STAGES",
    "ContactEstimate",
    "DiscreteForcePI",
    "DiscreteInnerLoop",
    "ExperimentSettings",
    "ImpactDetector",
    "RunLog",
    "Supervisor",
    "estimate_contact",
    "gravity_torque_nm",
    "is_consistent",
    "peak_frequency_hz",
    "run_on_backend",
]
