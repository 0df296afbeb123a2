"""Quantities with units -> floats in silcsim's internal units.

The internal system is coherent with base units g, mm and ms: a newton is
1 g mm / ms^2, so force is in N, stress in N/mm^2 = MPa, energy in N mm = mJ,
velocity in mm/ms = m/s, acceleration in mm/ms^2 and frequency in 1/ms = kHz.

A unit string is parsed as a product of symbols, each with an optional SI prefix and
power ("kg/m^3", "N*mm", "m/s^2", "1/ms"), and its dimension is checked against
the one the key expects, so "3.35 GPa", "3.35GPa" and "3350 N/mm^2" all give 3350.0
for a stress while "3.35 mm" is rejected.
"""
from __future__ import annotations

import difflib
import math
import re

from ..errors import ConfigError

__all__ = ["DIMENSIONS", "parse_quantity", "unit_factor", "dimension_names"]

# dimension vectors are exponents of (mass, length, time)
_Dims = tuple

# name: (exponents, internal unit label, example, units listed in the docs)
DIMENSIONS: dict[str, tuple[_Dims, str, str, tuple[str, ...]]] = {
    "length": ((0, 1, 0), "mm", "10 mm", ("mm", "cm", "m", "um", "in")),
    "time": ((0, 0, 1), "ms", "0.35 ms", ("ms", "s", "us", "ns")),
    "stress": ((1, -1, -2), "MPa", "3.35 GPa", ("MPa", "GPa", "kPa", "Pa", "N/mm^2", "bar")),
    "velocity": ((0, 1, -1), "m/s (= mm/ms)", "0.25 m/s", ("m/s", "mm/ms", "mm/s", "km/h")),
    "mass": ((1, 0, 0), "g", "535.25 g", ("g", "kg", "mg")),
    "density": ((1, -3, 0), "g/mm^3", "1600 kg/m^3", ("g/mm^3", "kg/m^3", "g/cm^3", "g/cc")),
    "acceleration": ((0, 1, -2), "mm/ms^2", "9.81 m/s^2", ("mm/ms^2", "m/s^2")),
    "force": ((1, 1, -2), "N", "0.519 kN", ("N", "kN", "mN")),
    "frequency": ((0, 0, -1), "kHz (= 1/ms)", "100 kHz", ("kHz", "Hz", "MHz", "1/ms", "1/s")),
    "energy": ((1, 2, -2), "mJ (= N mm)", "1.5 mJ", ("mJ", "J", "N mm", "uJ")),
    "specific_energy": ((0, 2, -2), "J/kg (= mJ/g)", "1 kWh/t", ("J/kg", "kWh/t", "mJ/g")),
    "dimensionless": ((0, 0, 0), "plain number", "0.25", ("%",)),
}


def dimension_names() -> list[str]:
    return list(DIMENSIONS)


# symbol: (value in internal units, exponents, takes SI prefixes)
_SYMBOLS: dict[str, tuple[float, _Dims, bool]] = {
    "g": (1.0, (1, 0, 0), True),
    "t": (1e6, (1, 0, 0), False),          # tonne
    "m": (1e3, (0, 1, 0), True),
    "in": (25.4, (0, 1, 0), False),
    "s": (1e3, (0, 0, 1), True),
    "min": (6e4, (0, 0, 1), False),
    "h": (3.6e6, (0, 0, 1), False),
    "N": (1.0, (1, 1, -2), True),
    "Pa": (1e-6, (1, -1, -2), True),
    "bar": (0.1, (1, -1, -2), False),
    "J": (1e3, (1, 2, -2), True),
    "W": (1.0, (1, 2, -3), True),          # J/s = mJ/ms
    "Wh": (3.6e6, (1, 2, -2), True),
    "Hz": (1e-3, (0, 0, -1), True),
    "cc": (1e3, (0, 3, 0), False),         # cubic centimetre
    "%": (1e-2, (0, 0, 0), False),
}
_PREFIXES = {"n": 1e-9, "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "m": 1e-3, "c": 1e-2, "d": 1e-1,
             "k": 1e3, "M": 1e6, "G": 1e9}

_NUMBER = re.compile(r"\s*([-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$", re.S)
_TOKEN = re.compile(
    r"\s*(/)?\s*(1|[A-Za-zµμ%]+)(?:\s*(?:\^|\*\*)\s*\(?\s*([-+]?\d+)\s*\)?|(\d+))?\s*")
_SUPERSCRIPTS = str.maketrans({"²": "^2", "³": "^3", "⁻": "^-", "¹": "1"})


class _UnitError(ValueError):
    pass


def _symbol(name: str) -> tuple[float, _Dims]:
    if name == "1":
        return 1.0, (0, 0, 0)
    if name in _SYMBOLS:
        value, dims, _ = _SYMBOLS[name]
        return value, dims
    pre, rest = name[:1], name[1:]
    if pre in _PREFIXES and rest in _SYMBOLS and _SYMBOLS[rest][2]:
        value, dims, _ = _SYMBOLS[rest]
        return _PREFIXES[pre] * value, dims
    raise _UnitError(name)


def unit_factor(unit: str) -> tuple[float, _Dims]:
    """(value of one `unit` in internal units, (mass, length, time) exponents).

    Raises ValueError for a string that is not a unit expression."""
    s = unit.translate(_SUPERSCRIPTS).replace("^-^", "^-")
    s = s.replace("·", " ").replace("⋅", " ").replace("**", "^").replace("*", " ")
    pos, value, dims = 0, 1.0, [0, 0, 0]
    if not s.strip():
        return 1.0, (0, 0, 0)
    while pos < len(s):
        m = _TOKEN.match(s, pos)
        if not m or m.end() == pos:
            raise _UnitError(s[pos:].strip() or unit)
        slash, name, power, digits = m.groups()
        p = int(power if power is not None else (digits if digits is not None else 1))
        if slash:
            p = -p
        v, d = _symbol(name)
        value *= v ** p
        for i in range(3):
            dims[i] += d[i] * p
        pos = m.end()
    return value, tuple(dims)


def _fmt_dims(dims: _Dims) -> str:
    for name, (d, *_rest) in DIMENSIONS.items():
        if tuple(d) == tuple(dims):
            return " (it is " + ("a " + name if name != "dimensionless" else "dimensionless") + ")"
    return ""


def _hint(dimension: str) -> str:
    _, internal, example, _ = DIMENSIONS[dimension]
    if dimension == "dimensionless":
        return f"give a plain number such as {example}"
    return f"use e.g. '{example}' or a number in {internal.split(' ')[0]}"


def _suggest_unit(bad: str, dimension: str) -> str:
    known = list(DIMENSIONS[dimension][3]) + [u for d in DIMENSIONS.values() for u in d[3]]
    for u in known:
        if u.lower() == bad.lower():
            return f" (did you mean '{u}'?)"
    close = difflib.get_close_matches(bad, known, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def parse_quantity(value, dimension: str, key: str) -> float:
    """A config value as a float in internal units.

    Numbers are taken as internal units already; strings carry a unit ("3.35 GPa",
    "100mm", "1600 kg/m^3") or are plain numbers ("1e-5"). Anything else, a unit of
    the wrong dimension or a non-finite number raises a one-line ConfigError naming
    `key`."""
    if dimension not in DIMENSIONS:
        raise ValueError(f"unknown dimension {dimension!r}; one of {', '.join(DIMENSIONS)}")
    want = tuple(DIMENSIONS[dimension][0])
    what = "a number" if dimension == "dimensionless" else f"a {dimension}"
    if isinstance(value, bool) or value is None or not isinstance(value, (int, float, str)):
        got = "nothing" if value is None else (
            repr(value) if isinstance(value, bool) else f"a {_kind(value)}")
        raise ConfigError(f"{key}: expected {what}, got {got}; {_hint(dimension)}")
    if isinstance(value, (int, float)):
        x = float(value)
    else:
        m = _NUMBER.match(value)
        if not m:
            raise ConfigError(f"{key}: cannot read {value!r} as {what}; {_hint(dimension)}")
        number, unit = m.groups()
        if not unit:  # a plain number written as a string, e.g. "1e-5": internal units
            return _finite(float(number), value, key)
        try:
            factor, dims = unit_factor(unit)
        except _UnitError as e:
            bad = str(e)
            raise ConfigError(f"{key}: unknown unit {bad!r} in {value!r}"
                              f"{_suggest_unit(bad, dimension)}; {_hint(dimension)}") from None
        if tuple(dims) != want:
            if dimension == "dimensionless":
                raise ConfigError(f"{key}: unit {unit!r} does not fit a dimensionless number; "
                                  f"{_hint(dimension)}")
            raise ConfigError(f"{key}: unit {unit!r} is not a {dimension}"
                              f"{_fmt_dims(dims)}; {_hint(dimension)}")
        # round off the conversion's last-bit noise so that "1600 kg/m^3" == 1.6e-3
        x = float(f"{float(number) * factor:.15g}")
    return _finite(x, value, key)


def _finite(x: float, value, key: str) -> float:
    if not math.isfinite(x):
        raise ConfigError(f"{key}: expected a finite number, got {value!r}")
    return x


def kind_name(value) -> str:
    """What a YAML value is, for error messages: mapping, list, null, str, float ..."""
    from collections.abc import Mapping

    if isinstance(value, Mapping):
        return "mapping"
    if isinstance(value, (list, tuple)):
        return "list"
    if value is None:
        return "null"
    return type(value).__name__


_kind = kind_name
