"""Fracture measures from the recorded SILC time series (docs/model.md §9, thesis ch. 4).

Internal units throughout: time ms, force N, length mm, energy mJ (= N mm), mass g,
specific energy mJ/g (= J/kg), frequency kHz (= 1/ms).

Everything here is a pure function of arrays: no engine state, no I/O.  Functions never
raise on a flat, empty or contact-free signal; the measures that are not defined for such
a signal come back as NaN (and indices as -1).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import signal as _sig
from scipy import special as _special
from scipy import stats as _stats

try:  # numpy >= 2
    _trapezoid = np.trapezoid
except AttributeError:  # pragma: no cover - numpy 1.x
    _trapezoid = np.trapz

NAN = float("nan")

__all__ = [
    "lowpass",
    "fracture_force",
    "first_contact_index",
    "deformation",
    "stiffness",
    "fracture_energy_triangle",
    "fracture_energy_integral",
    "silc_measures",
    "collapse_index",
    "breaking_rate",
    "fracture_over",
    "fit_lognormal",
    "lognormal_cdf",
    "sample_interval",
]


# --------------------------------------------------------------------------- filtering
def lowpass(x, dt_ms: float, cutoff_khz: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass of a uniformly sampled signal.

    ``dt_ms`` is the sample spacing, so the sampling rate is ``1/dt_ms`` kHz.  The filter
    is a ``order``-th order Butterworth in second-order sections run forward and backward
    (``sosfiltfilt``), so it has no phase lag and the effective magnitude response is the
    square of the single-pass one.

    A copy of ``x`` comes back unchanged when the cutoff is at or above the Nyquist
    frequency, when the cutoff is not a positive finite number, or when the signal is too
    short to filter (fewer than 3 samples).  The signal is extended at both ends by odd
    reflection (scipy's default) over about six periods of the cutoff, shortened to fit
    short signals; odd reflection keeps level and slope at the ends, so the first and last
    samples keep their raw values and noise there is only removed beyond ~2/cutoff from
    the ends (SILC records start and end near zero force, so this does not matter for the
    peak).  Non-finite samples are bridged by linear interpolation before filtering and
    put back as NaN afterwards.
    """
    x = np.array(x, dtype=np.float64, copy=True).ravel()
    n = x.size
    if n < 3 or dt_ms is None or not np.isfinite(dt_ms) or dt_ms <= 0:
        return x
    if cutoff_khz is None or not np.isfinite(cutoff_khz) or cutoff_khz <= 0:
        return x
    fs = 1.0 / float(dt_ms)
    if cutoff_khz >= 0.5 * fs:
        return x
    order = max(int(order), 1)
    finite = np.isfinite(x)
    if not finite.any():
        return x
    bad = ~finite
    if bad.any():
        idx = np.arange(n)
        x[bad] = np.interp(idx[bad], idx[finite], x[finite])
    sos = _sig.butter(order, float(cutoff_khz), btype="low", fs=fs, output="sos")
    # scipy's default padlen for sosfiltfilt
    ntaps = 2 * len(sos) + 1
    ntaps -= min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    # pad by several periods of the cutoff too, so that the filter's start-up transient
    # (which lasts a few 1/cutoff) dies out inside the padding, not inside the signal
    padlen = min(max(3 * ntaps, int(math.ceil(6.0 * fs / cutoff_khz))), n - 1)
    y = _sig.sosfiltfilt(sos, x, padlen=padlen)
    if bad.any():
        y[bad] = np.nan
    return y


def sample_interval(t_ms) -> float:
    """Median spacing of a time column (NaN with fewer than two samples)."""
    t = np.asarray(t_ms, dtype=np.float64).ravel()
    if t.size < 2:
        return NAN
    d = np.diff(t)
    d = d[np.isfinite(d) & (d > 0)]
    return float(np.median(d)) if d.size else NAN


def _argmax_finite(y: np.ndarray) -> int:
    """Index of the largest finite value, -1 if there is none."""
    finite = np.isfinite(y)
    if y.size == 0 or not finite.any():
        return -1
    return int(np.argmax(np.where(finite, y, -np.inf)))


def fracture_force(t_ms, force_N, dt_ms: float | None = None, cutoff_khz: float = 100.0,
                   order: int = 4) -> dict:
    """Fracture force = peak of the low-pass filtered force history (thesis 4.2.1).

    Returns a dict with ``fracture_force_N`` (peak of the filtered signal),
    ``raw_peak_force_N``, ``time_of_peak_ms`` (of the filtered peak), ``raw_time_of_peak_ms``,
    ``peak_index`` (filtered peak, -1 if undefined), ``filter_cutoff_kHz`` and
    ``filter_order``.  ``dt_ms`` defaults to the median spacing of ``t_ms``.

    A constant signal has a peak value but no peak position (times NaN, index -1); an empty
    or all-NaN signal gives NaN everywhere.
    """
    t = np.asarray(t_ms, dtype=np.float64).ravel()
    f = np.asarray(force_N, dtype=np.float64).ravel()
    out = {
        "fracture_force_N": NAN,
        "raw_peak_force_N": NAN,
        "time_of_peak_ms": NAN,
        "raw_time_of_peak_ms": NAN,
        "peak_index": -1,
        "filter_cutoff_kHz": float(cutoff_khz) if cutoff_khz is not None else NAN,
        "filter_order": int(order),
    }
    if f.size == 0 or not np.isfinite(f).any():
        return out
    if dt_ms is None:
        dt_ms = sample_interval(t)
    return _peaks(out, t, f, lowpass(f, dt_ms, cutoff_khz, order))


def _peaks(out: dict, t: np.ndarray, f: np.ndarray, y: np.ndarray) -> dict:
    """Fill the peak entries of ``out`` from the raw ``f`` and filtered ``y`` signals."""
    out["fracture_force_N"] = float(np.nanmax(y))
    out["raw_peak_force_N"] = float(np.nanmax(f))
    flat = np.nanmax(f) == np.nanmin(f)  # constant: a peak value but no peak position
    i = -1 if flat else _argmax_finite(y)
    j = -1 if flat else _argmax_finite(f)
    if i >= 0:
        out["peak_index"] = i
        if i < t.size:
            out["time_of_peak_ms"] = float(t[i])
    if 0 <= j < t.size:
        out["raw_time_of_peak_ms"] = float(t[j])
    return out


def load_collapsed(force_filtered, fraction: float) -> bool:
    """The specimen has fractured: after its peak the (filtered) force has fallen below
    ``fraction`` x peak. A force still rising, or held near its peak, at the end of the
    record has not collapsed: its maximum is not a fracture force."""
    return collapse_index(force_filtered, fraction) >= 0


def collapse_index(force_filtered, fraction: float) -> int:
    """First sample after the (filtered) peak where the force is below ``fraction`` x peak
    (-1: it has not collapsed)."""
    y = np.asarray(force_filtered, dtype=np.float64).ravel()
    i = _argmax_finite(y)
    if i < 0 or not y[i] > 0:
        return -1
    below = np.flatnonzero(y[i:] < fraction * y[i])   # NaN compares False
    return int(i + below[0]) if below.size else -1


def breaking_rate(t_ms, broken, window_ms: float) -> np.ndarray:
    """Bonds broken in the window of width ``window_ms`` that ends at each sample (a count
    per window; windows that would start before the first sample start there)."""
    t = np.asarray(t_ms, dtype=np.float64).ravel()
    b = np.asarray(broken, dtype=np.float64).ravel()
    # the sample a window's width back (to round-off of the clock: t - W lands on it)
    k = np.searchsorted(t, t - float(window_ms) * (1.0 - 1e-9), side="right") - 1
    return b - b[np.clip(k, 0, None)]


def fracture_over(t_ms, force_filtered, broken, *, window_ms: float, force_fraction: float,
                  rate_fraction: float) -> dict:
    """The stop rule of a breakage test, decided on its records alone (``run.stop:
    adaptive``). The fracture is over when

    1. the filtered load has collapsed: after its peak it fell below ``force_fraction`` x
       peak (``collapse_index``), and
    2. over the whole last ``window_ms`` (after the collapse) the load stayed below that
       fraction of its peak and the damage no longer grew at the rate of the fracture:
       the bonds broken per window (``breaking_rate``) stayed at or below
       ``rate_fraction`` of the most broken in any window so far.

    Both are ratios of a run to itself, so the decision does not depend on the number of
    spheres or bonds: a fine packing under an advancing ball always breaks a few bonds
    somewhere, but at a rate far below that of its fracture. Holding both for a window
    keeps a lull between two bursts of crushing (the ball loading the fragments again)
    from ending the run. Returns
    ``over`` and the figures behind the decision (times in the records' clock, rates as
    counts per window).
    """
    t = np.asarray(t_ms, dtype=np.float64).ravel()
    b = np.asarray(broken, dtype=np.float64).ravel()
    out = dict(over=False, collapse_time_ms=NAN, breaking_rate_peak=NAN,
               breaking_rate_now=NAN)
    if t.size < 2 or b.size != t.size or not b[-1] > b[0]:
        return out
    rate = breaking_rate(t, b, window_ms)
    peak = float(rate.max())
    out["breaking_rate_peak"] = peak
    out["breaking_rate_now"] = float(rate[-1])
    ic = collapse_index(force_filtered, force_fraction)
    if ic < 0:
        return out
    out["collapse_time_ms"] = float(t[ic])
    y = np.asarray(force_filtered, dtype=np.float64).ravel()
    k = max(int(np.searchsorted(t, t[-1] - float(window_ms), side="left")), ic)
    low = y[k:]
    out["over"] = bool(t[-1] - t[ic] >= window_ms
                       and rate[k:].max() <= rate_fraction * peak
                       and np.all(low[np.isfinite(low)] < force_fraction * np.nanmax(y)))
    return out


# --------------------------------------------------------------------------- contact
def first_contact_index(ball_force_N, threshold: float = 0.0) -> int:
    """First sample where the ball force exceeds ``threshold`` (-1 if it never does)."""
    f = np.asarray(ball_force_N, dtype=np.float64).ravel()
    if f.size == 0:
        return -1
    hit = np.flatnonzero(f > threshold)  # NaN compares False
    return int(hit[0]) if hit.size else -1


def deformation(ball_y_mm, contact_index: int) -> np.ndarray:
    """Ball displacement since first contact, positive downward (mm).

    Zero before ``contact_index``; all NaN when there was no contact (index < 0).
    """
    y = np.asarray(ball_y_mm, dtype=np.float64).ravel()
    d = np.zeros_like(y)
    if contact_index is None or contact_index < 0 or contact_index >= y.size:
        d[:] = np.nan
        return d
    d[contact_index:] = y[contact_index] - y[contact_index:]
    return d


# --------------------------------------------------------------------------- stiffness
def elastic_window(force: np.ndarray, peak_index: int, lo: float, hi: float) -> np.ndarray:
    """Indices of the elastic part of the rising branch.

    From the first sample at or above ``lo*F_peak`` to the first sample at or above
    ``hi*F_peak`` (both before the peak), keeping the samples whose force lies in
    [lo, hi] x F_peak.  Stopping at the first crossing of ``hi`` keeps a later reloading
    after an early load drop out of the fit.
    """
    fp = force[peak_index]
    seg = force[: peak_index + 1]
    with np.errstate(invalid="ignore"):
        above_lo = np.flatnonzero(seg >= lo * fp)
        if above_lo.size == 0:
            return np.zeros(0, dtype=np.int64)
        start = int(above_lo[0])
        above_hi = np.flatnonzero(seg[start:] >= hi * fp)
        stop = start + int(above_hi[0]) if above_hi.size else peak_index
        idx = np.arange(start, stop + 1)
        f = force[idx]
        keep = np.isfinite(f) & (f >= lo * fp) & (f <= hi * fp)
    return idx[keep]


def stiffness(deformation_mm, force_N, peak_index: int, lo: float = 0.1,
              hi: float = 0.5) -> tuple[float, float]:
    """Stiffness k = dF/d(delta) of the elastic rising branch (Eq. 4.1), in N/mm.

    Least-squares straight line F = k*delta + b through the samples between first contact
    and the peak whose force lies in [lo, hi] x F_peak (see ``elastic_window``).
    Returns ``(k, r_squared)``; NaN for both when fewer than 3 usable samples, no peak, or
    no spread in deformation.
    """
    d = np.asarray(deformation_mm, dtype=np.float64).ravel()
    f = np.asarray(force_N, dtype=np.float64).ravel()
    n = min(d.size, f.size)
    if peak_index is None or peak_index < 0 or peak_index >= n:
        return NAN, NAN
    if not (np.isfinite(f[peak_index]) and f[peak_index] > 0):
        return NAN, NAN
    if not (0 <= lo < hi):
        raise ValueError(f"stiffness range needs 0 <= lo < hi, got ({lo}, {hi})")
    idx = elastic_window(f[:n], peak_index, lo, hi)
    if idx.size == 0:
        return NAN, NAN
    x = d[idx]
    y = f[idx]
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 3 or np.ptp(x) <= 0:
        return NAN, NAN
    xm, ym = x.mean(), y.mean()
    sxx = np.sum((x - xm) ** 2)
    sxy = np.sum((x - xm) * (y - ym))
    k = sxy / sxx
    syy = np.sum((y - ym) ** 2)
    resid = y - (ym + k * (x - xm))
    r2 = 1.0 - np.sum(resid**2) / syy if syy > 0 else NAN
    return float(k), float(r2)


# --------------------------------------------------------------------------- energy
def fracture_energy_triangle(delta_f_mm: float, peak_N: float) -> float:
    """Eq. 4.4: E = 0.5 * delta_f * F_peak (N mm = mJ)."""
    try:
        return float(0.5 * float(delta_f_mm) * float(peak_N))
    except (TypeError, ValueError):
        return NAN


def fracture_energy_integral(deformation_mm, force_N, peak_index: int) -> float:
    """Eq. 4.3: E = integral of F d(delta) from first contact up to the peak (mJ).

    Trapezoid rule over the samples 0..peak_index (deformation is zero before contact, so
    those samples add nothing).  NaN samples are skipped; NaN when undefined.
    """
    d = np.asarray(deformation_mm, dtype=np.float64).ravel()
    f = np.asarray(force_N, dtype=np.float64).ravel()
    n = min(d.size, f.size)
    if peak_index is None or peak_index < 0 or peak_index >= n:
        return NAN
    d = d[: peak_index + 1]
    f = f[: peak_index + 1]
    ok = np.isfinite(d) & np.isfinite(f)
    if ok.sum() < 2:
        return 0.0 if ok.sum() == 1 and peak_index == 0 else NAN
    return float(_trapezoid(f[ok], d[ok]))


# --------------------------------------------------------------------------- one run
def _col(ts, name):
    if ts is None or name not in getattr(ts, "columns", ()):
        return None
    return np.asarray(ts[name], dtype=np.float64)


def silc_measures(ts, specimen_mass_g: float, n_bonds_initial: int, dt_ms: float | None = None,
                  cutoff_khz: float = 100.0, order: int = 4,
                  stiffness_range: tuple[float, float] = (0.1, 0.5),
                  contact_threshold_N: float = 0.0,
                  collapse_fraction: float | None = None) -> dict:
    """All per-run fracture measures of docs/model.md §9 from one recorded time series.

    ``ts`` is a DataFrame with (any of) the columns ``time_ms, rod_force_N, ball_force_N,
    ball_y_mm, intact_bonds, kinetic_energy_mJ, rotational_energy_mJ, bond_energy_mJ,
    ball_work_mJ``.  ``dt_ms`` is the spacing of the recorded samples (engine dt times
    ``record_every``); when omitted, or when it disagrees with the ``time_ms`` column by
    more than 1 %, the column's median spacing is used.  ``n_bonds_initial`` is the bond
    count at the start of the test (after any pre-existing cracks were cut).

    Definitions: the fracture force is the peak of the filtered rod force; the deformation
    is the ball displacement since the first sample with ball force above
    ``contact_threshold_N``; the stiffness is fitted on the filtered rod force against the
    deformation over ``stiffness_range`` x peak of the rising branch; the fracture energies
    are the triangle (Eq. 4.4) and the integral (Eq. 4.3) up to the filtered peak; the
    specific fracture energy is the triangle energy over the specimen mass (mJ/g = J/kg).

    With ``collapse_fraction`` (the SILC test's ``run.stop_force_fraction``) the run is
    also judged: ``fractured`` is True when the filtered force fell below that fraction of
    its peak after the peak (``load_collapsed``); otherwise the run ended before fracture,
    and every measure defined by the peak is NaN (``max_rod_force_N`` keeps the largest
    filtered force reached).

    Quantities that cannot be defined (no contact, missing columns, flat signal) are NaN.
    """
    nan_keys = [
        "fracture_force_N", "raw_peak_force_N", "time_of_peak_ms", "raw_time_of_peak_ms",
        "time_of_first_contact_ms", "deformation_at_peak_mm", "stiffness_N_per_mm",
        "stiffness_r2", "fracture_energy_mJ", "fracture_energy_integral_mJ",
        "specific_fracture_energy_J_per_kg", "specific_fracture_energy_integral_J_per_kg",
        "broken_bonds_at_peak_pct", "broken_bonds_end_pct", "ball_work_mJ",
        "peak_bond_energy_mJ", "peak_kinetic_energy_mJ",
    ]
    out = {k: NAN for k in nan_keys}
    out["max_rod_force_N"] = NAN
    if collapse_fraction is not None:
        out["fractured"] = False
    out["filter_cutoff_kHz"] = float(cutoff_khz) if cutoff_khz is not None else NAN
    out["filter_order"] = int(order)

    t = _col(ts, "time_ms")
    rod = _col(ts, "rod_force_N")
    ball_f = _col(ts, "ball_force_N")
    ball_y = _col(ts, "ball_y_mm")
    intact = _col(ts, "intact_bonds")
    n = 0 if rod is None else rod.size
    if t is None:
        t = np.full(n, np.nan) if dt_ms is None else np.arange(n) * float(dt_ms)

    # sample spacing
    dt_col = sample_interval(t)
    if dt_ms is None or not np.isfinite(dt_ms) or dt_ms <= 0:
        dt_use = dt_col
    elif np.isfinite(dt_col) and abs(dt_col - dt_ms) > 0.01 * dt_col:
        warnings.warn(
            f"dt_ms={dt_ms:g} disagrees with the time column spacing {dt_col:g} ms; "
            "using the time column", RuntimeWarning, stacklevel=2)
        dt_use = dt_col
    else:
        dt_use = float(dt_ms)

    # energies and bonds that do not need the force signal
    m0 = float(n_bonds_initial) if n_bonds_initial is not None else NAN
    if intact is not None and intact.size and m0 > 0:
        out["broken_bonds_end_pct"] = float(100.0 * (m0 - intact[-1]) / m0)
    bw = _col(ts, "ball_work_mJ")
    if bw is not None and bw.size:
        out["ball_work_mJ"] = float(bw[-1])
    be = _col(ts, "bond_energy_mJ")
    if be is not None and be.size and np.isfinite(be).any():
        out["peak_bond_energy_mJ"] = float(np.nanmax(be))
    ke = _col(ts, "kinetic_energy_mJ")
    if ke is not None and ke.size and np.isfinite(ke).any():
        out["peak_kinetic_energy_mJ"] = float(np.nanmax(ke))

    if rod is None or rod.size == 0:
        return out

    f_filt = lowpass(rod, dt_use, cutoff_khz, order)
    if np.isfinite(f_filt).any():
        out["max_rod_force_N"] = float(np.nanmax(f_filt))
    if collapse_fraction is not None:
        out["fractured"] = load_collapsed(f_filt, collapse_fraction)
        if not out["fractured"]:
            return out
    ff = _peaks(dict(out), t, rod, f_filt) if np.isfinite(rod).any() else dict(out)
    ff.setdefault("peak_index", -1)
    for k in ("fracture_force_N", "raw_peak_force_N", "time_of_peak_ms", "raw_time_of_peak_ms"):
        out[k] = ff[k]
    ip = ff["peak_index"]
    if ip >= 0 and intact is not None and ip < intact.size and m0 > 0:
        out["broken_bonds_at_peak_pct"] = float(100.0 * (m0 - intact[ip]) / m0)

    ic = first_contact_index(ball_f if ball_f is not None else rod, contact_threshold_N)
    if ic < 0:
        return out
    out["time_of_first_contact_ms"] = float(t[ic]) if ic < t.size else NAN
    if ball_y is None or ip < 0 or ip < ic:
        return out
    delta = deformation(ball_y, ic)
    out["deformation_at_peak_mm"] = float(delta[ip])
    lo, hi = stiffness_range
    k, r2 = stiffness(delta, f_filt, ip, lo, hi)
    out["stiffness_N_per_mm"], out["stiffness_r2"] = k, r2
    e_tri = fracture_energy_triangle(delta[ip], f_filt[ip])
    e_int = fracture_energy_integral(delta, f_filt, ip)
    out["fracture_energy_mJ"] = e_tri
    out["fracture_energy_integral_mJ"] = e_int
    mass = float(specimen_mass_g) if specimen_mass_g is not None else NAN
    if np.isfinite(mass) and mass > 0:
        out["specific_fracture_energy_J_per_kg"] = e_tri / mass
        out["specific_fracture_energy_integral_J_per_kg"] = e_int / mass
    return out


# --------------------------------------------------------------------------- log-normal
def lognormal_cdf(E, E50: float, sigma: float):
    """Eq. 4.5: P(E) = 0.5 [1 + erf((ln E - ln E50) / (sqrt(2) sigma))].

    E <= 0 gives 0.  sigma = 0 gives a step at E50.
    """
    E = np.asarray(E, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.log(np.where(E > 0, E, np.nan)) - math.log(E50)
        if sigma > 0:
            p = 0.5 * (1.0 + _special.erf(z / (math.sqrt(2.0) * sigma)))
        else:
            p = np.where(z < 0, 0.0, np.where(z > 0, 1.0, 0.5))
    p = np.where(E > 0, p, 0.0)
    p = np.where(np.isnan(E), np.nan, p)
    return p if p.ndim else float(p)


def fit_lognormal(E) -> dict:
    """Fit the log-normal distribution of Eq. 4.5 to positive samples ``E``.

    Maximum likelihood: ln E50 = mean of ln E, sigma = population standard deviation of
    ln E.  Goodness of fit: the Kolmogorov-Smirnov statistic of ln E against the fitted
    normal (``ks_statistic``; ``ks_pvalue`` is the nominal p-value, optimistic because the
    parameters were estimated from the same data), and ``r_squared`` of the empirical CDF
    (Hazen plotting positions (i - 0.5)/n) against the fitted CDF.  Non-positive and
    non-finite samples are ignored; fewer than 2 samples give NaNs.
    """
    e = np.asarray(E, dtype=np.float64).ravel()
    e = e[np.isfinite(e) & (e > 0)]
    n = int(e.size)
    out = {"E50": NAN, "sigma": NAN, "n": n, "ks_statistic": NAN, "ks_pvalue": NAN,
           "r_squared": NAN}
    if n == 0:
        return out
    ln = np.log(e)
    mu = float(ln.mean())
    out["E50"] = math.exp(mu)
    if n < 2:
        return out
    sigma = float(ln.std(ddof=0))
    out["sigma"] = sigma
    if not sigma > 0:
        return out
    ks = _stats.kstest(ln, "norm", args=(mu, sigma))
    out["ks_statistic"] = float(ks.statistic)
    out["ks_pvalue"] = float(ks.pvalue)
    es = np.sort(e)
    emp = (np.arange(1, n + 1) - 0.5) / n
    fit = lognormal_cdf(es, out["E50"], sigma)
    ss_res = float(np.sum((emp - fit) ** 2))
    ss_tot = float(np.sum((emp - emp.mean()) ** 2))
    out["r_squared"] = 1.0 - ss_res / ss_tot if ss_tot > 0 else NAN
    return out
