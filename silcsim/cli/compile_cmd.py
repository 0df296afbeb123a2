"""`silcsim compile`: fill the kernel cache before runs need it (thin click layer)."""
from __future__ import annotations

from pathlib import Path

import click

from ..errors import SilcsimError


@click.command("compile", short_help="Compile the engine for this machine (fill the cache).")
@click.argument("files", nargs=-1, type=click.Path(dir_okay=False))
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="override a config value")
def compile_cmd(files, overrides):
    """Compile (or load from the cache) the kernels the runs of FILES use - configs or
    campaigns - so that later runs on this kind of CPU start at once. On a cluster, run
    it once on a compute node (or as a one-task job) before an array: every task then
    loads the cache instead of compiling. The cache folder is
    $SILCSIM_CACHE_DIR (default ~/.cache/silcsim), per source version and CPU model.

    \b
    Example:
      silcsim compile campaigns/cracks-thesis.yaml"""
    from ..campaign import expand, load_campaign
    from ..config import load_config
    from ..config.loader import read_mapping
    from ..experiments.warmup import cache_dir, warm_up_jobs

    if not files:
        raise click.UsageError("give the configs or campaigns whose runs to compile for")
    configs = []
    for f in files:
        p = Path(f)
        if not p.is_file():
            raise SilcsimError(f"compile: {f}: no such file")
        doc, _, _ = read_mapping(p, "config or campaign", "a config's sections or a "
                                 "campaign's base:, grid:, ...")   # bounded, one-line errors
        is_campaign = any(k in doc for k in ("grid", "zip", "repeats", "base"))
        if is_campaign and "experiment" not in doc:
            camp = load_campaign(p, output="/tmp/silcsim-compile", overrides=list(overrides))
            configs += [j.config for j in expand(camp)]
        else:
            configs.append(load_config(p, list(overrides)))
    seconds = warm_up_jobs(configs, echo=click.echo)
    click.echo(f"engine ready in {cache_dir()}" + (f" (compiled in {seconds:.0f} s)"
                                                   if seconds else " (already compiled)"))
