"""Beam parameters from measured macroscopic properties (thesis Eqs 6.1-6.2).

Solving Eq. 3.1 for Yb and Eq. 3.3 for Cb at a chosen beam Poisson's ratio nu_b and
friction tangent tanAngle:

    Yb = Y (1 + K2 nu_b) / K1          Cb = UCS (K6 + tanAngle) / K5

    >>> yb, cb = invert(1800.0, 27.9)          # MPa: Y 1.8 GPa, UCS 27.9 MPa
    >>> round(yb), round(cb, 1)                # thesis Table 6.6 prints 3.35 GPa, 37.2 MPa
    (3356, 37.1)
"""
from __future__ import annotations

import math

from ..errors import SilcsimError
from .model import THESIS, Calibration

__all__ = ["invert", "invert_modulus", "invert_cohesion"]

_NAMES = {"youngs_modulus": "youngs_modulus", "ucs": "ucs", "nu_b": "nu_b",
          "tan_angle": "tan_angle"}


def _number(value, name: str) -> float:
    if isinstance(value, bool):
        raise SilcsimError(f"{name}: expected a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SilcsimError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(x):
        raise SilcsimError(f"{name}: expected a finite number, got {value!r}")
    return x


def _label(names, key):
    return (names or {}).get(key, _NAMES[key])


def invert_modulus(youngs_modulus, nu_b=0.25, calibration: Calibration = THESIS, *,
                   names=None) -> float:
    """Beam modulus Yb giving the macroscopic (compressive) modulus `youngs_modulus`
    (same unit in and out) at beam Poisson's ratio nu_b."""
    cal = THESIS if calibration is None else calibration
    y = _number(youngs_modulus, _label(names, "youngs_modulus"))
    nu = _number(nu_b, _label(names, "nu_b"))
    if y <= 0:
        raise SilcsimError(f"{_label(names, 'youngs_modulus')}: the macroscopic Young's "
                           f"modulus must be > 0, got {y:g} MPa")
    k1, k2 = cal.need("K1"), cal.need("K2")
    if k1 <= 0:
        raise SilcsimError(f"calibration {cal.source}: K1 must be > 0 to invert Eq. 3.1, "
                           f"got {k1:g}")
    den = 1.0 + k2 * nu
    if den <= 0:
        bound = -1.0 / k2
        side = ">" if k2 > 0 else "<"
        raise SilcsimError(f"{_label(names, 'nu_b')}: must be {side} -1/K2 = {bound:.4g} "
                           f"(1 + K2 nu_b > 0, K2 = {k2:g}), got {nu:g}")
    return y * den / k1


def invert_cohesion(ucs, tan_angle=1.0, calibration: Calibration = THESIS, *,
                    names=None) -> float:
    """Beam cohesion Cb giving the unconfined compressive strength `ucs` (same unit in
    and out) at friction tangent tan_angle."""
    cal = THESIS if calibration is None else calibration
    s = _number(ucs, _label(names, "ucs"))
    t = _number(tan_angle, _label(names, "tan_angle"))
    if s <= 0:
        raise SilcsimError(f"{_label(names, 'ucs')}: the UCS must be > 0, got {s:g} MPa")
    k5, k6 = cal.need("K5"), cal.need("K6")
    if k5 <= 0:
        raise SilcsimError(f"calibration {cal.source}: K5 must be > 0 to invert Eq. 3.3, "
                           f"got {k5:g}")
    if k6 + t <= 0:
        raise SilcsimError(f"{_label(names, 'tan_angle')}: must be > -K6 = {-k6:.4g} "
                           f"(K6 + tanAngle > 0), got {t:g}")
    return s * (k6 + t) / k5


def invert(youngs_modulus, ucs, nu_b=0.25, tan_angle=1.0,
           calibration: Calibration = THESIS, *, names=None) -> tuple[float, float]:
    """(Yb, Cb) for a measured macroscopic Young's modulus and UCS (Eqs 6.1-6.2), in the
    unit of the inputs (MPa in silcsim). names: labels for the error messages, e.g.
    {"youngs_modulus": "--youngs-modulus"}; bad inputs raise a one-line SilcsimError."""
    return (invert_modulus(youngs_modulus, nu_b, calibration, names=names),
            invert_cohesion(ucs, tan_angle, calibration, names=names))
