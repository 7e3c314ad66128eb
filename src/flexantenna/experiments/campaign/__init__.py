"""Campaigns: declarative grids of experiments on the twin (``flexantenna campaign``).

:mod:`.definition` says what a campaign is, :mod:`.loader` reads one from TOML,
:mod:`.tasks` runs one experiment or calibration, :mod:`.store` keeps the results (a
resumable Parquet dataset), :mod:`.executors` says where tasks run (this process, a local
pool, a Dask cluster), and :mod:`.runner` puts them together.
"""

from .definition import (
    SCHEMA_VERSION,
    CalibrationTask,
    Campaign,
    CampaignError,
    Experiment,
    Grid,
    experiment_seed,
)
from .executors import DaskExecutor, Executor, PoolExecutor, SerialExecutor, make_executor
from .loader import campaign_from_dict, load_campaign
from .runner import CampaignReport, run_campaign
from .store import ROW_SCHEMA, ResultStore, StoreLockedError
from .tasks import DEFINITION_COLUMNS, PLACE_COLUMNS, calibrate_task, run_experiment

__all__ = [
    "DEFINITION_COLUMNS",
    "PLACE_COLUMNS",
    "ROW_SCHEMA",
    "SCHEMA_VERSION",
    "CalibrationTask",
    "Campaign",
    "CampaignError",
    "CampaignReport",
    "DaskExecutor",
    "Executor",
    "Experiment",
    "Grid",
    "PoolExecutor",
    "ResultStore",
    "SerialExecutor",
    "StoreLockedError",
    "calibrate_task",
    "campaign_from_dict",
    "experiment_seed",
    "load_campaign",
    "make_executor",
    "run_campaign",
    "run_experiment",
]
