"""Experiments: scenarios and report jobs that produce results, tables and figures."""

from .model_report import FrequencyCurves, ModelCurve, frequency_curves, write_model_report

__all__ = ["FrequencyCurves", "ModelCurve", "frequency_curves", "write_model_report"]
