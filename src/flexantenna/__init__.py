"""flexantenna: force control of flexible-link haptic antennas.

Implements Haro-Olmo, Merida-Calvo, Feliu-Talegon, Feliu-Batlle, "Force Control of a Haptic
Flexible-Link Antenna Based on a Lumped-Mass Model", Biomimetics 2024, 9, 414.

The main entry points, in the order of the data flow::

    import flexantenna as fa

    params = fa.SystemParams()                        # or fa.load_params("robot.toml")
    fit = fa.fit_layout(3)                            # the lumped-mass model (Sec. 4)
    plant = fa.contact_transfer(params, 0.9)          # G(s) at lc = 0.9 (Sec. 5)
    pi = fa.design_force_pi(plant.alpha_rad_s, plant.beta_rad_s, plant.ka_nm_per_rad,
                            eps_s=params.control.inner_time_constant_s,
                            pole_rad_s=params.control.outer_pole_rad_s)
    result = fa.run_scenario(params, fa.Scenario(contact_nd=0.9),
                             settings=fa.ExperimentSettings(force_n=0.15))
    print(result.metrics.force_error_pct)

Importing flexantenna is light and never changes matplotlib's backend: each name below is
imported from its module the first time it is used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ._version import __version__
    from .backend import Backend, Sample
    from .beam import BeamMesh, LumpedBeam, exact_frequencies, fit_layout
    from .control import ExperimentSettings, Supervisor, calibrate_threshold, run_on_backend
    from .design import ControllerConfig, DesignTables, design_force_pi, design_inner_loop
    from .errors import UserError
    from .experiments import RunMetrics, RunResult, Scenario, calibrated_params, run_scenario
    from .experiments.campaign import load_campaign, run_campaign
    from .linear import contact_transfer
    from .params import RobotParams, SystemParams, load_params, save_params
    from .reports import reproduce, write_run
    from .twin import Cylinder, DigitalTwin, place_cylinder

_LAZY = {
    "Backend": ".backend",
    "BeamMesh": ".beam",
    "ControllerConfig": ".design",
    "Cylinder": ".twin",
    "DesignTables": ".design",
    "DigitalTwin": ".twin",
    "ExperimentSettings": ".control",
    "LumpedBeam": ".beam",
    "RobotParams": ".params",
    "RunMetrics": ".experiments",
    "RunResult": ".experiments",
    "Sample": ".backend",
    "Scenario": ".experiments",
    "Supervisor": ".control",
    "SystemParams": ".params",
    "UserError": ".errors",
    "calibrate_threshold": ".control",
    "calibrated_params": ".experiments",
    "contact_transfer": ".linear",
    "design_force_pi": ".design",
    "design_inner_loop": ".design",
    "exact_frequencies": ".beam",
    "fit_layout": ".beam",
    "load_campaign": ".experiments.campaign",
    "load_params": ".params",
    "place_cylinder": ".twin",
    "reproduce": ".reports",
    "run_campaign": ".experiments.campaign",
    "run_on_backend": ".control",
    "run_scenario": ".experiments",
    "save_params": ".params",
    "write_run": ".reports",
    "__version__": "._version",
}
"""Public name -> the module (relative to this package) that defines it."""

__all__ = [
    "Backend",
    "BeamMesh",
    "ControllerConfig",
    "Cylinder",
    "DesignTables",
    "DigitalTwin",
    "ExperimentSettings",
    "LumpedBeam",
    "RobotParams",
    "RunMetrics",
    "RunResult",
    "Sample",
    "Scenario",
    "Supervisor",
    "SystemParams",
    "UserError",
    "__version__",
    "calibrate_threshold",
    "calibrated_params",
    "contact_transfer",
    "design_force_pi",
    "design_inner_loop",
    "exact_frequencies",
    "fit_layout",
    "load_campaign",
    "load_params",
    "place_cylinder",
    "reproduce",
    "run_campaign",
    "run_on_backend",
    "run_scenario",
    "save_params",
    "write_run",
]


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'flexantenna' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
