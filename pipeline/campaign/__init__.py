"""A test campaign: many runs validated as Dask tasks, one report across them.

- the Dask client: :func:`pipeline.parallel.open_client`;
- :mod:`~pipeline.campaign.runs`: one run's validation as a task and what the
  campaign keeps of it (entry state, verdict, metrics, histories), its failure
  as a one-line error;
- :mod:`~pipeline.campaign.report`: the campaign's page and PDF.

Every run keeps its own processed folder and cache (``ROOT/data/processed/
<run>/``): a rerun with nothing changed does no work. The run folders and
ROOT must be on storage every worker sees (a shared file system when the
scheduler is on other machines).
"""

from pipeline.campaign.runs import (RunOutcome, campaign_summary, run_campaign, validate_task,
                                    write_campaign_report)

__all__ = ["RunOutcome", "campaign_summary", "run_campaign", "validate_task",
           "write_campaign_report"]
