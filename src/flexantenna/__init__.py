"""flexantenna: force control of flexible-link haptic antennas.

Implements Haro-Olmo, Merida-Calvo, Feliu-Talegon, Feliu-Batlle, "Force Control of a Haptic
Flexible-Link Antenna Based on a Lumped-Mass Model", Biomimetics 2024, 9, 414.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("flexantenna")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = ["__version__"]
