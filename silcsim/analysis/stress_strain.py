"""Elastic constants and strength from a stress-strain record (docs/model.md §11, thesis ch. 3)."""
from __future__ import annotations

import numpy as np


def fit_window(stress, lo, hi):
    """Samples of the rising branch (before the peak) whose stress lies in [lo, hi] x peak."""
    s = np.asarray(stress, dtype=float)
    if len(s) < 3 or not np.any(np.isfinite(s)):
        return np.zeros(0, dtype=int)
    k = int(np.nanargmax(s))
    peak = s[k]
    if not peak > 0:
        return np.zeros(0, dtype=int)
    idx = np.arange(k + 1)
    sel = (s[:k + 1] >= lo * peak) & (s[:k + 1] <= hi * peak)
    return idx[sel]


def _slope(x, y):
    if len(x) < 2 or np.ptp(x) == 0:
        return np.nan
    return float(np.polyfit(x, y, 1)[0])


def youngs_modulus(axial_strain, stress, lo=0.1, hi=0.5) -> float:
    """Slope of stress vs axial strain over the linear part of the rising branch (MPa)."""
    w = fit_window(stress, lo, hi)
    return _slope(np.asarray(axial_strain)[w], np.asarray(stress)[w])


def poisson_ratio(axial_strain, diametral_strain, stress, lo=0.1, hi=0.5) -> float:
    """-(diametral slope)/(axial slope) over the same window: -d(eps_d)/d(eps_a)."""
    w = fit_window(stress, lo, hi)
    return -_slope(np.asarray(axial_strain)[w], np.asarray(diametral_strain)[w])


def peak_stress(stress) -> float:
    s = np.asarray(stress, dtype=float)
    return float(np.nanmax(s)) if len(s) and np.any(np.isfinite(s)) else np.nan
