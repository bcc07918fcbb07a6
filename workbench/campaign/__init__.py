"""Monte Carlo robustness campaigns over a study, on local cores or a Dask cluster.

The flow: :mod:`~workbench.campaign.sampling` draws sample ``i`` of seed ``S``,
:mod:`~workbench.campaign.worker` runs samples on built closed loops,
:mod:`~workbench.campaign.rows` writes and reads ``samples.csv``,
:mod:`~workbench.campaign.summary` turns rows into statistics, and
:mod:`~workbench.campaign.run` schedules, resumes, loads and re-runs campaigns.
"""

from .rows import ROW_FIELDS
from .run import MANIFEST, load_campaign, rerun_sample, run_campaign
from .sampling import Sample, draw_sample
from .summary import CampaignResult, DesignSummary, summarise
from .worker import run_samples

__all__ = [
    "MANIFEST",
    "ROW_FIELDS",
    "CampaignResult",
    "DesignSummary",
    "Sample",
    "draw_sample",
    "load_campaign",
    "rerun_sample",
    "run_campaign",
    "run_samples",
    "summarise",
]
