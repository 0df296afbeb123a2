"""Reading, merging, overriding, validating and fingerprinting configurations."""
from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import os
import re
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

import yaml

from ..errors import ConfigError
from .schema import DEFAULTS, FIELDS, PATH_KEYS, SCHEMA, SECTIONS, Field
from .units import DIMENSIONS, parse_quantity
from .units import kind_name as _kind

__all__ = ["load_raw", "set_dotted", "parse_override", "resolve", "load_config", "flatten",
           "config_hash", "dump_yaml", "deep_merge"]


# ------------------------------------------------------------------------ YAML

class _Loader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys and reads 1e-5 (YAML 1.2) as a float."""


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    seen: dict = {}
    for key_node, _value in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            first = seen.setdefault(key, key_node.start_mark.line + 1)
        except TypeError:
            raise ConfigError(f"{loader.name}:{key_node.start_mark.line + 1}: "
                              f"a key must be a name, not a list or mapping") from None
        if first != key_node.start_mark.line + 1:
            raise ConfigError(f"{loader.name}:{key_node.start_mark.line + 1}: key '{key}' is "
                              f"given twice (first on line {first})")
    return yaml.SafeLoader.construct_mapping(loader, node, deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\d+(?:\.\d*)?|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."))


MAX_YAML_BYTES = 4_000_000      # a config or campaign is a few kB; 4 MB is not one
MAX_YAML_DEPTH = 40             # nesting of mappings and lists (the schema uses 4)
MAX_YAML_NODES = 200_000        # scalars, mappings and lists in one document
MAX_YAML_ALIASES = 200          # *references to &anchors (expanded by merges and copies)


def check_yaml_shape(text: str, name: str) -> None:
    """Refuse, before building anything, a document too deep, too large or with too many
    aliases to be a configuration (the parser's event stream: no recursion, bounded)."""
    depth = nodes = aliases = 0
    loader = _Loader(text)
    try:
        while loader.check_event():
            ev = loader.get_event()
            if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                nodes += 1
                if depth > MAX_YAML_DEPTH:
                    raise ConfigError(f"{name}:{ev.start_mark.line + 1}: nested more than "
                                      f"{MAX_YAML_DEPTH} levels deep; a configuration "
                                      f"is a few levels of key: value")
            elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
            elif isinstance(ev, yaml.ScalarEvent):
                nodes += 1
            elif isinstance(ev, yaml.AliasEvent):
                aliases += 1
                if aliases > MAX_YAML_ALIASES:
                    raise ConfigError(f"{name}:{ev.start_mark.line + 1}: more than "
                                      f"{MAX_YAML_ALIASES} *aliases; write the values out")
            if nodes > MAX_YAML_NODES:
                raise ConfigError(f"{name}: more than {MAX_YAML_NODES:,} values; not a "
                                  f"configuration")
    finally:
        loader.dispose()


def _yaml_load(text: str, name: str):
    loader = None
    try:
        if len(text) > MAX_YAML_BYTES:
            raise ConfigError(f"{name}: {len(text):,} characters; a configuration is a few "
                              f"kB (limit {MAX_YAML_BYTES:,})")
        check_yaml_shape(text, name)
        loader = _Loader(text)
        loader.name = name
        return loader.get_single_data()
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f"{name}:{mark.line + 1}:{mark.column + 1}" if mark else name
        what = e.problem or e.context or "invalid YAML"
        raise ConfigError(f"{where}: YAML syntax error: {what}") from None
    except yaml.reader.ReaderError as e:
        raise ConfigError(f"{name}: character {e.character!r} at position {e.position} is "
                          f"not allowed in YAML text (a binary file, or a NUL byte?)") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{name}: YAML error: {str(e).splitlines()[0]}") from None
    except RecursionError:
        raise ConfigError(f"{name}: nested too deeply to be a configuration") from None
    finally:
        if loader is not None:
            loader.dispose()


# ---------------------------------------------------------------- raw loading

def deep_merge(base: Mapping, over: Mapping) -> dict:
    """A new dict: `over` laid onto `base`; nested mappings merge, anything else replaces
    (a null over a mapping keeps the mapping: an empty section changes nothing)."""
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        elif v is None and isinstance(out.get(k), Mapping):
            continue
        else:
            out[k] = copy.deepcopy(v)
    return out


def _absolute(value, folder: Path):
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if isinstance(value, str) and value.strip():
        p = os.path.expanduser(value.strip())
        if not os.path.isabs(p):
            p = os.path.normpath(os.path.join(folder, p))
        return p
    return value


def _absolutize_paths(data: dict, folder: Path) -> None:
    for key in PATH_KEYS:
        node, parts = data, key.split(".")
        for part in parts[:-1]:
            node = node.get(part) if isinstance(node, Mapping) else None
        if isinstance(node, dict) and parts[-1] in node:
            node[parts[-1]] = _absolute(node[parts[-1]], folder)


def read_text_file(path: Path, name: str, kind: str, limit: int = MAX_YAML_BYTES) -> str:
    """A text file as str, bounded (layout.read_text_bounded): larger than `limit` bytes,
    binary (a NUL byte) or not UTF-8 is a one-line ConfigError that says where."""
    from ..layout import TextReadError, read_text_bounded

    try:
        return read_text_bounded(path, limit)
    except OSError as e:
        raise ConfigError(f"{name}: cannot read the {kind} file ({e.strerror or e})") from None
    except TextReadError as e:
        if e.reason == "size":
            raise ConfigError(f"{name}: {e.size:,} bytes; a {kind} file is a few kB (limit "
                              f"{limit:,})") from None
        if e.reason == "nul":
            raise ConfigError(f"{name}: a NUL byte at offset {e.offset}: this is not a text "
                              f"{kind} file") from None
        raise ConfigError(f"{name}:{e.line}: byte 0x{e.byte:02x} is not UTF-8 text; save the "
                          f"{kind} file as UTF-8") from None


def read_mapping(source, kind: str, sections: str) -> tuple[dict, Path, str]:
    """A YAML file (path) or a mapping, as (a copy of the mapping, the folder relative paths
    are taken from, the name for messages). `kind` ("config", "campaign") and `sections`
    (what the top level holds) word the one-line errors."""
    if isinstance(source, Mapping):
        return copy.deepcopy(dict(source)), Path.cwd(), f"<{kind}>"
    if not isinstance(source, (str, os.PathLike)):
        raise ConfigError(f"{kind}: expected a file path or a mapping, got a {_kind(source)}")
    path = Path(os.path.expanduser(os.fspath(source)))
    name = os.fspath(source)
    if path.is_dir():
        raise ConfigError(f"{name}: is a folder, not a {kind} file")
    if not path.is_file():
        raise ConfigError(f"{kind} file not found: {name}")
    text = read_text_file(path, name, kind)
    data = _yaml_load(text, name)
    if data is None or data == {}:
        # an empty file would silently run every default: say so instead
        example = "campaigns/demo.yaml" if kind == "campaign" else "configs/demo.yaml"
        raise ConfigError(f"{name}: the {kind} file is empty; give its settings "
                          f"({sections}), e.g. start from {example}")
    if not isinstance(data, dict):
        raise ConfigError(f"{name}: expected a mapping ({sections}) at the top level, got a "
                          f"{_kind(data)}")
    return data, path.resolve().parent, name


def load_raw(source, _chain: tuple = ()) -> dict:
    """The configuration as written: a YAML file (path) or a dict, without defaults or unit
    conversion. Relative paths in it (specimen.mesh, specimen.from_geo) are made absolute
    relative to the file's folder (the working directory for a dict). A top-level
    `base: other.yaml` is loaded first and this config is deep-merged over it."""
    data, folder, name = read_mapping(source, "config", "specimen:, material:, ...")
    if not isinstance(source, Mapping):
        path = Path(os.path.expanduser(os.fspath(source)))
        _chain = _chain + (str(path.resolve()),)
    _absolutize_paths(data, folder)
    base = data.pop("base", None)
    if base is not None:
        if not isinstance(base, (str, os.PathLike)) or not os.fspath(base).strip():
            raise ConfigError(f"{name}: base: expected the path of another config file, "
                              f"got {base!r}")
        bpath = Path(_absolute(base, folder))
        if str(bpath.resolve()) in _chain:
            raise ConfigError(f"{name}: base: circular chain of bases through {base}")
        if not bpath.is_file():
            raise ConfigError(f"{name}: base: config file not found: {bpath}")
        data = deep_merge(load_raw(bpath, _chain), data)
    return data


# ------------------------------------------------------------------ overrides

def set_dotted(raw: dict, key: str, value) -> dict:
    """Set raw[a][b][c] = value for key "a.b.c", creating intermediate mappings; a mapping
    value is merged into an existing mapping. Returns raw (changed in place)."""
    if not isinstance(key, str) or not key or any(not p.strip() for p in key.split(".")):
        raise ConfigError(f"override: {key!r} is not a dotted key such as ball.drop_height")
    parts = [p.strip() for p in key.split(".")]
    node = raw
    for i, part in enumerate(parts[:-1]):
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        elif not isinstance(nxt, dict):
            raise ConfigError(f"{key}: cannot set it, {'.'.join(parts[:i + 1])} is a value, "
                              f"not a section")
        node = nxt
    last = parts[-1]
    if isinstance(value, Mapping) and isinstance(node.get(last), dict):
        node[last] = deep_merge(node[last], value)
    else:
        node[last] = copy.deepcopy(value)
    return raw


def parse_override(text: str) -> tuple[str, object]:
    """"a.b=value" -> ("a.b", value), the value read as YAML ("10 mm" stays a string,
    "3" -> 3, "[1,2]" -> [1, 2], "true" -> True, "" -> None)."""
    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"override {text!r}: expected key.path=value, "
                          f"e.g. specimen.resolution=0.064")
    key, _, val = text.partition("=")
    key = key.strip()
    if not key or any(not p.strip() for p in key.split(".")):
        raise ConfigError(f"override {text!r}: expected key.path=value, "
                          f"e.g. specimen.resolution=0.064")
    try:
        value = _yaml_load(val, f"--set {key}")
    except ConfigError:
        value = val.strip()
    return key, value


# ------------------------------------------------------------------ resolving



_CHILDREN: dict[str, list[str]] = {s: [] for s in SECTIONS}
for _f in SCHEMA:
    _CHILDREN[_f.section].append(_f.name)
for _s in SECTIONS:
    if _s:
        _CHILDREN[_s.rpartition(".")[0]].append(_s.rpartition(".")[2])
_ALL_KEYS = list(FIELDS) + [s for s in SECTIONS if s]


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def shown_key(name) -> str:
    """A key as an error message shows it: as written, or quoted (repr) where it holds a
    line break or another unprintable character (the message stays one line)."""
    name = str(name)
    return name if name.isprintable() else repr(name)


def _unknown(prefix: str, name: str) -> ConfigError:
    full = _join(prefix, shown_key(name))
    siblings = _CHILDREN[prefix]
    close = difflib.get_close_matches(name, siblings, n=1, cutoff=0.6)
    if close:
        return ConfigError(f"{full}: unknown key; did you mean {_join(prefix, close[0])}?")
    # the right name in the wrong section?
    elsewhere = [k for k in _ALL_KEYS if k.rpartition(".")[2] == name]
    if not elsewhere:
        lasts = {k.rpartition(".")[2]: k for k in _ALL_KEYS}
        close = difflib.get_close_matches(name, list(lasts), n=1, cutoff=0.75)
        elsewhere = [lasts[close[0]]] if close else []
    if elsewhere:
        return ConfigError(f"{full}: unknown key; did you mean {elsewhere[0]}?")
    where = f"in {prefix}" if prefix else "at the top level"
    return ConfigError(f"{full}: unknown key; valid keys {where}: {', '.join(siblings)}")


def _check_keys(raw: Mapping, prefix: str) -> None:
    for name, value in raw.items():
        if not isinstance(name, str):
            raise ConfigError(f"{_join(prefix, str(name))}: keys must be names, got {name!r}")
        full = _join(prefix, name)
        if full == "base":
            raise ConfigError("base: only a config file can name a base (load it with "
                              "load_config / load_raw)")
        if full in SECTIONS:
            if value is None:
                continue
            if not isinstance(value, Mapping):
                raise ConfigError(f"{full}: is a section (keys "
                                  f"{', '.join(_CHILDREN[full])}), not a value; got {value!r}")
            _check_keys(value, full)
        elif full not in FIELDS:
            raise _unknown(prefix, name)


def _lookup(raw: Mapping, key: str):
    node = raw
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False, None
        node = node[part]
    return True, node


def _shown(raw) -> str:
    if isinstance(raw, str):
        return repr(raw)
    if isinstance(raw, float):
        return f"{raw:g}"
    return repr(raw)


def _describe_range(f: Field) -> str:
    lo, lo_open, hi, hi_open = f.bounds
    if lo is not None and hi is not None:
        if lo == 0 and hi == 1 and not lo_open and not hi_open:
            return "between 0 and 1"
        return (f"{'>' if lo_open else '>='} {lo:g} and {'<' if hi_open else '<='} {hi:g}")
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    return f"{'<' if hi_open else '<='} {hi:g}"


def _in_range(f: Field, x: float) -> bool:
    lo, lo_open, hi, hi_open = f.bounds
    if lo is not None and (x < lo or (lo_open and x == lo)):
        return False
    if hi is not None and (x > hi or (hi_open and x == hi)):
        return False
    return True


def _check_range(f: Field, x, raw, key: str):
    if x is not None and not _in_range(f, x):
        unit = ""
        if f.is_quantity and not isinstance(raw, str) and f.kind != "dimensionless":
            unit = " " + DIMENSIONS[f.kind][1].split(" ")[0]
        hint = _RANGE_HINTS.get(f.key, "")
        raise ConfigError(f"{key}: must be {_describe_range(f)}{hint}, got {_shown(raw)}{unit}")
    return x


_RANGE_HINTS = {
    "specimen.resolution": " (it is Rmax / L: e.g. 0.032 for 45,000 spheres in a 10 mm "
                           "cylinder)",
    "specimen.radius_ratio": " (Rmax / Rmin)",
    "material.poisson_ratio": "",
    "run.dt_factor": " (a fraction of the critical time step)",
    "specimen.phases.grade": " (a volume fraction: 0.25 or '25 %')",
}


def _to_int(value, key: str) -> int:
    if isinstance(value, bool):
        raise ConfigError(f"{key}: expected a whole number, got {value!r}")
    if isinstance(value, int):
        return value
    x = value
    if isinstance(value, str):
        try:
            x = float(value.strip())
        except ValueError:
            raise ConfigError(f"{key}: expected a whole number, got {value!r}") from None
    if isinstance(x, float):
        if math.isfinite(x) and x == int(x):
            return int(x)
        raise ConfigError(f"{key}: expected a whole number, got {_shown(value)}")
    raise ConfigError(f"{key}: expected a whole number, got a {_kind(value)}")


def _scalar(f: Field, value, key: str):
    """Convert one (non-null) scalar of field f; range-checked."""
    k = f.kind
    if f.is_quantity:
        return _check_range(f, parse_quantity(value, k, key), value, key)
    if k == "int":
        return _check_range(f, _to_int(value, key), value, key)
    if k == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {_shown(value)}")
        return value
    if k == "str":
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise ConfigError(f"{key}: expected text, got a {_kind(value)}")
        return str(value)
    if k == "enum":
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected one of {', '.join(f.choices)}, "
                              f"got {_shown(value)}")
        v = value.strip().lower()
        if v not in f.choices:
            close = difflib.get_close_matches(v, f.choices, n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ConfigError(f"{key}: {value!r} is not one of {', '.join(f.choices)}{hint}")
        return v
    if k == "path":
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(f"{key}: expected a file path, got {_shown(value)}")
        p = _absolute(value, Path.cwd())
        if not os.path.isfile(p):
            raise ConfigError(f"{key}: file not found: {p}")
        return p
    raise AssertionError(k)


def _convert(f: Field, value):
    key = f.key
    if value is None:
        if f.nullable:
            return None
        raise ConfigError(f"{key}: missing value; {_need(f)}")
    if f.is_list:
        if isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, list):
            if f.items and not f.repeat:
                raise ConfigError(f"{key}: expected a list of {f.items} values, "
                                  f"got {_shown(value)}")
            value = [value] * (f.items or 1)
        if f.items and len(value) != f.items:
            raise ConfigError(f"{key}: expected a list of {f.items} values, got {len(value)}")
        out = []
        for i, item in enumerate(value):
            if item is None:
                raise ConfigError(f"{key}[{i}]: missing value; {_need(f)}")
            out.append(_scalar(f, item, f"{key}[{i}]"))
        return out
    if isinstance(value, (list, tuple, Mapping)):
        raise ConfigError(f"{key}: expected a single value, got a {_kind(value)}; {_need(f)}")
    return _scalar(f, value, key)


def _need(f: Field) -> str:
    if f.is_quantity:
        _, internal, example, _ = DIMENSIONS[f.kind]
        if f.kind == "dimensionless":
            return f"give a number such as {_md_value(f.default) or example}"
        return f"give a {f.kind} such as '{example}' (or a number in {internal.split(' ')[0]})"
    return {"int": "give a whole number", "bool": "give true or false", "str": "give a text",
            "enum": "give one of " + ", ".join(f.choices), "path": "give a file path"}[f.kind]


def _md_value(v):
    if isinstance(v, list):
        return "[" + ", ".join(str(x) for x in v) + "]"
    return "" if v is None else str(v)


def _cross_checks(c: dict) -> None:
    s = c["specimen"]
    if s["from_geo"] is None:
        if s["shape"] == "box" and s["size"] is None:
            raise ConfigError("specimen.size: required for shape: box; give the edge lengths "
                              "[x, y, z], e.g. [10 mm, 10 mm, 10 mm]")
        if s["shape"] == "mesh" and s["mesh"] is None:
            raise ConfigError("specimen.mesh: required for shape: mesh; give the path of a "
                              "closed STL or OBJ surface")
    if s["r_min"] is not None and s["r_max"] is not None and s["r_min"] > s["r_max"]:
        raise ConfigError(f"specimen.r_min: must not exceed specimen.r_max "
                          f"({s['r_max']:g} mm), got {s['r_min']:g} mm")
    cr = s["cracks"]
    if cr["side_min"] > cr["side_max"]:
        raise ConfigError(f"specimen.cracks.side_min: must not exceed specimen.cracks.side_max "
                          f"({cr['side_max']:g} mm), got {cr['side_min']:g} mm")
    a, b = c["analysis"]["stiffness_range"]
    if not a < b:
        raise ConfigError(f"analysis.stiffness_range: must be increasing [from, to], "
                          f"got [{a:g}, {b:g}]")
    if c["run"]["stop"] == "fixed" and c["run"]["duration"] is None:
        raise ConfigError("run.duration: required when run.stop is fixed; give the time to "
                          "run after first contact, e.g. 0.35 ms (or use run.stop: adaptive)")
    ball = c["ball"]
    if ball["impacts"] > 1 and ball["mode"] != "dynamic":
        raise ConfigError(f"ball.impacts: {ball['impacts']} impacts need ball.mode: dynamic "
                          "(a kinematic ball never rebounds); set ball.mode: dynamic")
    if ball["speed"] is None and c.get("experiment", "silc") == "silc":
        if ball["mode"] == "kinematic" and ball["drop_height"] == 0:
            raise ConfigError("ball.drop_height: a kinematic ball needs a drop height > 0 "
                              "(or set ball.speed)")
        if c["gravity"] == 0 and ball["drop_height"] > 0:
            raise ConfigError("gravity: is 0, so ball.drop_height gives no impact speed; "
                              "set gravity > 0 or ball.speed")
    exp = c.get("experiment", "silc")
    if exp == "drop_weight":
        if ball["mode"] != "dynamic":
            raise ConfigError("ball.mode: a drop weight is a free body; set ball.mode: "
                              "dynamic for experiment: drop_weight")
        if ball["specific_energy"] is None and ball["speed"] is None and (
                c["gravity"] == 0 or ball["drop_height"] == 0):
            raise ConfigError("ball.specific_energy: the weight has no impact speed (gravity "
                              "or ball.drop_height is 0); give ball.specific_energy (e.g. 1 "
                              "kWh/t), ball.speed or a drop height under gravity")
    if ball["shape"] != "sphere" and exp != "drop_weight":
        raise ConfigError(f"ball.shape: {ball['shape']} is for experiment: drop_weight; the "
                          f"{exp} test's ball is a sphere")


def resolve(raw) -> dict:
    """A complete, validated configuration: `raw` laid over DEFAULTS, units converted to
    internal units. Returns a new plain nested dict; raises a one-line ConfigError naming the
    key on any problem."""
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ConfigError(f"config: expected a mapping of sections (specimen:, material:, ...),"
                          f" got a {_kind(raw)}")
    _check_keys(raw, "")
    out: dict = {}
    targets = _macro_targets(raw)
    for f in SCHEMA:
        present, value = _lookup(raw, f.key)
        if present and value is None and f.key in targets:
            present = False             # null beam value: it comes from material.macro
        v = _convert(f, value) if present else copy.deepcopy(_default(f))
        node = out
        for part in f.key.split(".")[:-1]:
            node = node.setdefault(part, {})
        node[f.name] = v
    _apply_macro(out, raw)
    _cross_checks(out)
    return out


def resolve_changed(base: dict, changes: Mapping, memo: dict | None = None) -> dict | None:
    """resolve() of a raw config whose resolution is `base`, with the dotted keys of
    `changes` (raw values) laid over it: only those values converted, then the cross
    checks. The sections not changed are shared with `base` (treat the result as
    read-only). None where it cannot be done that way (a key that is not a single field,
    material.macro in play): call resolve() on the whole raw config then. `memo`: a dict
    kept across the calls of one campaign (converted values by key and raw value). A
    campaign of 10^5 grid points resolves ~20x faster this way."""
    macro = base.get("material", {}).get("macro") or {}
    if any(v is not None for v in macro.values()):
        return None
    out = dict(base)
    for key, value in changes.items():
        f = FIELDS.get(key)
        if f is None or key.startswith(("material.macro.", "material.calibration")):
            return None
        parts = key.split(".")
        node = out
        for part in parts[:-1]:         # copy the path down to the changed value
            node[part] = dict(node[part])
            node = node[part]
        v = None
        try:        # the same value of a key converts to the same result (a grid's values)
            mk = (key, type(value), value)
            v = memo[mk] if memo is not None and mk in memo else None
        except TypeError:            # a list value: not hashable, converted each time
            mk = None
        if v is None:
            v = _convert(f, value)
            if memo is not None and mk is not None and not isinstance(v, list):
                memo[mk] = v
        node[parts[-1]] = v
    _cross_checks(out)
    return out


# beam key set by each macroscopic target (material.macro.<target>)
_MACRO = (("youngs_modulus", "youngs_modulus", "Eq. 6.1"), ("ucs", "cohesion", "Eq. 6.2"))


def _macro_targets(raw: Mapping) -> set:
    """The beam keys (material.youngs_modulus / material.cohesion) that a non-null
    material.macro target of `raw` will set."""
    keys = set()
    for target, beam, _eq in _MACRO:
        present, value = _lookup(raw, f"material.macro.{target}")
        if present and value is not None:
            keys.add(f"material.{beam}")
    return keys


def _apply_macro(out: dict, raw: Mapping) -> None:
    """Invert material.macro (if given) into the beam parameters, in place; a beam value
    given as well must agree with the inverted one (so a resolved config resolves to
    itself)."""
    m = out["material"]
    macro = m["macro"]
    if all(macro[t] is None for t, _b, _e in _MACRO):
        return
    from ..errors import SilcsimError
    from ..relations import THESIS, Calibration, invert_cohesion, invert_modulus

    if m["calibration"] is None:
        cal = THESIS
    else:
        try:
            cal = Calibration.load(m["calibration"])
        except SilcsimError as e:
            raise ConfigError(f"material.calibration: {e}") from None
    names = {"youngs_modulus": "material.macro.youngs_modulus", "ucs": "material.macro.ucs",
             "nu_b": "material.poisson_ratio", "tan_angle": "material.tan_angle"}
    for target, beam, eq in _MACRO:
        y = macro[target]
        if y is None:
            continue
        try:
            if target == "youngs_modulus":
                v = invert_modulus(y, m["poisson_ratio"], cal, names=names)
            else:
                v = invert_cohesion(y, m["tan_angle"], cal, names=names)
        except SilcsimError as e:
            msg = str(e)
            raise ConfigError(msg if msg.startswith("material.") else
                              f"material.macro.{target}: {msg}") from None
        present, given = _lookup(raw, f"material.{beam}")
        if present and given is not None and not math.isclose(m[beam], v, rel_tol=1e-9):
            raise ConfigError(
                f"material.{beam}: given ({m[beam]:g} MPa) together with "
                f"material.macro.{target} ({y:g} MPa, which gives {v:g} MPa by {eq}); give "
                f"one of them (material.{beam}: null drops a base file's value)")
        m[beam] = v


def _default(f: Field):
    node = DEFAULTS
    for part in f.key.split("."):
        node = node[part]
    return node


def load_config(source, overrides=()) -> dict:
    """load_raw(source), then the overrides ("a.b=value" strings, (key, value) pairs or a
    mapping of dotted keys), then resolve()."""
    raw = load_raw(source)
    if isinstance(overrides, str):
        overrides = [overrides]
    if isinstance(overrides, Mapping):
        items: Iterable = overrides.items()
    else:
        items = [parse_override(o) if isinstance(o, str) else tuple(o) for o in overrides]
    for key, value in items:
        set_dotted(raw, key, value)
    return resolve(raw)


# ------------------------------------------------------------ flat views, hashing

def flatten(cfg: Mapping, sep: str = ".") -> dict:
    """Dotted keys -> scalars (lists as JSON strings), e.g. for Parquet columns."""
    out: dict = {}

    def walk(node, prefix):
        for k, v in node.items():
            key = f"{prefix}{sep}{k}" if prefix else str(k)
            if isinstance(v, Mapping):
                walk(v, key)
            elif isinstance(v, (list, tuple)):
                out[key] = json.dumps(_plain(list(v)))
            else:
                out[key] = _plain(v)

    walk(cfg, "")
    return out


def flat_list(value, default: list) -> list:
    """A list-valued column written by `flatten` (JSON text) back as a list; `default`
    when it is missing or unreadable."""
    if isinstance(value, (list, tuple)):
        return list(value)
    try:
        back = json.loads(str(value))
    except (TypeError, ValueError):
        return list(default)
    return back if isinstance(back, list) and len(back) == len(default) else list(default)


_PLAIN_SCALARS = frozenset((str, int, float, bool, type(None)))


def _plain(v):
    t = type(v)
    if t in _PLAIN_SCALARS:         # (exact types first: a campaign hashes 10^5 configs)
        return v
    if t is dict:
        return {k if type(k) is str else str(k): _plain(x) for k, x in v.items()}
    if t is list:
        return [_plain(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, (list, dict, str)):  # numpy scalar
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    return v


def _json_default(o):
    """json.dumps' fallback: what _plain makes of a value that is not plain JSON."""
    if isinstance(o, Mapping):
        return {str(k): x for k, x in o.items()}
    if isinstance(o, tuple):
        return list(o)
    if hasattr(o, "item"):
        return o.item()
    raise TypeError(f"not a configuration value: {o!r}")


def config_hash(cfg: Mapping, exclude: Iterable[str] = ()) -> str:
    """12 hex characters: sha256 of the canonical JSON (sorted keys) of `cfg`, without
    the dotted keys in `exclude`."""
    if not exclude:     # dumped as it is (numpy scalars through _json_default): no copy
        text = json.dumps(cfg, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                          allow_nan=False, default=_json_default)
        return hashlib.sha256(text.encode()).hexdigest()[:12]
    data = _plain(dict(cfg))          # a fresh tree of plain values (no deepcopy needed)
    for key in exclude:
        parts = key.split(".")
        node = data
        for part in parts[:-1]:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(parts[-1], None)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _with_values(cfg: Mapping, keys, values) -> dict:
    """cfg with each dotted key of `keys` set to its value (only the paths copied)."""
    data = dict(cfg)
    for key, v in zip(keys, values):
        parts = key.split(".")
        node = data
        for part in parts[:-1]:
            node[part] = dict(node.get(part) or {})
            node = node[part]
        node[parts[-1]] = v
    return data


def json_template(cfg: Mapping, keys, **dumps) -> Callable[[list], str]:
    """A function values -> json.dumps(cfg with the dotted `keys` set to `values`,
    **dumps), for many value sets at the cost of one dump of cfg and a few small ones
    (the jobs of a campaign differ from its base in their swept keys and seed only)."""
    keys = list(keys)
    tokens = [f"@silcsim-value-{k}-7919@" for k in range(len(keys))]
    text = json.dumps(_with_values(cfg, keys, tokens), default=_json_default, **dumps)
    marks = [json.dumps(t, **dumps) for t in tokens]
    if any(text.count(m) != 1 for m in marks):     # cannot happen with a resolved config
        def slow(values) -> str:
            return json.dumps(_with_values(cfg, keys, values), default=_json_default,
                              **dumps)
        return slow
    # the text between the marks, in the order they appear (sorted keys: not the keys')
    order = sorted(range(len(keys)), key=lambda k: text.index(marks[k]))
    pieces, at = [], 0
    for k in order:
        i = text.index(marks[k])
        pieces.append(text[at:i])
        at = i + len(marks[k])
    pieces.append(text[at:])

    def fast(values) -> str:
        out = [pieces[0]]
        for n, k in enumerate(order):
            out.append(json.dumps(values[k], default=_json_default, **dumps))
            out.append(pieces[n + 1])
        return "".join(out)
    return fast


def seed_json_template(cfg: Mapping, **dumps) -> Callable[[int], str]:
    """A function seed -> json.dumps(cfg with specimen.seed = seed, **dumps), for many
    seeds at the cost of one dump (the repeats of a campaign point differ only there)."""
    tpl = json_template(cfg, ["specimen.seed"], **dumps)
    return lambda seed: tpl([int(seed)])


def config_hash_template(cfg: Mapping, keys) -> Callable[[list], str]:
    """values -> config_hash(cfg with the dotted `keys` set to `values`), the same 12
    characters at the cost of a few small dumps each (json_template)."""
    text = json_template(cfg, keys, sort_keys=True, separators=(",", ":"),
                         ensure_ascii=True, allow_nan=False)
    return lambda values: hashlib.sha256(text(values).encode()).hexdigest()[:12]


def config_hash_by_seed(cfg: Mapping) -> Callable[[int], str]:
    """seed -> config_hash(cfg with specimen.seed = seed), the same 12 characters."""
    h = config_hash_template(cfg, ["specimen.seed"])
    return lambda seed: h([int(seed)])


class _Dumper(yaml.SafeDumper):
    pass


def _represent_list(dumper, data):
    flow = all(not isinstance(x, (list, tuple, Mapping)) for x in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _represent_list)
_Dumper.add_representer(tuple, _represent_list)


def dump_yaml(cfg: Mapping) -> str:
    """YAML text of a (resolved or raw) config, in key order; loads back to the same dict."""
    return yaml.dump(_plain(dict(cfg)), Dumper=_Dumper, sort_keys=False,
                     default_flow_style=False, allow_unicode=True)
