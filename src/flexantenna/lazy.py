"""A module loaded on its first use rather than at import.

python-control (and, through it, ``scipy.signal``, ``scipy.stats`` and ``matplotlib``) takes
most of a command's start-up, and a run on the robot needs none of it: it is used to design
and to analyse.  The design modules therefore name it through :func:`lazy_module`, which the
standard library's :class:`importlib.util.LazyLoader` implements: the import machinery finds
the module at once (a missing package fails where it is named) and executes it when an
attribute is first read.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

__all__ = ["lazy_module"]


def lazy_module(name: str) -> ModuleType:
    """The module ``name``, executed on the first attribute read (at once if already loaded)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
