"""Monte Carlo campaigns: seeded trials of a scenario preset, scored against truth.

* :mod:`.campaign` — driver: local processes or a Dask cluster, SQLite storage, resume.
* :mod:`.trials`   — the trial functions (``debris_trial``: simulation + flight estimator).
* :mod:`.summary`  — ``summary.json`` from the stored per-pair arrays.
* :mod:`.report`   — ``report.html`` and the PNG plots.
* :mod:`.ransac`   — paper 000's RANSAC failure-probability study (``stereonav ransac-table``).
* :mod:`.store`, :mod:`.seeds` — the database and the per-trial seeds.

Command line: ``stereonav run SCENARIO ...`` and ``stereonav ransac-table``; see docs/montecarlo.md.
"""
from .campaign import CampaignConfig, CampaignResult, ConfigMismatch, run_campaign
from .seeds import trial_seed

__all__ = ["CampaignConfig", "CampaignResult", "ConfigMismatch", "run_campaign", "trial_seed"]
