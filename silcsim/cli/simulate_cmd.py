"""`silcsim simulate`: one virtual test from a YAML file."""
from __future__ import annotations

import time
from pathlib import Path

import click

from ..errors import SilcsimError
from ..layout import strict_dumps as _json
from ._common import threads_option

_HEADLINE = [("fracture_force_N", "fracture force", "N"),
             ("time_of_peak_ms", "time of peak", "ms"),
             ("stiffness_N_per_mm", "stiffness", "N/mm"),
             ("fracture_energy_mJ", "fracture energy", "mJ"),
             ("broken_bonds_end_pct", "broken bonds (end)", "%"),
             ("n_fragments", "fragments", ""),
             ("specific_input_energy_kWh_per_t", "Ecs", "kWh/t"),
             ("t10_pct", "t10", "%"),
             ("n_impacts", "impacts", ""),
             ("impacts_to_fracture", "impacts to fracture", ""),
             ("stop_time_after_peak_ms", "stopped", "ms after the peak"),
             ("wall_time_s", "wall time", "s")]


def _refuse_earlier_results(out: Path) -> None:
    """A folder with a finished or a checkpointed run is not overwritten silently."""
    from ..layout import CHECKPOINT, SUMMARY

    if (out / SUMMARY).exists():
        raise SilcsimError(f"simulate: {out} holds the results of an earlier run "
                           f"({SUMMARY}); give another --out, or --force to replace them")
    if (out / CHECKPOINT).exists():
        raise SilcsimError(f"simulate: {out} holds a checkpointed run; continue it with "
                           f"--resume {out}, or --force to start again")


@click.command("simulate", short_help="Run one virtual test into a results folder.")
@click.argument("config", required=False, type=click.Path(dir_okay=False))
@click.option("--out", "-o", "out", type=click.Path(file_okay=False), help="output folder")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="override a config value, e.g. --set specimen.resolution=0.064")
@click.option("--checkpoint-every", type=int, default=None, help="steps between checkpoints")
@click.option("--resume", "resume", type=click.Path(file_okay=False), default=None,
              help="continue the killed run in this folder")
@threads_option()
@click.option("--quiet", is_flag=True, help="no progress bar")
@click.option("--force", is_flag=True,
              help="write into a folder that holds another run's results (replacing them)")
@click.option("--json", "as_json", is_flag=True, help="print the summary as one JSON object")
def simulate(config, out, overrides, checkpoint_every, resume, threads, quiet, force,
             as_json):
    """Run one virtual test (SILC by default) and write Parquet results to --out.

    \b
    Example:
      silcsim simulate configs/demo.yaml --out runs/demo-1 --set specimen.seed=3"""
    from ..config import load_config
    from ..experiments import run_job

    overrides = list(overrides)
    if threads is not None:
        overrides.append(f"run.threads={threads}")
    if resume:
        out = resume
        cfg_file = Path(resume) / "config.yaml"
        if not cfg_file.exists():
            raise SilcsimError(f"--resume: {resume} holds no config.yaml from an earlier run")
        cfg = load_config(cfg_file, overrides)
    else:
        if not config:
            raise click.UsageError("give a CONFIG file (or --resume DIR)")
        if not out:
            raise click.UsageError("give --out DIR for the results")
        if not Path(config).exists():
            raise SilcsimError(f"simulate: config file {config} not found")
        cfg = load_config(config, overrides)
        if not force:
            _refuse_earlier_results(Path(out))
    from ..engine.mpi import world
    comm = world()   # None unless started by mpiexec / srun with several ranks
    if comm is not None and cfg.get("experiment", "silc") != "silc":
        raise SilcsimError(f"simulate: the MPI decomposition runs the silc experiment only; "
                           f"run '{cfg.get('experiment')}' without mpiexec")
    from ..experiments.warmup import announce, is_warm, mark_warm, precompile

    cold = not is_warm(cfg)
    compile_s = None
    if cold and (comm is None or comm.Get_rank() == 0):
        announce()
        if comm is None:
            t0 = time.perf_counter()
            if precompile([cfg]):    # on every core; the run compiles anything left
                compile_s = time.perf_counter() - t0
    try:
        row = run_job(cfg, out, progress=False if quiet else None, resume=bool(resume),
                      checkpoint_every=checkpoint_every)
    except Exception as e:
        if comm is None or isinstance(e, SilcsimError):
            raise   # a SilcsimError is raised on every rank alike
        import traceback
        traceback.print_exc()
        comm.Abort(1)   # one rank failed: do not leave the others waiting
    if cold and (comm is None or comm.Get_rank() == 0):
        mark_warm(cfg, compile_s)
    if comm is not None and comm.Get_rank() != 0:
        return   # rank 0 reports
    if as_json:
        click.echo(_json({k: v for k, v in row.items() if not k.startswith("config.")},
                              default=float))
        return
    click.echo(f"results in {out}")
    for key, label, unit in _HEADLINE:
        v = row.get(key)
        if key == "t10_pct" and v is not None and not row.get("t10_resolved", True):
            unit += " (not resolved: sieve finer than the spheres)"
        if key.startswith("specific_input") and str(row.get("input_energy_source", "")
                                                    ).startswith("work"):
            unit += " (work of the prescribed ball)"
        if key == "stop_time_after_peak_ms":
            unit += f" ({row.get('stop_reason')})"
        if key == "impacts_to_fracture" and "n_impacts" in row and v != v:   # NaN
            v = "none"
        if isinstance(v, float):
            click.echo(f"  {label:20s} {v:12.4g} {unit}")
        elif v is not None:
            click.echo(f"  {label:20s} {v:>12} {unit}")
