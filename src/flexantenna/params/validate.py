"""Checks shared by every parameter dataclass, and the generic dict <-> dataclass mapping.

Each check raises :class:`ParameterError` naming the owner, the field and the value.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, TypeVar

from ..errors import UserError

__all__ = [
    "ParameterError",
    "build_dataclass",
    "dataclass_to_dict",
    "finite",
    "negative",
    "nonnegative",
    "positive",
]

T = TypeVar("T")


class ParameterError(UserError):
    """A parameter value, or a parameter file, is invalid."""


def finite(owner: str, name: str, value: Any) -> float:
    """``value`` as a float; refuse a non-number (bool included) or a non-finite one.

    Parameters
    ----------
    owner : str
        The class or section the value belongs to (for the message).
    name : str
        The field's name (for the message).
    value : Any
        The value to check.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{owner}: {name}={value!r} must be a number")
    if not math.isfinite(value):
        raise ParameterError(f"{owner}: {name}={value!r} must be finite")
    return float(value)


def positive(owner: str, name: str, value: Any) -> None:
    """Refuse anything but a finite number > 0.

    Parameters
    ----------
    owner : str
        The class or section (for the message).
    name : str
        The field (for the message).
    value : Any
        The value to check.
    """
    if finite(owner, name, value) <= 0:
        raise ParameterError(f"{owner}: {name}={value!r} must be > 0")


def nonnegative(owner: str, name: str, value: Any) -> None:
    """Refuse anything but a finite number >= 0.

    Parameters
    ----------
    owner : str
        The class or section (for the message).
    name : str
        The field (for the message).
    value : Any
        The value to check.
    """
    if finite(owner, name, value) < 0:
        raise ParameterError(f"{owner}: {name}={value!r} must be >= 0")


def negative(owner: str, name: str, value: Any) -> None:
    """Refuse anything but a finite number < 0.

    Parameters
    ----------
    owner : str
        The class or section (for the message).
    name : str
        The field (for the message).
    value : Any
        The value to check.
    """
    if finite(owner, name, value) >= 0:
        raise ParameterError(f"{owner}: {name}={value!r} must be < 0 (a stable pole)")


def build_dataclass(cls: type[T], data: Any, where: str) -> T:
    """Build the frozen dataclass ``cls`` from a nested dict, refusing unknown keys.

    Missing keys take the class's defaults; nested dataclass fields are built from nested
    tables, tuple fields from lists.

    Parameters
    ----------
    cls : type
        A dataclass whose fields all have defaults.
    data : Any
        The nested dict (as read from TOML).
    where : str
        Where ``data`` came from (a file and section), for the message.
    """
    if not isinstance(data, dict):
        raise ParameterError(f"{where}: expected a table, got {data!r}")
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - fields)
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
            kwargs[name] = build_dataclass(type(default), value, f"{where}[{name}]")
        elif isinstance(default, tuple):
            if not isinstance(value, list):
                raise ParameterError(f"{where}: {name}={value!r} must be a list")
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except UserError as exc:  # a value out of range: say in which file and section
        raise ParameterError(f"{where}: {exc}") from exc


def dataclass_to_dict(obj: Any) -> Any:
    """The nested dict (tuples as lists) that :func:`build_dataclass` reads back to ``obj``;
    a field that is None is left out (absent keys take their default, None)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: dataclass_to_dict(getattr(obj, f.name))
            for f in dataclasses.fields(obj)
            if getattr(obj, f.name) is not None
        }
    if isinstance(obj, tuple):
        return [dataclass_to_dict(v) for v in obj]
    return obj
