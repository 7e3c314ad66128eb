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

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from .core import ParameterError, SystemParams

__all__ = ["load_params", "params_from_dict", "params_to_dict", "read_toml", "save_params"]


def _build(cls: type[Any], data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise ParameterError(f"{where}: expected a table, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ParameterError(
            f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
            f"known keys: {', '.join(sorted(fields))}"
        )
    kwargs: dict[str, Any] = {}
    defaults = cls()
    for name, value in data.items():
        default = getattr(defaults, name)
        if dataclasses.is_dataclass(default):
            kwargs[name] = _build(type(default), value, f"{where}[{name}]")
        elif isinstance(default, tuple):
            if not isinstance(value, list):
                raise ParameterError(f"{where}: {name}={value!r} must be a list")
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def params_from_dict(data: dict[str, Any], *, source: str = "params") -> SystemParams:
    """Build validated :class:`SystemParams` from a nested dict (as read from TOML)."""
    params: SystemParams = _build(SystemParams, data, source)
    return params


def params_to_dict(params: SystemParams) -> dict[str, Any]:
    """The nested dict that :func:`params_from_dict` reads back to ``params``."""

    def convert(obj: Any) -> Any:
        if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
            return {f.name: convert(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        if isinstance(obj, tuple):
            return [convert(v) for v in obj]
        return obj

    out: dict[str, Any] = convert(params)
    return out


def read_toml(path: str | Path, kind: str) -> dict[str, Any]:
    """Read a TOML file into a dict.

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
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML: {exc}") from exc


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
    """Write ``params`` to a TOML file that :func:`load_params` reads back exactly."""
    Path(path).write_text(tomli_w.dumps(params_to_dict(params)), encoding="utf-8")
