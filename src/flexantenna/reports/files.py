"""Saving figures: each through a temporary file and a rename, and closed, in one place."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

from ..files import write_atomic

__all__ = ["FIGURE_DPI", "save_figures"]

FIGURE_DPI = 110
"""Resolution of every figure written (dots per inch)."""


def save_figures(
    figures: Mapping[str, Figure], out_dir: str | Path, *, dpi: int = FIGURE_DPI
) -> list[str]:
    """Save each figure as ``out_dir/name`` (PNG) and close it; return the names.

    Parameters
    ----------
    figures : mapping of str to Figure
        File name -> figure.
    out_dir : str or Path
        The directory (created).
    dpi : int
        Resolution.
    """
    import io

    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, fig in figures.items():
        buf = io.BytesIO()
        fig.savefig(buf, dpi=dpi, format="png")
        plt.close(fig)
        write_atomic(out / name, buf.getvalue())
    return list(figures)
