"""The supervisor's record of a run: one row per tick."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["RunLog"]

FloatArray = NDArray[np.float64]


@dataclass
class RunLog:
    """Time series recorded by the supervisor, one row per tick (lists while running)."""

    columns: dict[str, list[float]] = field(default_factory=dict)

    def add(self, **values: float) -> None:
        """Append one row."""
        for k, v in values.items():
            self.columns.setdefault(k, []).append(v)

    def arrays(self) -> dict[str, FloatArray]:
        """The columns as arrays."""
        return {k: np.asarray(v, dtype=float) for k, v in self.columns.items()}
