"""JSON output: what the summaries and the command line print."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["jsonable"]


def jsonable(x: Any) -> Any:
    """``x`` with every non-finite float, at any depth of dicts, lists and tuples, made None.

    JSON has no NaN or infinity; a metric that could not be computed is ``null``.
    """
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    return x
