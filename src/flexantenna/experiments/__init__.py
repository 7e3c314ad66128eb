"""Experiments on the twin: one run (scenario, settings, typed metrics), campaigns of runs,
and the paper's tables from their rows."""

from .prepare import calibrated_params, controller_config
from .results import MeasuredMetrics, RunMetrics, RunResult
from .run import run_scenario
from .scenario import Scenario, ScenarioError
from .scoring import period_mean, settling_time

__all__ = [
    "MeasuredMetrics",
    "RunMetrics",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "calibrated_params",
    "controller_config",
    "period_mean",
    "run_scenario",
    "settling_time",
]
