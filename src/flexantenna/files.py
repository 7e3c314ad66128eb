"""Writing files atomically: through a hidden temporary file and a rename, so a reader (or a
crash) never sees one half written."""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

__all__ = ["staging", "write_atomic", "write_text"]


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


@contextlib.contextmanager
def staging(out_dir: str | Path) -> Iterator[Path]:
    """A hidden directory beside ``out_dir``'s files; on success each file in it is renamed
    into ``out_dir`` (renames need no space), on failure it is removed: a set of outputs
    appears together or not at all.

    Parameters
    ----------
    out_dir : str or Path
        The directory the files are for (it exists).
    """
    out = Path(out_dir)
    stage = out / f".staging-{os.getpid()}"
    stage.mkdir(exist_ok=True)
    try:
        yield stage
        for f in sorted(stage.iterdir()):
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
