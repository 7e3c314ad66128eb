"""The installed version of flexantenna (``0.0.0`` when run from a bare source tree)."""

from importlib.metadata import PackageNotFoundError, version

__all__ = ["__version__"]

try:
    __version__ = version("flexantenna")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"
