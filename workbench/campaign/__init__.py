"""Monte Carlo robustness campaigns over a study, on local cores or a Dask cluster.

The flow: :mod:`~workbench.campaign.sampling` draws sample ``i`` of seed ``S``,
:mod:`~workbench.campaign.shipping` carries the loops the client built to the workers,
:mod:`~workbench.campaign.worker` runs samples on built closed loops,
:mod:`~workbench.campaign.rows` writes and reads ``samples.csv``,
:mod:`~workbench.campaign.summary` turns rows into statistics,
:mod:`~workbench.campaign.manifest` reads and writes ``campaign.json``, and
:mod:`~workbench.campaign.run` schedules, resumes, loads and re-runs campaigns.
"""

from ..lazy import lazy_exports

#: public name -> the module that defines it, imported on first use (PEP 562)
_EXPORTS = {
    "CampaignFailed": "run",
    "CampaignResult": "summary",
    "DesignSummary": "summary",
    "MANIFEST": "manifest",
    "ROW_FIELDS": "rows",
    "Sample": "sampling",
    "WorkerKit": "shipping",
    "draw_sample": "sampling",
    "load_campaign": "run",
    "rerun_sample": "run",
    "run_campaign": "run",
    "run_kit_samples": "worker",
    "run_samples": "worker",
    "summarise": "summary",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
