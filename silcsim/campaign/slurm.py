"""`silcsim submit`: a campaign as SLURM job arrays.

The manifest (<output>/jobs.parquet) lists every job; each submission gets a folder
<output>/slurm/submit-NNN/ with an index file (line i: the job index and id run by array
task i) and the array script rendered from silcsim/campaign/array.sh.tmpl. Only
unfinished jobs are submitted (done, running and still-queued ones are left alone; failed
ones only with retry_failed), so re-submitting after a time-out or a crash finishes the campaign.
Arrays larger than slurm.array_limit, or than the cluster's MaxArraySize (scontrol show
config), are split.
"""
from __future__ import annotations

import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

from ..errors import ConfigError, SilcsimError
from .expand import SLURM_KEYS, Campaign, Job, check_slurm_value, write_manifest
from .store import atomic_write_text, job_state, slurm_active_jobs

__all__ = ["render_script", "submit_campaign", "template_text", "Submission",
           "TEMPLATE", "read_index_file"]

#: the array script template, shipped in the package (silcsim/campaign/array.sh.tmpl);
#: SILCSIM_SLURM_TEMPLATE names your own copy
TEMPLATE = Path(__file__).resolve().with_name("array.sh.tmpl")

_PLACEHOLDER = re.compile(r"\{\{\s*([a-z_]+)\s*\}\}")
SUBMISSIONS = "submissions.jsonl"


def template_path() -> Path | None:
    env = os.environ.get("SILCSIM_SLURM_TEMPLATE")
    if env:
        p = Path(env)
        if not p.is_file():
            raise ConfigError(f"SILCSIM_SLURM_TEMPLATE: template not found: {p}")
        return p
    return TEMPLATE


def template_text() -> str:
    return template_path().read_text()


def render(template: str, values: dict) -> str:
    def sub(m):
        k = m.group(1)
        if k not in values:
            raise ConfigError(f"slurm template: unknown placeholder {{{{{k}}}}}; known: "
                              f"{', '.join(sorted(values))}")
        return str(values[k])

    lines = []
    for line in template.split("\n"):
        m = _PLACEHOLDER.fullmatch(line.strip())
        if m and m.group(1) in values and str(values[m.group(1)]) == "":
            continue            # an empty optional block (no extra #SBATCH lines, no setup)
        lines.append(_PLACEHOLDER.sub(sub, line))
    return "\n".join(lines)


def _no_space(path: Path, what: str) -> str:
    s = str(path)
    if any(c.isspace() for c in s):
        raise ConfigError(f"{what}: SLURM cannot take paths with spaces in #SBATCH lines: {s}")
    return s


def slurm_settings(camp: Campaign, flags: dict | None = None, jobs=None) -> dict:
    """The campaign's slurm block with the CLI flags laid over it (validated); a time of
    `auto` becomes the limit derived from the jobs' estimated cost (auto_time_limit)."""
    s = dict(camp.slurm)
    for k, v in (flags or {}).items():
        if v is not None:
            if k not in SLURM_KEYS:
                raise ConfigError(f"submit: unknown slurm setting {k}")
            s[k] = check_slurm_value(k, v, "--")
    if s.get("time") == "auto":
        s["time"] = auto_time_limit(jobs or [], int(s.get("cpus_per_task") or 1))
    return s


AUTO_TIME_MARGIN = 3.0     # the estimate is good to ~1.5x; slow nodes, busy file systems
AUTO_TIME_MIN_S = 900


def auto_time_limit(jobs, cpus: int) -> str:
    """`slurm.time: auto`: AUTO_TIME_MARGIN x the largest job's estimated core-hours
    (campaign.cost) over its cores (threads scale at ~0.8 per core), at least 15 min,
    rounded up to 15 min, as D-HH:MM:SS."""
    from .cost import campaign_cost

    cost = campaign_cost(jobs)
    efficiency = 1.0 if cpus <= 1 else 0.8
    sec = AUTO_TIME_MARGIN * cost["core_hours_max"] * 3600.0 / (cpus * efficiency)
    sec = int(math.ceil(max(sec, AUTO_TIME_MIN_S) / 900.0) * 900)
    d, rest = divmod(sec, 86400)
    return f"{d}-{rest // 3600:02d}:{rest % 3600 // 60:02d}:00"


def cluster_max_array_size() -> int | None:
    """The cluster's MaxArraySize (`scontrol show config`): an array may hold task ids
    0 .. MaxArraySize - 1, i.e. MaxArraySize tasks. None where scontrol is unavailable."""
    if not shutil.which("scontrol"):
        return None
    try:
        res = subprocess.run(["scontrol", "show", "config"], capture_output=True, text=True,
                             timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    m = re.search(r"^\s*MaxArraySize\s*=\s*(\d+)", res.stdout or "", re.MULTILINE)
    return int(m.group(1)) if res.returncode == 0 and m and int(m.group(1)) > 0 else None


def default_command() -> str:
    return f"{shlex.quote(sys.executable)} -m silcsim.cli"


def time_limit_seconds(limit: str | None) -> int | None:
    """A SLURM time limit (MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS) in seconds."""
    if not limit:
        return None
    days, _, rest = limit.rpartition("-") if "-" in limit else ("0", "", limit)
    parts = [int(x) for x in rest.split(":")]
    if "-" in limit:          # D-HH[:MM[:SS]]
        h, m, sec = (parts + [0, 0])[:3]
    elif len(parts) == 1:     # MM
        h, m, sec = 0, parts[0], 0
    elif len(parts) == 2:     # MM:SS
        h, m, sec = 0, parts[0], parts[1]
    else:
        h, m, sec = parts
    return ((int(days or 0) * 24 + h) * 60 + m) * 60 + sec


def signal_seconds(limit: str | None) -> int:
    """When to ask for SIGUSR1 before the limit: a tenth of it, within 60-300 s (SLURM
    may send it up to a minute early)."""
    t = time_limit_seconds(limit)
    return 300 if t is None else int(min(300, max(60, t // 10)))


def render_script(camp: Campaign, settings: dict, *, n_tasks: int, index_file: Path,
                  script: Path, mpi_ranks: int = 1) -> str:
    """The array script for one submission of n_tasks array tasks."""
    logs = camp.output / "slurm" / "logs"
    array = f"0-{n_tasks - 1}" if n_tasks > 1 else "0"
    if settings.get("max_parallel"):
        array += f"%{settings['max_parallel']}"
    lines = []
    for key, opt in (("partition", "partition"), ("time", "time"), ("mem", "mem"),
                     ("account", "account"), ("qos", "qos"), ("constraint", "constraint")):
        if settings.get(key):
            lines.append(f"#SBATCH --{opt}={settings[key]}")
    if settings.get("requeue"):
        lines.append("#SBATCH --requeue")
    for extra in settings.get("sbatch") or []:
        extra = extra.strip()
        if not extra.startswith("-"):
            raise ConfigError(f"slurm.sbatch: {extra!r} is not an sbatch option (e.g. "
                              f"--exclusive or --gres=gpu:1)")
        lines.append(f"#SBATCH {extra}")
    launcher = ""
    if mpi_ranks > 1:
        launcher = (f"srun --mpi={settings.get('mpi') or 'pmi2'} --ntasks={mpi_ranks} "
                    f"--cpus-per-task=${{SLURM_CPUS_PER_TASK:-1}} ")
    values = {
        "campaign": camp.name, "n_tasks": n_tasks,
        "job_name": settings.get("job_name") or f"silcsim-{camp.name}",
        "array": array, "ntasks": mpi_ranks,
        "signal_seconds": settings.get("signal_seconds") or signal_seconds(settings.get("time")),
        "cpus_per_task": settings.get("cpus_per_task") or 1,
        "log_pattern": _no_space(logs, "output") + "/%A_%a.out",
        "workdir": _no_space(camp.output, "output"),
        "sbatch_lines": "\n".join(lines),
        "setup": "\n".join(settings.get("setup") or []),
        "launcher": launcher,
        "silcsim": settings.get("command") or default_command(),
        "manifest": shlex.quote(str(camp.manifest_path)),
        "index_file": shlex.quote(str(index_file)),
        "script": shlex.quote(str(script)),
    }
    return render(template_text(), values)


def read_index_file(path, position: int) -> tuple[int, str]:
    """(job index, job id) of array task `position` (0-based line) of an index file."""
    p = Path(path)
    try:
        lines = p.read_text().split("\n")
    except OSError as e:
        raise SilcsimError(f"--index-file {p}: cannot read it ({e.strerror})") from None
    lines = [ln for ln in lines if ln.strip()]
    if not 0 <= position < len(lines):
        raise SilcsimError(f"--index {position}: the index file {p} has {len(lines)} "
                           f"line(s) (array tasks 0..{len(lines) - 1})")
    parts = lines[position].split()
    try:
        return int(parts[0]), parts[1]
    except (IndexError, ValueError):
        raise SilcsimError(f"{p}: line {position + 1} is not '<job index> <job id>'") from None


class Submission(dict):
    """{n, script, index_file, jobs (ids), indices, command, slurm_job_id}"""


def _next_number(sdir: Path) -> int:
    nums = [int(m.group(1)) for p in sdir.glob("submit-*")
            if (m := re.fullmatch(r"submit-(\d+)", p.name))] if sdir.is_dir() else []
    return max(nums, default=0) + 1


def _earlier(sdir: Path) -> list[dict]:
    f = sdir / SUBMISSIONS
    out = []
    if f.is_file():
        for line in f.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except ValueError:
                pass
    return out


def submit_campaign(camp: Campaign, jobs: list[Job], *, flags: dict | None = None,
                    dry_run: bool = False, retry_failed: bool = False, force: bool = False,
                    echo=print) -> list[Submission]:
    """Write the manifest and array script(s) of the unfinished jobs and sbatch them
    (dry_run: print the sbatch commands and scripts, write and submit nothing)."""
    settings = slurm_settings(camp, flags, jobs)
    if camp.slurm.get("time") == "auto" and not (flags or {}).get("time"):
        echo(f"slurm time per task: {settings['time']} (auto: {AUTO_TIME_MARGIN:g} x the "
             f"largest job's estimated cost)")
    if not dry_run and not shutil.which("sbatch"):
        raise SilcsimError("submit: sbatch not found (not a SLURM login node?); "
                           "--dry-run prints the script without submitting")
    sdir = camp.output / "slurm"
    active = slurm_active_jobs() if not dry_run else None
    queued: set[str] = set()
    if active is not None and not force:
        for sub in _earlier(sdir):
            if str(sub.get("slurm_job_id")) in active:
                queued.update(sub.get("jobs", []))
    todo, n_done, n_failed, n_running, n_queued = [], 0, 0, 0, 0
    for j in jobs:
        st = job_state(j.out_dir, active)
        if st == "done":
            n_done += 1
        elif st == "running":
            n_running += 1
        elif j.job_id in queued:
            n_queued += 1
        elif st == "failed" and not retry_failed:
            n_failed += 1
        else:
            todo.append(j)
    notes = []
    if n_done:
        notes.append(f"{n_done} done")
    if n_running:
        notes.append(f"{n_running} running")
    if n_queued:
        notes.append(f"{n_queued} still queued from an earlier submission (--force to "
                     f"submit them again)")
    if n_failed:
        notes.append(f"{n_failed} failed (--retry-failed to submit them again)")
    if not todo:
        echo(f"submit: nothing to submit for {camp.name}: {len(jobs)} jobs"
             + (f" ({', '.join(notes)})" if notes else ""))
        return []
    ranks = max(j.mpi_ranks for j in todo)
    limit = int(settings.get("array_limit") or 1000)
    cluster = cluster_max_array_size()
    if cluster is not None and cluster < limit:
        echo(f"submit: the cluster's MaxArraySize is {cluster}: arrays of at most {cluster} "
             f"tasks (slurm.array_limit {limit})")
        limit = cluster
    chunks = [todo[i:i + limit] for i in range(0, len(todo), limit)]
    if not dry_run:
        write_manifest(camp, jobs)
        (sdir / "logs").mkdir(parents=True, exist_ok=True)
    n0 = _next_number(sdir)
    subs: list[Submission] = []
    for c, chunk in enumerate(chunks):
        sub_dir = sdir / f"submit-{n0 + c:03d}"
        index_file, script = sub_dir / "indices.txt", sub_dir / "array.sh"
        text = render_script(camp, settings, n_tasks=len(chunk), index_file=index_file,
                             script=script, mpi_ranks=ranks)
        cmd = ["sbatch", "--parsable", str(script)]
        sub = Submission(n=n0 + c, script=str(script), index_file=str(index_file),
                         jobs=[j.job_id for j in chunk], indices=[j.index for j in chunk],
                         command=shlex.join(cmd), text=text, slurm_job_id=None)
        if dry_run:
            echo(f"# {shlex.join(cmd)}")
            echo(f"# {index_file}: {len(chunk)} line(s) '<job index> <job id>', e.g. "
                 f"'{chunk[0].index} {chunk[0].job_id}'")
            echo(text.rstrip("\n"))
            subs.append(sub)
            continue
        sub_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(index_file, "".join(f"{j.index} {j.job_id}\n" for j in chunk))
        atomic_write_text(script, text)
        os.chmod(script, 0o755)
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.SubprocessError) as e:
            raise SilcsimError(f"submit: sbatch could not run ({e})") from None
        if res.returncode != 0:
            msg = " ".join((res.stderr or res.stdout).split()) or f"exit code {res.returncode}"
            raise SilcsimError(f"submit: sbatch refused {script}: {msg}")
        jid = res.stdout.strip().split(";")[0].strip()
        sub["slurm_job_id"] = jid
        rec = {k: v for k, v in sub.items() if k != "text"}
        rec["time"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        with open(sdir / SUBMISSIONS, "a") as f:
            f.write(json.dumps(rec) + "\n")
        echo(f"submitted {len(chunk)} job(s) of {camp.name} as SLURM array {jid} "
             f"(script {script}; logs {sdir / 'logs'}/{jid}_*.out)")
        subs.append(sub)
    if notes:
        echo(f"not submitted: {', '.join(notes)}")
    return subs
