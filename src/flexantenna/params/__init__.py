"""Parameters: frozen, validated dataclasses in SI units; TOML load and save.

:class:`RobotParams` is the robot as its controller knows it; :class:`SystemParams` adds the
digital twin's own parameters (:class:`TwinParams`).
"""

from .robot import BeamParams, ControlParams, LumpedLayout, MotorParams, RobotParams
from .system import SystemParams
from .toml_io import load_params, params_from_dict, params_to_dict, read_toml, save_params
from .twin import ContactParams, FrictionParams, RodParams, SensorParams, TwinParams
from .validate import ParameterError

__all__ = [
    "BeamParams",
    "ContactParams",
    "ControlParams",
    "FrictionParams",
    "LumpedLayout",
    "MotorParams",
    "ParameterError",
    "RobotParams",
    "RodParams",
    "SensorParams",
    "SystemParams",
    "TwinParams",
    "load_params",
    "params_from_dict",
    "params_to_dict",
    "read_toml",
    "save_params",
]
