"""Parameters: frozen, validated dataclasses in SI units; TOML load and save."""

from .core import (
    BeamParams,
    ControlParams,
    LumpedLayout,
    MotorParams,
    ParameterError,
    SystemParams,
)
from .toml_io import load_params, params_from_dict, params_to_dict, save_params

__all__ = [
    "BeamParams",
    "ControlParams",
    "LumpedLayout",
    "MotorParams",
    "ParameterError",
    "SystemParams",
    "load_params",
    "params_from_dict",
    "params_to_dict",
    "save_params",
]
