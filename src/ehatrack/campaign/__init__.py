"""Campaigns: many independent runs of the C runtime, on all cores or a Dask cluster.

Job: declare a campaign (controllers as specs or design parameters,
trajectories, plant variations as grids and random draws, metrics —
:mod:`.definition`, read from TOML by :mod:`.files`), expand it into runs with
stable ids (:mod:`.plan`), run them in batches (:mod:`.task`) on an executor
(:mod:`.executors`: this process, local worker processes, Dask distributed),
stream one Parquet row per run (:mod:`.store`), summarise them
(:mod:`.report`) and tune design parameters against them (:mod:`.tune`).
Inputs: a campaign; outputs: ``runs.parquet`` (a pandas DataFrame) and a report.

May import: :mod:`ehatrack.experiment` and every stage below it (not
``study``, ``realtime`` or ``cli``).  pandas, pyarrow, dask and optuna are
imported inside the functions that need them.
"""

from ehatrack.campaign.definition import Campaign, ControllerEntry, Factor
from ehatrack.campaign.engine import CampaignResult, run_campaign
from ehatrack.campaign.executors import DaskExecutor, LocalExecutor, SerialExecutor, make_executor
from ehatrack.campaign.files import campaign_from_dict, load_campaign
from ehatrack.campaign.store import load_runs

__all__ = [
    "Campaign",
    "ControllerEntry",
    "Factor",
    "load_campaign",
    "campaign_from_dict",
    "run_campaign",
    "CampaignResult",
    "make_executor",
    "SerialExecutor",
    "LocalExecutor",
    "DaskExecutor",
    "load_runs",
]
