"""`silcsim expand | run | submit | run-job | status`: campaigns (thin click layer)."""
from __future__ import annotations

import json
from pathlib import Path

import click

from ..errors import EXIT_RESUMABLE, SilcsimError
from ._common import results_folder, threads_option

_SET = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                    help="fixed override for every job (added to the campaign's set:)")
_RESULTS = click.option("--results", "results", type=click.Path(file_okay=False),
                        default=None, help="results folder (default: the campaign's output)")


def _load(campaign, results, overrides):
    from ..campaign import expand, load_campaign

    camp = load_campaign(campaign, output=results, overrides=list(overrides))
    return camp, expand(camp)


@click.command("expand", short_help="Validate a campaign, estimate its cost, list its jobs.")
@click.argument("campaign", type=click.Path(dir_okay=False))
@click.option("--out", "-o", "out", type=click.Path(dir_okay=False), default=None,
              help="write the manifest here (.parquet, .csv or .json) instead of printing it")
@_RESULTS
@_SET
def expand(campaign, out, results, overrides):
    """Validate a campaign, print its estimated cost and list its jobs (or write the
    manifest with --out).

    \b
    Example:
      silcsim expand campaigns/cracks-thesis.yaml"""
    from ..campaign import write_manifest
    from ..campaign.cost import campaign_cost, describe

    camp, jobs = _load(campaign, results, overrides)
    head = (f"campaign {camp.name}: {len(jobs)} jobs ({camp.n_points} points x "
            f"{camp.repeats} repeat{'s' if camp.repeats != 1 else ''}) -> {camp.output}\n"
            f"{describe(campaign_cost(jobs))}")
    if out:
        path = write_manifest(camp, jobs, out)
        click.echo(f"{head}\nmanifest: {path}")
        return
    click.echo(head)
    shown = jobs if len(jobs) <= 200 else jobs[:100]
    for j in shown:
        click.echo(f"{j.index:5d}  {j.job_id}  {j.label}")
    if len(shown) < len(jobs):
        click.echo(f"... {len(jobs) - len(shown)} more (--out jobs.parquet writes them all)")


@click.command("run", short_help="Run a campaign on this machine (a process pool).")
@click.argument("campaign", type=click.Path(dir_okay=False))
@click.option("--jobs", "-j", "workers", type=click.IntRange(min=1), default=None,
              help="jobs at once (default: the number of cores)")
@threads_option()
@click.option("--resume/--no-resume", default=True, show_default=True,
              help="skip jobs already done (--no-resume runs every job again)")
@click.option("--retry-failed", is_flag=True, help="run the jobs that failed before again")
@click.option("--quiet", is_flag=True, help="no progress line")
@click.option("--json", "as_json", is_flag=True,
              help="print one JSON object at the end (counts, failures, exit code)")
@_RESULTS
@_SET
def run(campaign, workers, threads, resume, retry_failed, quiet, results, overrides, as_json):
    """Run a campaign on this machine: a pool of processes, one job each.

    \b
    Example:
      silcsim run campaigns/demo.yaml --jobs 2
    Exit codes: 0 all done, 1 some jobs failed or run elsewhere, 3 bad campaign,
    75 stopped by a signal (checkpointed: run again), 130 Ctrl-C."""
    from ..campaign.local import run_campaign

    camp, jobs = _load(campaign, results, overrides)
    click.echo(f"campaign {camp.name}: {len(jobs)} jobs -> {camp.output}")
    try:
        rep = run_campaign(camp, jobs, workers=workers, threads=threads or None, resume=resume,
                           retry_failed=retry_failed, progress=False if quiet else None)
    except KeyboardInterrupt:
        click.echo("interrupted before any job ran")
        click.get_current_context().exit(130)
    parts = [f"{rep.done_before + rep.done_now} done"
             + (f" ({rep.done_now} now, {rep.done_before} before)" if rep.done_before else ""),
             f"{len(rep.failed)} failed"]
    if rep.running_elsewhere:
        parts.append(f"{rep.running_elsewhere} running in another process")
    if rep.not_run:
        parts.append(f"{rep.not_run} not run")
    from ..campaign.local import _fmt_time

    click.echo(f"campaign {camp.name}: {', '.join(parts)} of {rep.total} in "
               f"{_fmt_time(rep.elapsed)}")
    for jid, idx, err, log in rep.failed[:20]:
        click.echo(f"  failed {jid} [index {idx}]: {err} (log: {log})")
    if len(rep.failed) > 20:
        click.echo(f"  ... {len(rep.failed) - 20} more (silcsim status {camp.output})")
    if rep.skipped_failed and not retry_failed:
        click.echo(f"  ({rep.skipped_failed} failed in an earlier run; --retry-failed runs "
                   f"them again)")
    if rep.interrupted:
        click.echo("interrupted: run the same command again to finish the campaign")
    elif rep.done_before + rep.done_now:
        from ..report.aggregate import aggregate, output_paths

        aggregate(camp.output)
        rpath, spath = output_paths(Path(camp.output))
        click.echo(f"tables: {rpath}, {spath} (silcsim report {camp.output} draws the "
                   f"figures)")
    if as_json:
        from ..layout import strict_json

        click.echo(json.dumps(strict_json({
            "campaign": camp.name, "folder": str(camp.output), "jobs": rep.total,
            "done_now": rep.done_now, "done_before": rep.done_before,
            "failed": [{"job_id": j, "index": i, "error": e, "log": lg}
                       for j, i, e, lg in rep.failed],
            "running_elsewhere": rep.running_elsewhere, "not_run": rep.not_run,
            "interrupted": rep.interrupted, "elapsed_s": rep.elapsed,
            "exit_code": rep.exit_code}), allow_nan=False))
    click.get_current_context().exit(rep.exit_code)


@click.command("submit")
@click.argument("campaign", type=click.Path(dir_okay=False))
@click.option("--dry-run", is_flag=True, help="print the sbatch command and script only")
@click.option("--partition", default=None, help="SLURM partition")
@click.option("--time", "time_", default=None, help="time limit per job, e.g. 04:00:00")
@click.option("--cpus-per-task", type=click.IntRange(min=1), default=None,
              help="CPUs (threads) per job")
@click.option("--mem", default=None, help="memory per job, e.g. 8G")
@click.option("--max-parallel", type=click.IntRange(min=1), default=None,
              help="at most this many array tasks at once")
@click.option("--account", default=None, help="SLURM account")
@click.option("--qos", default=None, help="SLURM quality of service")
@click.option("--retry-failed", is_flag=True, help="submit the jobs that failed again")
@click.option("--force", is_flag=True,
              help="also submit jobs still queued by an earlier submission")
@_RESULTS
@_SET
def submit(campaign, dry_run, partition, time_, cpus_per_task, mem, max_parallel, account,
           qos, retry_failed, force, results, overrides):
    """Submit a campaign's unfinished jobs to SLURM as a job array.

    \b
    Example:
      silcsim submit campaigns/cracks-thesis.yaml --dry-run"""
    from ..campaign.slurm import submit_campaign

    camp, jobs = _load(campaign, results, overrides)
    flags = {"partition": partition, "time": time_, "cpus_per_task": cpus_per_task,
             "mem": mem, "max_parallel": max_parallel, "account": account, "qos": qos}
    if dry_run:
        from ..campaign.cost import campaign_cost, describe
        click.echo(describe(campaign_cost(jobs)))
    submit_campaign(camp, jobs, flags=flags, dry_run=dry_run, retry_failed=retry_failed,
                    force=force, echo=click.echo)


@click.command("run-job", hidden=True)
@click.argument("manifest", type=click.Path())
@click.option("--index", "index", type=click.IntRange(min=0), required=True,
              help="job index in the manifest (with --index-file: line in that file)")
@click.option("--index-file", type=click.Path(dir_okay=False), default=None,
              help="per-submission file mapping array task ids to jobs")
@click.option("--force", is_flag=True, help="run the job even if it is done")
def run_job(manifest, index, index_file, force):
    """Run one job of a manifest in this process (what each SLURM array task does)."""
    from ..campaign.expand import manifest_jobs, read_manifest
    from ..campaign.slurm import read_index_file
    from ..campaign.worker import execute_job

    df = read_manifest(manifest)
    mp = Path(manifest)
    jobs = manifest_jobs(df, results_dir=mp if mp.is_dir() else mp.parent)
    if index_file:
        idx, jid = read_index_file(index_file, index)
        match = [j for j in jobs if j["job_id"] == jid]
        if not match:
            raise SilcsimError(f"run-job: job {jid} (line {index + 1} of {index_file}) is not "
                               f"in {manifest} any more (campaign edited since submission?)")
        job = match[0]
    else:
        match = [j for j in jobs if j["index"] == index]
        if not match:
            raise SilcsimError(f"run-job: no job with index {index} in {manifest} "
                               f"({len(jobs)} jobs)")
        job = match[0]
    res = execute_job(job, force=force)
    if res["status"] == "skipped":
        click.echo(f"job {job['job_id']} [index {job['index']}]: already done")
    elif res["status"] == "done":
        click.echo(f"job {job['job_id']} [index {job['index']}]: done in {res['seconds']:.1f} s "
                   f"-> {job['out_dir']}")
    elif res["status"] == "interrupted":
        click.echo(f"job {job['job_id']} [index {job['index']}]: {res['error']}", err=True)
        click.get_current_context().exit(EXIT_RESUMABLE)
    else:
        click.echo(f"job {job['job_id']} [index {job['index']}] failed: {res['error']} "
                   f"(log: {res['log']})", err=True)
        click.get_current_context().exit(1)


@click.command("status", short_help="Job counts by state and the failures of a campaign.")
@click.argument("results", type=click.Path())
@click.option("--json", "as_json", is_flag=True, help="counts and failures as JSON")
@click.option("--all", "show_all", is_flag=True, help="list every job with its state")
def status(results, as_json, show_all):
    """Counts of a campaign's jobs by state, and the failures with their errors.
    RESULTS is a results folder (or the campaign file).

    \b
    Example:
      silcsim status campaigns/demo.yaml"""
    from ..campaign.store import STATES, job_states, slurm_active_jobs
    from ..report.aggregate import mixed_versions

    p = results_folder(results, "status")
    info = {}
    if (p / "campaign.json").is_file():
        try:
            info = json.loads((p / "campaign.json").read_text())
        except ValueError:
            info = {}
    df, extra = job_states(p, slurm_active=slurm_active_jobs())
    counts = {s: int((df["state"] == s).sum()) for s in STATES}
    failed = df[df["state"] == "failed"]
    corrupt = df[(df["state"] == "interrupted") & df["error"].notna()]
    mixed = None
    if counts["done"]:
        from ..report.aggregate import load_study

        mixed = mixed_versions(load_study(p).results)
    if as_json:
        from ..layout import strict_json

        click.echo(json.dumps(strict_json({
            "campaign": info.get("name"), "folder": str(p), "jobs": len(df),
            "counts": counts,
            "failed": failed[["job_id", "index", "error", "log"]].to_dict(orient="records"),
            "corrupt": corrupt["job_id"].tolist(), "mixed_versions": mixed,
            "not_in_manifest": extra}), allow_nan=False))
        return
    click.echo(f"campaign {info.get('name', p.name)} ({p}): {len(df)} jobs")
    for s in STATES:
        if counts[s] or s in ("done", "failed", "pending"):
            click.echo(f"  {s:12s} {counts[s]:6d}")
    if len(failed):
        click.echo("failed:")
        for r in failed.itertuples(index=False):
            click.echo(f"  {r.job_id} [index {r.index}] {r.label}: {r.error} (log: {r.log})")
    if show_all:
        click.echo("jobs:")
        for r in df.itertuples(index=False):
            click.echo(f"  {r.index:5d}  {r.job_id}  {r.state:11s}  {r.label}")
    if extra:
        click.echo(f"  ({len(extra)} job folder(s) in {p / 'jobs'} are not in the current "
                   f"manifest: results of an earlier version of the campaign)")
    for r in corrupt.itertuples(index=False):
        click.echo(f"  {r.job_id} [index {r.index}]: {r.error}")
    if mixed:
        click.echo(f"warning: {mixed}")


__all__ = ["expand", "run", "submit", "run_job", "status"]

