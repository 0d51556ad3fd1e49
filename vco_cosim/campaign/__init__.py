"""Campaigns: many runs of one base configuration, in local processes or on a Dask cluster.

- :mod:`vco_cosim.campaign.sweep` - sweep files (grid / list of dotted-key overrides).
- :mod:`vco_cosim.campaign.runner` - resumable execution, one row per run in results.csv.
"""

from vco_cosim.campaign.runner import CampaignStats, execute_run, run_campaign
from vco_cosim.campaign.sweep import Sweep, apply_overrides, load_sweep, run_id

__all__ = [
    "CampaignStats",
    "Sweep",
    "apply_overrides",
    "execute_run",
    "load_sweep",
    "run_campaign",
    "run_id",
]
