"""Controller design: the motor inner loop, the robust PI force loop, the runtime tables."""

from .config import ControllerConfig, FTRange
from .force_pi import (
    ForcePI,
    characteristic_polynomial,
    closed_torque_loop,
    design_force_pi,
    double_root_gains,
    inner_loop_model,
    settling_time_s,
    torque_reference_nm,
)
from .inner_loop import (
    DiscreteCheck,
    InnerLoopDesign,
    VoltageCheck,
    compensate_dead_zone,
    design_inner_loop,
    discrete_check,
    required_voltage,
    smooth_ramp,
    smooth_ramp_at,
)
from .point import DesignPoint, design_point
from .robustness import (
    RobustnessSample,
    SymbolicProof,
    routh_first_column,
    sample_robustness,
    symbolic_proof,
    violating_example,
)
from .tables import ContactCandidates, DesignTables, same_design

__all__ = [
    "ContactCandidates",
    "ControllerConfig",
    "DesignPoint",
    "DesignTables",
    "DiscreteCheck",
    "FTRange",
    "ForcePI",
    "InnerLoopDesign",
    "RobustnessSample",
    "SymbolicProof",
    "VoltageCheck",
    "characteristic_polynomial",
    "closed_torque_loop",
    "compensate_dead_zone",
    "design_force_pi",
    "design_inner_loop",
    "design_point",
    "discrete_check",
    "double_root_gains",
    "inner_loop_model",
    "required_voltage",
    "routh_first_column",
    "same_design",
    "sample_robustness",
    "settling_time_s",
    "smooth_ramp",
    "smooth_ramp_at",
    "symbolic_proof",
    "torque_reference_nm",
    "violating_example",
]
