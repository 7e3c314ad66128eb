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
from .twin import ContactParams, FrictionParams, RodParams, SensorParams, TwinParams

__all__ = [
    "BeamParams",
    "ContactParams",
    "ControlParams",
    "FrictionParams",
    "LumpedLayout",
    "MotorParams",
    "ParameterError",
    "RodParams",
    "SensorParams",
    "SystemParams",
    "TwinParams",
    "load_params",
    "params_from_dict",
    "params_to_dict",
    "save_params",
]
