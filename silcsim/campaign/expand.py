"""Campaign files: validation and expansion into jobs.

A campaign names a base configuration (a file, relative to the campaign file, or an
inline mapping), fixed overrides (`set`), sweeps over dotted config keys (`grid`: the
cartesian product, or a list of such grids whose union is taken; `zip`: parallel lists
of equal length, crossed with the grid), `repeats` (distinct specimen seeds per point),
an `output` folder and SLURM resources. Every job is a fully resolved configuration; its
id is `config_hash` of that configuration, so editing one grid value changes only the
ids of the jobs that value reaches.

    camp = load_campaign("campaigns/demo.yaml")
    jobs = expand(camp)                      # [Job(index, job_id, config, out_dir, ...)]
    write_manifest(camp, jobs)               # <output>/jobs.parquet
"""
from __future__ import annotations

import copy
import difflib
import itertools
import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..config import DIMENSIONS, FIELDS, config_hash, load_raw, resolve, set_dotted
from ..config.loader import (
    config_hash_by_seed,
    config_hash_template,
    json_template,
    read_mapping,
    resolve_changed,
    seed_json_template,
    shown_key,
)
from ..config.schema import PATH_KEYS
from ..config.units import kind_name as _kind
from ..errors import ConfigError
from ..layout import BinaryReadError, check_binary

__all__ = ["Campaign", "Job", "CAMPAIGN_KEYS", "SLURM_KEYS", "load_campaign", "expand",
           "manifest_frame", "write_manifest", "read_manifest", "manifest_jobs",
           "swept_column", "MANIFEST_NAME", "JOBS_DIR"]

MANIFEST_NAME = "jobs.parquet"
JOBS_DIR = "jobs"

#: top-level keys of a campaign file and what they mean (validation + `silcsim expand`)
CAMPAIGN_KEYS: dict[str, str] = {
    "name": "label of the study (default: the file name without .yaml)",
    "description": "free text",
    "base": "the base configuration: a config file (relative to this file) or an inline "
            "mapping of config sections",
    "set": "fixed overrides {dotted.key: value} laid over the base",
    "grid": "{dotted.key: [values]}: every combination; or a list of such mappings (the "
            "union of their products)",
    "zip": "{dotted.key: [values]}: lists of equal length taken in step, crossed with grid",
    "repeats": "distinct specimen seeds per point: repeat r has specimen.seed = seed + r",
    "output": "results folder (relative to the working directory; default results/<name>)",
    "mpi_ranks": "MPI ranks per job (> 1: SLURM tasks launch through srun)",
    "slurm": "SLURM resources of `silcsim submit` (see SLURM_KEYS)",
    "max_jobs": f"refuse a campaign of more jobs than this (default {100_000:,}): a "
                "guard against a typo that multiplies a sweep",
}

MAX_JOBS = 100_000

#: keys of the `slurm:` block: (type, description)
SLURM_KEYS: dict[str, tuple[str, str]] = {
    "partition": ("str", "partition (queue) name"),
    "time": ("time", "time limit per job: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or "
             "D-HH:MM:SS, or auto (from the largest job's estimated cost, campaign.cost)"),
    "cpus_per_task": ("int", "CPUs per job (per MPI rank); the job's threads"),
    "mem": ("mem", "memory per node, e.g. 4G or 8000M"),
    "max_parallel": ("int", "at most this many array tasks run at once (%N)"),
    "account": ("str", "account to charge"),
    "qos": ("str", "quality of service"),
    "constraint": ("str", "node features (--constraint)"),
    "job_name": ("str", "job name (default silcsim-<campaign name>)"),
    "array_limit": ("int", "largest array a submission may hold (the cluster's "
                           "MaxArraySize - 1; default 1000); more jobs are split"),
    "mpi": ("str", "srun --mpi plugin for MPI jobs (default pmi2)"),
    "sbatch": ("list", "extra sbatch options, e.g. ['--gres=gpu:1', '--exclusive']"),
    "setup": ("list", "shell lines run before the job, e.g. ['module load python/3.11']"),
    "command": ("str", "how compute nodes call silcsim (default: this Python, "
                       "'<python> -m silcsim.cli')"),
    "signal_seconds": ("int", "seconds before the time limit at which SLURM sends SIGUSR1 "
                              "(the job checkpoints and stops, resumable); default: a tenth "
                              "of the time limit, 60-300 s"),
    "requeue": ("bool", "#SBATCH --requeue: SLURM requeues tasks hit by a node failure or "
                        "preemption, and they resume from their checkpoint"),
}

_TIME = re.compile(r"^(\d+-)?\d+(:\d{1,2}){0,2}$|^\d+-\d+$")
_MEM = re.compile(r"^\d+(\.\d+)?[KMGT]?B?$", re.IGNORECASE)


@dataclass
class Job:
    """One run of a campaign."""

    index: int            # position in the expansion (not stable across edits: use job_id)
    job_id: str           # config_hash of the resolved config (stable)
    point: int            # sweep point (grid x zip combination)
    repeat: int
    seed: int
    values: dict          # dotted key -> value as written in the campaign, for this point
    config: dict          # resolved configuration (internal units; read-only: the repeats
    #                       of a point share its sections but the specimen)
    out_dir: Path
    mpi_ranks: int = 1
    # the campaign's base as JSON templates (config.json_template) where this job's config
    # differs from the base in `keys` only: its id and manifest JSON cost a few small dumps
    base_json: "_BaseJson | None" = None

    @property
    def label(self) -> str:
        parts = [f"{k}={_written(v)}" for k, v in self.values.items()]
        parts.append(f"seed={self.seed}")
        return ", ".join(parts)


class _BaseJson:
    """A campaign base's resolved config as templates: a job that differs from it in the
    dotted `keys` only gets its config_hash and its manifest JSON from its values there."""

    def __init__(self, base_cfg: dict, keys: list[str]):
        self.keys = keys
        self.hash = config_hash_template(base_cfg, keys)
        self.json = json_template(base_cfg, keys, sort_keys=True)

    def values(self, cfg: dict) -> list:
        out = []
        for key in self.keys:
            node = cfg
            for part in key.split("."):
                node = node[part]
            out.append(node)
        return out


@dataclass
class Campaign:
    """A validated campaign file (nothing expanded yet)."""

    name: str
    source: str                     # file path, or "<campaign>" for a mapping
    folder: Path                    # relative paths in the file are relative to this
    base: dict                      # raw base configuration (base: chains loaded)
    set: dict                       # dotted key -> value
    grids: list                     # list of {dotted key: [values]}
    zip: dict                       # dotted key -> [values]
    repeats: int
    output: Path
    slurm: dict
    mpi_ranks: int = 1
    description: str = ""
    raw: dict = field(default_factory=dict)   # the campaign as written

    @property
    def swept_keys(self) -> list[str]:
        keys: list[str] = []
        for g in self.grids:
            keys += [k for k in g if k not in keys]
        keys += [k for k in self.zip if k not in keys]
        return keys

    @property
    def seed_swept(self) -> bool:
        return "specimen.seed" in self.swept_keys

    @property
    def n_points(self) -> int:
        zlen = len(next(iter(self.zip.values()))) if self.zip else 1
        total = 0
        for g in self.grids:
            n = 1
            for vals in g.values():
                n *= len(vals)
            total += n
        return total * zlen

    @property
    def n_jobs(self) -> int:
        return self.n_points * self.repeats

    @property
    def manifest_path(self) -> Path:
        return self.output / MANIFEST_NAME


def _written(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_written(x) for x in v) + "]"
    if v is None:
        return "null"
    return str(v)




def _unknown_key(where: str, name: str, valid) -> str:
    close = difflib.get_close_matches(str(name), list(valid), n=1, cutoff=0.6)
    hint = f"did you mean {where}{close[0]}?" if close else f"valid keys: {', '.join(valid)}"
    return (f"{where}{shown_key(name)}: unknown {('campaign' if not where else 'slurm')} "
            f"key; {hint}")


# ---------------------------------------------------------------- loading

def load_campaign(source, *, output=None, overrides=()) -> Campaign:
    """Read and validate a campaign (a YAML file path or a mapping). `output` replaces
    the file's output folder; `overrides` ("key=value" strings or (key, value) pairs) are
    added to its `set:` block. Raises a one-line ConfigError naming the key."""
    data, folder, name = read_mapping(source, "campaign", "name:, base:, grid:, ...")
    default_name = (Path(os.fspath(source)).stem if not isinstance(source, Mapping)
                    else "campaign")
    pre = f"{name}: "
    raw = copy.deepcopy(data)

    for key in data:
        if key not in CAMPAIGN_KEYS:
            if isinstance(key, str) and (key in FIELDS or any(k.startswith(key + ".")
                                                             for k in FIELDS)):
                raise ConfigError(f"{pre}{key}: is a config section, not a campaign key; put "
                                  f"config sections under base: (or use set: {{{key}.…}})")
            raise ConfigError(pre + _unknown_key("", key, CAMPAIGN_KEYS))

    cname = data.get("name", default_name)
    if isinstance(cname, bool) or not isinstance(cname, (str, int, float)) \
            or not str(cname).strip():
        raise ConfigError(f"{pre}name: expected a short label, got {cname!r}")
    cname = str(cname).strip()
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._+-]*", cname):
        raise ConfigError(f"{pre}name: use letters, digits and . _ + - only (it names folders "
                          f"and SLURM jobs), got {cname!r}")
    desc = data.get("description") or ""
    if not isinstance(desc, str):
        raise ConfigError(f"{pre}description: expected text, got a {_kind(desc)}")

    base = _load_base(data.get("base"), folder, pre)

    sets = _dotted_block(data.get("set"), "set", pre, folder)
    for o in overrides:
        if isinstance(o, str):
            from ..config import parse_override
            k, v = parse_override(o)
        else:
            k, v = o
        _check_field(k, f"{pre}--set ")
        sets[k] = _absolute_value(k, v, Path.cwd())

    grids_raw = data.get("grid")
    if grids_raw is None:
        grids_raw = [{}]
    elif isinstance(grids_raw, Mapping):
        grids_raw = [grids_raw]
    elif not isinstance(grids_raw, list) or not grids_raw:
        raise ConfigError(f"{pre}grid: expected a mapping {{dotted.key: [values]}} or a list "
                          f"of such mappings, got {grids_raw!r}")
    grids = []
    for i, g in enumerate(grids_raw):
        where = "grid" if len(grids_raw) == 1 else f"grid[{i}]"
        if g is None:
            g = {}
        if not isinstance(g, Mapping):
            raise ConfigError(f"{pre}{where}: expected a mapping {{dotted.key: [values]}}, "
                              f"got a {_kind(g)}")
        grids.append(_sweep_block(g, where, pre, folder))

    zp = _sweep_block(data.get("zip") or {}, "zip", pre, folder)
    lengths = {k: len(v) for k, v in zp.items()}
    if len(set(lengths.values())) > 1:
        desc_len = ", ".join(f"{k} has {n}" for k, n in lengths.items())
        raise ConfigError(f"{pre}zip: lists must have the same length ({desc_len})")
    for g in grids:
        for k in g:
            if k in zp:
                raise ConfigError(f"{pre}zip: {k} is also swept in grid; sweep it in one place")
    for k in list(sets):
        if k in zp or any(k in g for g in grids):
            raise ConfigError(f"{pre}set: {k} is also swept (grid/zip); remove it from set")

    repeats = data.get("repeats", 1)
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ConfigError(f"{pre}repeats: expected a whole number >= 1, got {repeats!r}")
    swept = [k for g in grids for k in g] + list(zp)
    if "specimen.seed" in swept and repeats > 1:
        raise ConfigError(f"{pre}repeats: specimen.seed is swept, so the sweep gives the seeds; "
                          f"set repeats: 1")

    limit = data.get("max_jobs", MAX_JOBS)
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise ConfigError(f"{pre}max_jobs: expected a whole number >= 1, got {limit!r}")
    zlen = len(next(iter(zp.values()))) if zp else 1
    points = sum(math.prod(len(v) for v in g.values()) for g in grids) * zlen
    if points * repeats > limit:
        rep = f"{repeats:,} repeat" + ("s" if repeats != 1 else "")
        raise ConfigError(f"{pre}grid: {points * repeats:,} jobs ({points:,} points x {rep}) "
                          f"is more than max_jobs ({limit:,}); check the sweep for a typo, "
                          f"or raise the limit with max_jobs: {points * repeats} in the "
                          f"campaign")

    mpi = data.get("mpi_ranks", 1)
    if isinstance(mpi, bool) or not isinstance(mpi, int) or mpi < 1:
        raise ConfigError(f"{pre}mpi_ranks: expected a whole number >= 1, got {mpi!r}")

    if output is None:
        out = data.get("output")
        if out is None:
            out = os.path.join("results", cname)
        if not isinstance(out, (str, os.PathLike)) or not os.fspath(out).strip():
            raise ConfigError(f"{pre}output: expected a folder path, got {out!r}")
        output = out
    output = Path(os.path.abspath(os.path.expanduser(os.fspath(output))))

    slurm = _slurm_block(data.get("slurm"), pre)

    camp = Campaign(name=cname, source=name, folder=folder, base=base, set=sets, grids=grids,
                    zip=zp, repeats=repeats, output=output, slurm=slurm, mpi_ranks=mpi,
                    description=desc, raw=raw)
    # the base with the fixed overrides must be a valid configuration by itself
    try:
        resolve(_apply(base, sets))
    except ConfigError as e:
        where = "set: " if sets else "base: "
        raise ConfigError(f"{pre}{where}{e}") from None
    return camp


def _load_base(base, folder: Path, pre: str) -> dict:
    if base is None:
        return {}
    if isinstance(base, Mapping):
        inline = copy.deepcopy(dict(base))
        # paths in an inline base are relative to the campaign file, like a file's
        if isinstance(inline.get("base"), str):
            inline["base"] = _abs_path(inline["base"], folder)
        for key in PATH_KEYS:
            found, v = _lookup(inline, key)
            if found and isinstance(v, str):
                set_dotted(inline, key, _abs_path(v, folder))
        try:
            return load_raw(inline)
        except ConfigError as e:
            raise ConfigError(f"{pre}base: {e}") from None
    if isinstance(base, (str, os.PathLike)) and os.fspath(base).strip():
        p = Path(_abs_path(os.fspath(base), folder))
        if not p.is_file():
            raise ConfigError(f"{pre}base: config file not found: {p}")
        try:
            return load_raw(p)
        except ConfigError as e:
            raise ConfigError(f"{pre}base: {e}") from None
    raise ConfigError(f"{pre}base: expected a config file path or an inline mapping of config "
                      f"sections, got {base!r}")


def _abs_path(p: str, folder: Path) -> str:
    p = os.path.expanduser(p.strip())
    return p if os.path.isabs(p) else os.path.normpath(os.path.join(folder, p))


def _absolute_value(key: str, v, folder: Path):
    if key in PATH_KEYS and isinstance(v, str) and v.strip():
        return _abs_path(v, folder)
    return v


def _lookup(raw: Mapping, key: str):
    node = raw
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False, None
        node = node[part]
    return True, node


def _check_field(key, pre: str) -> None:
    """key must be the dotted name of one config value (not a section)."""
    if not isinstance(key, str) or not key.strip():
        raise ConfigError(f"{pre}{key!r}: expected a dotted config key such as "
                          f"specimen.resolution")
    if key in FIELDS:
        return
    if key == "base":
        raise ConfigError(f"{pre}base: name the base configuration at the top level of the "
                          f"campaign, not here")
    children = [k for k in FIELDS if k.startswith(key + ".")]
    if children:
        raise ConfigError(f"{pre}{key}: is a section, not a value; sweep or set one of its keys "
                          f"({', '.join(children[:4])}{', ...' if len(children) > 4 else ''})")
    try:  # let the config validator name the key and suggest the right one
        resolve(set_dotted({}, key, None))
    except ConfigError as e:
        raise ConfigError(f"{pre}{e}") from None
    raise ConfigError(f"{pre}{key}: unknown config key")


def _dotted_block(block, where: str, pre: str, folder: Path) -> dict:
    if block is None:
        return {}
    if not isinstance(block, Mapping):
        raise ConfigError(f"{pre}{where}: expected a mapping {{dotted.key: value}}, "
                          f"got a {_kind(block)}")
    out: dict = {}

    def walk(node, prefix):
        for k, v in node.items():
            if not isinstance(k, str):
                raise ConfigError(f"{pre}{where}: keys must be names, got {k!r}")
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, Mapping) and key not in FIELDS:
                walk(v, key)
                continue
            _check_field(key, f"{pre}{where}: ")
            out[key] = _absolute_value(key, v, folder)

    walk(block, "")
    return out


def _sweep_block(block, where: str, pre: str, folder: Path) -> dict:
    if not isinstance(block, Mapping):
        raise ConfigError(f"{pre}{where}: expected a mapping {{dotted.key: [values]}}, "
                          f"got a {_kind(block)}")
    out: dict = {}
    for k, vals in block.items():
        _check_field(k, f"{pre}{where}: ")
        if not isinstance(vals, list):
            raise ConfigError(f"{pre}{where}: {k}: expected a list of values, got "
                              f"{_written(vals)!r}; a single value belongs in set:")
        if not vals:
            raise ConfigError(f"{pre}{where}: {k}: the list of values is empty")
        out[k] = [_absolute_value(k, v, folder) for v in vals]
    return out


def _slurm_block(block, pre: str) -> dict:
    if block is None:
        return {}
    if not isinstance(block, Mapping):
        raise ConfigError(f"{pre}slurm: expected a mapping (partition:, time:, ...), "
                          f"got a {_kind(block)}")
    out = {}
    for k, v in block.items():
        if k not in SLURM_KEYS:
            raise ConfigError(pre + _unknown_key("slurm.", k, SLURM_KEYS))
        out[k] = check_slurm_value(k, v, f"{pre}slurm.")
    return out


_SBATCH_OPT = re.compile(r"--?[A-Za-z][A-Za-z0-9-]*(=[A-Za-z0-9_=:,.+/%@-]+)?")
_WORD = (re.compile(r"[A-Za-z0-9_.,:+@%/=-]+"), "letters, digits and _ . , : + @ % / = -")
_SLURM_VALUE = {
    "partition": _WORD, "account": _WORD, "qos": _WORD, "job_name": _WORD,
    "constraint": (re.compile(r"[A-Za-z0-9_.,:+@%/=&|\[\]*!-]+"),
                   "node features joined by & | , [ ] * (e.g. intel&ib)"),
    "mpi": (re.compile(r"[A-Za-z0-9_.+-]+"), "an srun --mpi plugin name such as pmi2 or "
            "pmix (letters, digits and _ . + -)"),
}


def check_slurm_value(key: str, v, pre: str = "slurm."):
    """Validate one slurm setting (also used for the CLI flags); returns it normalised."""
    kind = SLURM_KEYS[key][0]
    if v is None:
        return None
    if kind == "bool":
        if not isinstance(v, bool):
            raise ConfigError(f"{pre}{key}: expected true or false, got {v!r}")
        return v
    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"{pre}{key}: expected a whole number >= 1, got {v!r}")
        return v
    if kind == "list":
        if isinstance(v, str):
            v = [v]
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise ConfigError(f"{pre}{key}: expected a list of strings, got {v!r}")
        for x in v:
            # one item is one line of the script: a line break would start a new (shell)
            # line; setup lines are shell by design, but each stays one line
            if any(c in x for c in "\n\r\x00"):
                raise ConfigError(f"{pre}{key}: {x!r}: one line per item (no line breaks)")
            if key == "sbatch" and not _SBATCH_OPT.fullmatch(x.strip()):
                raise ConfigError(f"{pre}{key}: {x!r} is not an sbatch option such as "
                                  f"--exclusive or --gres=gpu:1 (letters, digits and "
                                  f"-_=:,.+/%@ only)")
        return list(v)
    if isinstance(v, bool) or not isinstance(v, (str, int)):
        raise ConfigError(f"{pre}{key}: expected text, got {v!r}")
    s = str(v).strip()
    if not s or "\n" in s:
        raise ConfigError(f"{pre}{key}: expected one line of text, got {v!r}")
    if kind == "time" and s == "auto":
        return s
    if kind == "time" and not _TIME.match(s):
        raise ConfigError(f"{pre}{key}: {s!r} is not a SLURM time limit; use MM, MM:SS, "
                          f"HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS, e.g. '04:00:00'")
    if kind == "mem" and not _MEM.match(s):
        raise ConfigError(f"{pre}{key}: {s!r} is not a SLURM memory size; use e.g. 4G or 8000M")
    if any(ord(c) < 32 or ord(c) == 127 for c in s):
        raise ConfigError(f"{pre}{key}: must not contain control characters, got {v!r}")
    if kind == "str" and key != "command" and any(c.isspace() for c in s):
        raise ConfigError(f"{pre}{key}: must not contain spaces, got {s!r}")
    # values that land in the script (#SBATCH lines, the srun line): a fixed alphabet, so
    # nothing in them can be shell syntax; `setup` and `command` are shell by design
    allowed = _SLURM_VALUE.get(key)
    if allowed is not None and not allowed[0].fullmatch(s):
        raise ConfigError(f"{pre}{key}: {s!r} has characters SLURM does not take here; "
                          f"use {allowed[1]}")
    return s


# ---------------------------------------------------------------- expansion

def _apply(base: dict, items: Mapping) -> dict:
    raw = copy.deepcopy(base)
    for k, v in items.items():
        set_dotted(raw, k, copy.deepcopy(v))
    return raw


def _points(camp: Campaign):
    """(values dict) for every sweep point, in order: grids in order, each the product of
    its keys (first key slowest), crossed with the zip rows."""
    zkeys = list(camp.zip)
    zrows = list(zip(*camp.zip.values())) if zkeys else [()]
    for g in camp.grids:
        keys = list(g)
        for combo in itertools.product(*g.values()):
            for zrow in zrows:
                vals = dict(zip(keys, combo))
                vals.update(zip(zkeys, zrow))
                yield vals


def _sweep_where(camp: Campaign, key: str) -> str:
    if key in camp.zip:
        return "zip"
    for i, g in enumerate(camp.grids):
        if key in g:
            return "grid" if len(camp.grids) == 1 else f"grid[{i}]"
    return "set"


def _tree_copy(v):
    """A copy of a resolved config (plain dicts, lists and scalars), ~4x faster than
    copy.deepcopy: a campaign of 10^5 jobs copies one per job."""
    if isinstance(v, dict):
        return {k: _tree_copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_tree_copy(x) for x in v]
    return v


def expand(camp: Campaign) -> list[Job]:
    """All jobs of a campaign, each with its resolved configuration and stable id.
    A value that makes an invalid configuration raises a one-line ConfigError naming the
    sweep and the key; two jobs with the same resolved configuration are an error too."""
    pre = f"{camp.source}: "
    jobs: list[Job] = []
    seen: dict[str, int] = {}
    base = _apply(camp.base, camp.set)
    try:
        base_cfg = resolve(base)    # each point then converts its swept values only
    except ConfigError:
        base_cfg = None             # (the base alone may be incomplete: whole points)
    jobs_dir = camp.output / JOBS_DIR
    templates = _BaseJson(base_cfg, list(dict.fromkeys([*camp.swept_keys, "specimen.seed"]))) \
        if base_cfg is not None else None
    memo: dict = {}
    for p, vals in enumerate(_points(camp)):
        try:
            cfg = resolve_changed(base_cfg, vals, memo) if base_cfg is not None else None
            from_base = cfg is not None     # differs from the base in the swept keys only
            if cfg is None:
                cfg = resolve(_apply(base, vals))
        except ConfigError as e:
            msg = str(e)
            key = next((k for k in vals if msg.startswith(k)), None)
            if key is None and vals:
                key = next(iter(vals))
            where = _sweep_where(camp, key) if key else "set"
            shown = "" if not vals else " (point " + ", ".join(
                f"{k}={_written(v)}" for k, v in vals.items()) + ")"
            raise ConfigError(f"{pre}{where}: {msg}{shown}") from None
        seed0 = cfg["specimen"]["seed"]
        hash_of = config_hash_by_seed(cfg) if camp.repeats > 1 and not from_base else None
        for r in range(camp.repeats):
            # repeats differ in their specimen only: they share the other sections
            # (job configs are read-only; the manifest stores each as JSON)
            c = {**cfg, "specimen": _tree_copy(cfg["specimen"])} if camp.repeats > 1 \
                else cfg
            if not camp.seed_swept:
                c["specimen"]["seed"] = seed0 + r
            if from_base:
                jid = templates.hash(templates.values(c))
            else:
                jid = hash_of(c["specimen"]["seed"]) if hash_of else config_hash(c)
            if jid in seen:
                other = jobs[seen[jid]]
                raise ConfigError(
                    f"{pre}{_sweep_where(camp, next(iter(vals), 'set'))}: two jobs have the "
                    f"same configuration ({other.label} and "
                    f"{', '.join(f'{k}={_written(v)}' for k, v in vals.items())}); "
                    f"remove the duplicate value")
            seen[jid] = len(jobs)
            jobs.append(Job(index=len(jobs), job_id=jid, point=p, repeat=r,
                            seed=c["specimen"]["seed"], values=dict(vals), config=c,
                            out_dir=jobs_dir / jid, mpi_ranks=camp.mpi_ranks,
                            base_json=templates if from_base else None))
    return jobs


# ---------------------------------------------------------------- manifest

def _unit_suffix(key: str) -> str:
    f = FIELDS[key]
    if not f.is_quantity or f.kind == "dimensionless":
        return ""
    unit = DIMENSIONS[f.kind][1].split(" ")[0]
    unit = unit.replace("/", "_per_").replace("^", "")
    return "_" + unit


def swept_column(key: str) -> str:
    """Manifest column of a swept key: the dotted key with its internal unit,
    e.g. material.youngs_modulus_MPa, ball.drop_height_mm, specimen.cracks.count."""
    return key + _unit_suffix(key)


def _cfg_value(cfg: dict, key: str):
    node = cfg
    for part in key.split("."):
        node = node[part]
    if isinstance(node, list):
        return json.dumps(node)
    return node


def manifest_frame(camp: Campaign, jobs: list[Job], with_config: bool = True):
    """The job manifest as a DataFrame: job_id, index, point, repeat, seed, one column per
    swept key (resolved value, internal unit in the name), label, experiment, mpi_ranks,
    out_dir, config_json (the resolved configuration; left out without `with_config`)."""
    import pandas as pd

    keys = camp.swept_keys
    rows = []
    for j in jobs:
        row = {"job_id": j.job_id, "index": j.index, "point": j.point, "repeat": j.repeat,
               "seed": j.seed}
        for k in keys:
            row[swept_column(k)] = _cfg_value(j.config, k)
        row.update({"label": j.label, "experiment": j.config.get("experiment", "silc"),
                    "mpi_ranks": j.mpi_ranks, "out_dir": str(j.out_dir)})
        rows.append(row)
    swept = [swept_column(k) for k in keys]
    # a swept `experiment` is already a column of its own; keep it once, among the swept
    cols = (["job_id", "index", "point", "repeat", "seed"] + swept
            + [c for c in ("label", "experiment", "mpi_ranks", "out_dir") if c not in swept])
    df = pd.DataFrame(rows, columns=cols)
    for c in ("index", "point", "repeat", "seed", "mpi_ranks"):
        df[c] = df[c].astype("int64")
    if with_config:
        df["config_json"] = config_jsons(jobs)
    return df


def config_jsons(jobs: list[Job]) -> list[str]:
    """The manifest's config_json of each job (repeats of a point differ in the seed only:
    one JSON template per point)."""
    as_json: dict = {}
    out = []
    for j in jobs:
        if j.base_json is not None:
            out.append(j.base_json.json(j.base_json.values(j.config)))
            continue
        if j.point not in as_json:
            as_json = {j.point: seed_json_template(j.config, sort_keys=True)}
        out.append(as_json[j.point](j.config["specimen"]["seed"]))
    return out


MANIFEST_ROW_GROUP = 5000     # jobs per Parquet row group: the configs' JSON, chunk by chunk


def campaign_info(camp: Campaign, jobs: list[Job]) -> dict:
    """campaign.json: what aggregate/report need to know about the study."""
    return {"name": camp.name, "description": camp.description, "source": camp.source,
            "n_jobs": len(jobs), "n_points": camp.n_points, "repeats": camp.repeats,
            "swept": {k: swept_column(k) for k in camp.swept_keys},
            "set": {k: _written(v) for k, v in camp.set.items()},
            "output": str(camp.output), "manifest": str(camp.manifest_path),
            "jobs_dir": str(camp.output / JOBS_DIR)}


def write_manifest(camp: Campaign, jobs: list[Job], path=None) -> Path:
    """Write the manifest atomically (temporary name, then rename): jobs.parquet in the
    campaign's output folder (or `path`: .parquet, .csv or .json), plus campaign.json and
    campaign.yaml (the file as written) beside the default one. Returns the path."""
    from ..layout import write_parquet_chunks
    from .store import atomic_write_text

    default = path is None
    path = Path(camp.manifest_path if default else path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".json", ".parquet", ".pq", ""):
        raise ConfigError(f"--out {path}: write the manifest as .parquet, .csv or .json")
    path.parent.mkdir(parents=True, exist_ok=True)
    # the small columns of every job at once (their types are the whole campaign's), the
    # configs' JSON (most of the bytes) one row group at a time
    df = manifest_frame(camp, jobs, with_config=False)
    if suffix in (".parquet", ".pq", ""):
        n = MANIFEST_ROW_GROUP
        write_parquet_chunks(
            (df.iloc[i:i + n].assign(config_json=config_jsons(jobs[i:i + n]))
             for i in range(0, max(len(jobs), 1), n)), path)
    else:
        df["config_json"] = config_jsons(jobs)
        atomic_write_text(path, df.to_csv(index=False) if suffix == ".csv"
                          else df.to_json(orient="records", indent=1))
    if default:
        atomic_write_text(camp.output / "campaign.json",
                          json.dumps(campaign_info(camp, jobs), indent=1))
        import yaml

        atomic_write_text(camp.output / "campaign.yaml",
                          yaml.safe_dump(camp.raw, sort_keys=False, allow_unicode=True))
    return path


def read_manifest(path):
    """The manifest DataFrame (a jobs.parquet file, or a results folder holding one)."""
    import pandas as pd

    p = Path(path)
    if p.is_dir():
        p = p / MANIFEST_NAME
    if not p.is_file():
        raise ConfigError(f"manifest not found: {p} (write it with silcsim expand or run)")
    try:
        check_binary(p, "parquet")
        return pd.read_parquet(p)
    except BinaryReadError as e:
        raise ConfigError(f"manifest {e}") from None
    except Exception as e:  # noqa: BLE001 - any unreadable file is the user's problem here
        raise ConfigError(f"{p}: not a job manifest ({e.__class__.__name__}: "
                          f"{str(e).splitlines()[0] if str(e) else ''})") from None


JOB_ID = re.compile(r"[0-9a-f]{12}")


def manifest_jobs(df, results_dir=None) -> list[dict]:
    """Manifest rows as plain dicts (job_id, index, out_dir, config, mpi_ranks, label).

    With `results_dir` (the folder holding the manifest) every row is checked before
    anything runs: a job id is 12 hex digits (a config hash) and its folder is exactly
    <results_dir>/jobs/<job id>; anything else (a hand-edited or crafted manifest) is a
    one-line error, so no job can write into or clear a folder outside the results."""
    out = []
    jobs_dir = (Path(results_dir) / JOBS_DIR).resolve() if results_dir is not None else None
    for r in df[["job_id", "index", "out_dir", "config_json", "mpi_ranks", "label"]].itertuples(
            index=False):
        if jobs_dir is not None:
            jid = str(r.job_id)
            if not JOB_ID.fullmatch(jid):
                raise ConfigError(f"manifest: job id {jid!r} (index {r.index}) is not a "
                                  f"12-digit hex config hash; rewrite the manifest with "
                                  f"silcsim expand")
            if Path(str(r.out_dir)).resolve() != jobs_dir / jid:
                raise ConfigError(f"manifest: job {jid} (index {r.index}) has out_dir "
                                  f"{r.out_dir!r}, not {jobs_dir / jid}; rewrite the "
                                  f"manifest with silcsim expand")
        out.append({"job_id": r.job_id, "index": int(r.index), "out_dir": r.out_dir,
                    "config_json": r.config_json, "mpi_ranks": int(r.mpi_ranks),
                    "label": r.label})
    return out
