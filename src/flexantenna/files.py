"""Writing files atomically: through a hidden temporary file and a rename, so a reader (or a
crash) never sees one half written."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["write_atomic", "write_text"]


def write_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a hidden temporary file and a rename.

    Parameters
    ----------
    path : str or Path
        The file.
    data : bytes
        Its content.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_text(path: str | Path, text: str) -> Path:
    """:func:`write_atomic` for UTF-8 text.

    Parameters
    ----------
    path : str or Path
        The file.
    text : str
        Its content.
    """
    return write_atomic(path, text.encode("utf-8"))
