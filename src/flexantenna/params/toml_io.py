"""Load and save :class:`SystemParams` as TOML, refusing unknown keys.

File layout (every section and key optional; missing values take the prototype default)::

    gravity_m_s2 = 9.81
    [beam]
    length_m = 0.475
    [azimuth]       # motor 1
    [elevation]     # motor 2
    [control]
    [layout]
    masses = [0.49, 0.41, 0.10]
    positions = [0.26, 0.70, 1.0]
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from ..files import write_text
from .hardware import HardwareParams, hardware_from_dict
from .robot import RobotParams
from .system import SystemParams
from .validate import ParameterError, build_dataclass, dataclass_to_dict

__all__ = [
    "load_hardware",
    "load_params",
    "params_from_dict",
    "params_to_dict",
    "read_toml",
    "save_params",
]


def params_from_dict(data: dict[str, Any], *, source: str = "params") -> SystemParams:
    """Build validated :class:`SystemParams` from a nested dict (as read from TOML).

    Parameters
    ----------
    data : dict
        The nested dict (as read from TOML).
    source : str
        Where it came from (for messages).
    """
    if "hardware" in data:  # a rig's section: checked here, used by --hardware
        hardware_from_dict(data["hardware"], source=source)
        data = {k: v for k, v in data.items() if k != "hardware"}
    return build_dataclass(SystemParams, data, source)


def params_to_dict(params: RobotParams) -> dict[str, Any]:
    """The nested dict that :func:`params_from_dict` reads back to ``params``."""

    out: dict[str, Any] = dataclass_to_dict(params)
    return out


def read_toml(path: str | Path, kind: str) -> dict[str, Any]:
    """Read a TOML file into a dict.

    Parameters
    ----------
    path : str or Path
        The file.
    kind : str
        What it holds (for the message: 'parameter', 'campaign', ...).

    Raises
    ------
    ParameterError
        If it cannot be read (``cannot read <kind> file ...``) or is not valid TOML.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"cannot read {kind} file {str(path)!r}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ParameterError(
            f"{path}: not a TOML {kind} file (not UTF-8 text: byte {exc.start})"
        ) from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML: {exc}") from exc
    except RecursionError:  # arrays or tables nested hundreds deep
        raise ParameterError(f"{path}: not a {kind} file (its values nest too deep)") from None


def load_hardware(path: str | Path) -> HardwareParams:
    """The ``[hardware]`` section of a TOML file, its ``calibration_file`` resolved from the
    file's directory.

    Parameters
    ----------
    path : str or Path
        The file (a parameter file with a ``[hardware]`` section, or one with only it).
    """
    path = Path(path)
    data = read_toml(path, "hardware")
    if "hardware" not in data:
        raise ParameterError(f"{path}: no [hardware] section")
    hw = hardware_from_dict(data["hardware"], source=str(path), base_dir=path.parent)
    hw.check_complete(str(path))
    return hw


def load_params(path: str | Path) -> SystemParams:
    """Read :class:`SystemParams` from a TOML file.

    Raises
    ------
    ParameterError
        If the file cannot be read or parsed, has unknown keys, or holds invalid values;
        the message names the file, the key and the value.
    """
    path = Path(path)
    data = read_toml(path, "parameter")
    return params_from_dict(data, source=str(path))


def save_params(params: SystemParams, path: str | Path) -> None:
    """Write ``params`` to a TOML file that :func:`load_params` reads back exactly.

    Parameters
    ----------
    params : RobotParams
        The parameters.
    path : str or Path
        The TOML file (written atomically).
    """
    write_text(path, tomli_w.dumps(params_to_dict(params)))
