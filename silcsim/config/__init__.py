"""silcsim.config: YAML configurations with units, defaults and validation.

    from silcsim.config import load_config
    cfg = load_config("configs/demo.yaml", ["specimen.resolution=0.064"])

Every key, its default and its allowed values are in one table (schema.SCHEMA), from
which DEFAULTS, the validation in resolve() and docs/config.md are derived. Resolved
configs are plain nested dicts in internal units (mm, ms, N, g, MPa, g/mm^3, mm/ms^2,
kHz); bad input raises a one-line silcsim.errors.ConfigError naming the key.
"""
from .loader import (
                     config_hash,
                     deep_merge,
                     dump_yaml,
                     flat_list,
                     flatten,
                     load_config,
                     load_raw,
                     parse_override,
                     resolve,
                     set_dotted,
)
from .schema import DEFAULTS, FIELDS, SCHEMA, SECTIONS, Field, schema_markdown
from .units import DIMENSIONS, parse_quantity

__all__ = [
    "DEFAULTS", "SCHEMA", "FIELDS", "SECTIONS", "Field", "DIMENSIONS",
    "parse_quantity", "load_raw", "set_dotted", "parse_override", "resolve", "load_config",
    "flatten", "flat_list", "config_hash", "dump_yaml", "deep_merge", "schema_markdown",
]
