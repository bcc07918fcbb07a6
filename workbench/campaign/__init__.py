"""Monte Carlo robustness campaigns over a study, on local cores or a Dask cluster.

The flow: :mod:`~workbench.campaign.sampling` draws sample ``i`` of seed ``S``,
:mod:`~workbench.campaign.shipping` carries the loops the client built to the workers,
:mod:`~workbench.campaign.worker` runs samples on built closed loops,
:mod:`~workbench.campaign.rows` writes and reads ``samples.csv``,
:mod:`~workbench.campaign.summary` turns rows into statistics,
:mod:`~workbench.campaign.manifest` reads and writes ``campaign.json``, and
:mod:`~workbench.campaign.run` schedules, resumes, loads and re-runs campaigns.
"""

from .manifest import MANIFEST
from .rows import ROW_FIELDS
from .run import CampaignFailed, load_campaign, rerun_sample, run_campaign
from .sampling import Sample, draw_sample
from .shipping import WorkerKit
from .summary import CampaignResult, DesignSummary, summarise
from .worker import run_kit_samples, run_samples

__all__ = [
    "MANIFEST",
    "ROW_FIELDS",
    "CampaignFailed",
    "CampaignResult",
    "DesignSummary",
    "Sample",
    "draw_sample",
    "load_campaign",
    "rerun_sample",
    "run_campaign",
    "run_kit_samples",
    "run_samples",
    "summarise",
    "WorkerKit",
]
