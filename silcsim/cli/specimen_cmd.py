"""`silcsim specimen CONFIG.yaml --out spec.geo|spec.vtu|spec.npz [--json]`."""
from __future__ import annotations

import math
from pathlib import Path

import click

from ..errors import ConfigError, SilcsimError
from ..layout import strict_dumps as _json

_OUT_TYPES = (".geo", ".vtu", ".npz")


def _fallback_load(path: Path, overrides) -> dict:
    """Plain YAML (no units/schema) when silcsim.config is not available."""
    import yaml

    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        first = str(e).splitlines()[0] if str(e) else "syntax error"
        raise ConfigError(f"{path}: not valid YAML ({first})") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a mapping of settings at the top level")
    for o in overrides:
        if "=" not in o:
            raise ConfigError(f"--set {o}: expected KEY=VALUE, e.g. specimen.seed=3")
        key, value = o.split("=", 1)
        node = raw
        parts = key.strip().split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {o}: {p} is not a mapping")
        node[parts[-1]] = yaml.safe_load(value)
    return raw


def load_specimen_block(path: Path, overrides=()) -> dict:
    """The resolved `specimen:` block of a configuration file."""
    try:
        from ..config import load_config
    except ImportError:
        load_config = None
    if load_config is not None:
        cfg = load_config(str(path), list(overrides))
    else:
        cfg = _fallback_load(path, overrides)
    block = cfg.get("specimen") or {}
    if not isinstance(block, dict):
        raise ConfigError(f"{path}: 'specimen' must be a mapping of specimen settings")
    return block


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@click.command("specimen", short_help="Build a specimen and write it as .geo, .vtu or .npz.")
@click.argument("config", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "-o", "out", required=True,
              type=click.Path(dir_okay=False, path_type=Path),
              help="output file: .geo (ESyS-Particle), .vtu (ParaView) or .npz (silcsim)")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="override a config key, e.g. --set specimen.resolution=0.064 (repeatable)")
@click.option("--json", "as_json", is_flag=True, help="print the specimen's figures as JSON")
def specimen(config: Path, out: Path, overrides, as_json: bool):
    """Build the specimen of CONFIG (pack, bond, tag the rod band, phases, cracks) and
    write it to OUT.

    \b
    Example:
      silcsim specimen configs/demo.yaml --out demo.vtu --set specimen.seed=2"""
    from ..specimen import build_specimen, save_specimen, summary

    if not config.is_file():
        raise SilcsimError(f"{config}: configuration file not found")
    if out.suffix.lower() not in _OUT_TYPES:
        raise SilcsimError(f"--out {out}: unknown output type {out.suffix or '(none)'!r}; "
                           "use .geo, .vtu or .npz")
    if not out.parent.exists():
        raise SilcsimError(f"--out {out}: folder {out.parent} does not exist")
    block = load_specimen_block(config, overrides)
    spec = build_specimen(block, base_dir=config.parent)
    save_specimen(spec, out)
    s = summary(spec)
    if as_json:
        click.echo(_json({k: _clean(v) for k, v in s.items()}))
    else:
        msg = (f"wrote {out}: {s['n_particles']:,} particles, {s['n_bonds']:,} bonds, "
               f"solid fraction {s['solid_fraction']:.3f}, coordination "
               f"{s['coordination_number']:.2f}, Rmax {s['r_max_mm']:.4g} mm, "
               f"packed in {s['pack_seconds']:.1f} s")
        if spec.meta.get("n_cracks"):
            msg += f"; {spec.meta['n_cracks']} cracks, Da {s['damage_pct']:.2f} %"
        if spec.meta.get("grade", 0) > 0:
            msg += f"; grade {s['grade_achieved']:.3f}"
        click.echo(msg)
