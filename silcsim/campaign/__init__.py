"""silcsim.campaign: whole studies from one YAML file, on this machine or on SLURM.

    from silcsim.campaign import load_campaign, expand, run_campaign
    camp = load_campaign("campaigns/demo.yaml")
    jobs = expand(camp)                       # stable ids: config_hash of each config
    report = run_campaign(camp, jobs, workers=2)
    rows = read_summaries(camp.output)        # one summary row per finished job

expand: validation and expansion (grid x zip x repeats) and the jobs.parquet manifest;
local: the process-pool runner behind `silcsim run`; slurm: job arrays for
`silcsim submit`; worker: one job in this process (`silcsim run-job`); store: the job
folders and their states (`silcsim status`).
"""
from __future__ import annotations

import importlib

from .expand import (  # noqa: F401
    CAMPAIGN_KEYS,
    SLURM_KEYS,
    Campaign,
    Job,
    expand,
    load_campaign,
    manifest_frame,
    read_manifest,
    swept_column,
    write_manifest,
)

# `expand` is both the submodule and its main function: the package exports the function

_EXPORTS = {
    "run_campaign": "local", "RunReport": "local",
    "submit_campaign": "slurm", "render_script": "slurm",
    "execute_job": "worker",
    "job_state": "store", "job_states": "store", "read_summaries": "store",
}

__all__ = sorted(list(_EXPORTS) + ["Campaign", "Job", "load_campaign", "expand",
                                         "write_manifest", "read_manifest", "manifest_frame",
                                         "swept_column", "CAMPAIGN_KEYS", "SLURM_KEYS"])


def __getattr__(name):  # lazy: a pool worker must not import numba before its set-up
    if name in _EXPORTS:
        mod = importlib.import_module(f"{__name__}.{_EXPORTS[name]}")
        return getattr(mod, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
