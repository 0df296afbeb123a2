"""Analytic checks of the per-run fracture measures (silcsim.analysis.signals)."""
import math
import warnings

import numpy as np
import pandas as pd
import pytest

from silcsim.analysis import (
    deformation,
    first_contact_index,
    fit_lognormal,
    fracture_energy_integral,
    fracture_energy_triangle,
    fracture_force,
    lognormal_cdf,
    lowpass,
    silc_measures,
    stiffness,
)

DT = 1e-4  # ms -> 10,000 kHz sampling
NO_FILTER = 1e9  # cutoff above Nyquist: filter bypassed


def triangle_run(fp=1000.0, v=5.0, i0=200, ip=700, i_end=1200, n=2000):
    """Ball at constant speed v (mm/ms), contact at sample i0, force rising linearly to fp
    at sample ip and back to 0 at i_end.  The ball force leads the rod force by a sample."""
    t = np.arange(n) * DT
    t0, tp, te = t[i0], t[ip], t[i_end]
    f = np.interp(t, [0.0, t0, tp, te, t[-1]], [0.0, 0.0, fp, 0.0, 0.0])
    ball_f = np.interp(t + DT, [0.0, t0 + DT, tp + DT, te + DT, t[-1] + DT],
                       [0.0, 0.0, fp, 0.0, 0.0])
    ball_f[i0] = max(ball_f[i0], 1.0)
    y = 30.0 - v * (t - t0)
    exp = {
        "peak": fp, "t0": t0, "tp": tp,
        "delta_p": v * (tp - t0),
        "k": fp / (v * (tp - t0)),
        "energy": 0.5 * fp * v * (tp - t0),
    }
    return t, f, ball_f, y, exp


def test_triangle_pulse_measures_exact():
    t, f, bf, y, e = triangle_run()
    ff = fracture_force(t, f, DT, cutoff_khz=NO_FILTER)
    assert ff["fracture_force_N"] == pytest.approx(e["peak"])
    assert ff["raw_peak_force_N"] == pytest.approx(e["peak"])
    assert ff["time_of_peak_ms"] == pytest.approx(e["tp"])
    assert ff["raw_time_of_peak_ms"] == pytest.approx(e["tp"])
    ip = ff["peak_index"]
    ic = first_contact_index(bf)
    assert t[ic] == pytest.approx(e["t0"])
    d = deformation(y, ic)
    assert np.all(d[:ic] == 0)
    assert d[ip] == pytest.approx(e["delta_p"], rel=1e-12)
    k, r2 = stiffness(d, f, ip)
    assert k == pytest.approx(e["k"], rel=1e-9)
    assert r2 == pytest.approx(1.0, abs=1e-12)
    assert fracture_energy_triangle(d[ip], f[ip]) == pytest.approx(e["energy"], rel=1e-12)
    assert fracture_energy_integral(d, f, ip) == pytest.approx(e["energy"], rel=1e-9)


def test_silc_measures_triangle():
    t, f, bf, y, e = triangle_run()
    n = len(t)
    intact = np.interp(t, [0, e["t0"], e["tp"], t[-1]], [1000, 1000, 900, 700]).round()
    ts = pd.DataFrame({
        "time_ms": t, "rod_force_N": f, "ball_force_N": bf, "ball_y_mm": y,
        "intact_bonds": intact, "kinetic_energy_mJ": np.linspace(0, 3, n),
        "bond_energy_mJ": np.sin(np.linspace(0, np.pi, n)) * 40.0,
        "ball_work_mJ": np.linspace(0, 80, n),
    })
    m = silc_measures(ts, specimen_mass_g=2.0, n_bonds_initial=1000, dt_ms=DT,
                      cutoff_khz=NO_FILTER)
    assert m["fracture_force_N"] == pytest.approx(e["peak"])
    assert m["time_of_peak_ms"] == pytest.approx(e["tp"])
    assert m["time_of_first_contact_ms"] == pytest.approx(e["t0"])
    assert m["deformation_at_peak_mm"] == pytest.approx(e["delta_p"])
    assert m["stiffness_N_per_mm"] == pytest.approx(e["k"], rel=1e-9)
    assert m["stiffness_r2"] == pytest.approx(1.0)
    assert m["fracture_energy_mJ"] == pytest.approx(e["energy"])
    assert m["fracture_energy_integral_mJ"] == pytest.approx(e["energy"], rel=1e-9)
    assert m["specific_fracture_energy_J_per_kg"] == pytest.approx(e["energy"] / 2.0)
    assert m["broken_bonds_at_peak_pct"] == pytest.approx(10.0)
    assert m["broken_bonds_end_pct"] == pytest.approx(30.0)
    assert m["ball_work_mJ"] == pytest.approx(80.0)
    assert m["peak_bond_energy_mJ"] == pytest.approx(40.0, rel=1e-5)
    assert m["filter_order"] == 4


def test_silc_measures_filtered_smooth_pulse():
    """With the default 100 kHz filter, a smooth 20 kHz-ish pulse keeps its measures."""
    n = 3000
    t = np.arange(n) * DT
    t0, T, fp, v = 0.02, 0.1, 1500.0, 4.4
    s = np.clip((t - t0) / T, 0, 1)
    f = fp * np.sin(np.pi * s) ** 2
    ts = pd.DataFrame({"time_ms": t, "rod_force_N": f, "ball_force_N": f,
                       "ball_y_mm": 20 - v * t})
    m = silc_measures(ts, 1.0, 100, DT)
    assert m["fracture_force_N"] == pytest.approx(fp, rel=1e-3)
    assert m["time_of_peak_ms"] == pytest.approx(t0 + T / 2, abs=2 * DT)
    assert m["stiffness_N_per_mm"] > 0 and 0.9 < m["stiffness_r2"] <= 1
    # a sin^2 rise is point-symmetric about its midpoint: area = triangle = fp v T / 4
    assert m["fracture_energy_integral_mJ"] == pytest.approx(fp * v * T / 4, rel=1e-3)
    assert m["fracture_energy_mJ"] == pytest.approx(fp * v * T / 4, rel=1e-2)


def test_lowpass_keeps_smooth_pulse_and_removes_ripple():
    n = 3000
    t = np.arange(n) * DT
    s = np.clip((t - 0.05) / 0.1, 0, 1)
    clean = 1000.0 * np.sin(np.pi * s) ** 2  # ~10 kHz content
    y = lowpass(clean, DT, 100.0)
    assert np.max(np.abs(y - clean)) < 1e-3 * clean.max()
    ripple = 50.0 * np.sin(2 * np.pi * 2000.0 * t)  # 2 MHz numerical noise
    y2 = lowpass(clean + ripple, DT, 100.0)
    edge = int(round(2.0 / (100.0 * DT)))  # two cutoff periods: the ends keep raw values
    assert np.max(np.abs(y2 - clean)[edge:-edge]) < 1e-3 * clean.max()
    assert np.std((y2 - clean)[edge:-edge]) < 1e-2 * np.std(ripple)
    ff = fracture_force(t, clean + ripple, DT, cutoff_khz=100.0)
    assert ff["fracture_force_N"] == pytest.approx(1000.0, rel=1e-3)
    assert ff["raw_peak_force_N"] > 1040.0
    assert ff["filter_cutoff_kHz"] == 100.0 and ff["filter_order"] == 4


def test_lowpass_bypass_and_short_signals():
    x = np.array([0.0, 1.0, 3.0, 2.0, 0.5])
    y = lowpass(x, DT, 1e6)  # cutoff above Nyquist (5000 kHz)
    assert y is not x and np.array_equal(y, x)
    for n in (0, 1, 2, 3, 5, 20):
        z = lowpass(np.ones(n), DT, 100.0)
        assert z.shape == (n,)
        assert np.allclose(z, 1.0)
    w = lowpass(np.r_[np.zeros(5), np.nan, np.ones(30)], DT, 100.0)
    assert np.isnan(w[5]) and np.isfinite(np.delete(w, 5)).all()


def test_flat_empty_and_no_contact_give_nan():
    keys_nan = ["time_of_first_contact_ms", "deformation_at_peak_mm", "stiffness_N_per_mm",
                "fracture_energy_mJ", "fracture_energy_integral_mJ",
                "specific_fracture_energy_J_per_kg"]
    n = 500
    t = np.arange(n) * DT
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        flat = pd.DataFrame({"time_ms": t, "rod_force_N": np.zeros(n),
                             "ball_force_N": np.zeros(n), "ball_y_mm": np.ones(n),
                             "intact_bonds": np.full(n, 10)})
        m = silc_measures(flat, 1.0, 10, DT)
        for k in keys_nan:
            assert math.isnan(m[k]), k
        assert math.isnan(m["time_of_peak_ms"])
        assert m["broken_bonds_end_pct"] == 0.0
        # no contact: rod force present, ball never touches
        nc = flat.assign(rod_force_N=np.sin(np.linspace(0, 3, n)))
        m = silc_measures(nc, 1.0, 10, DT)
        for k in keys_nan:
            assert math.isnan(m[k]), k
        assert np.isfinite(m["fracture_force_N"])
        # empty frame, and missing columns
        m = silc_measures(pd.DataFrame(), 1.0, 10, DT)
        assert all(math.isnan(m[k]) for k in keys_nan + ["fracture_force_N", "ball_work_mJ"])
        m = silc_measures(pd.DataFrame({"time_ms": t, "rod_force_N": np.sin(t * 30)}),
                          1.0, 10, DT)
        assert np.isfinite(m["fracture_force_N"]) and math.isnan(m["stiffness_N_per_mm"])
        # the building blocks directly
        assert first_contact_index(np.zeros(4)) == -1
        assert first_contact_index([]) == -1
        assert np.isnan(deformation(np.ones(4), -1)).all()
        assert stiffness(np.zeros(4), np.zeros(4), 2) == (pytest.approx(np.nan, nan_ok=True),) * 2
        assert math.isnan(fracture_energy_integral([], [], 0))
        ff = fracture_force([], [], DT)
        assert math.isnan(ff["fracture_force_N"]) and ff["peak_index"] == -1
        ff = fracture_force(t, np.full(n, 3.0), DT)
        assert ff["fracture_force_N"] == pytest.approx(3.0) and ff["peak_index"] == -1


def test_dt_mismatch_uses_time_column():
    t, f, bf, y, e = triangle_run()
    ts = pd.DataFrame({"time_ms": t, "rod_force_N": f, "ball_force_N": bf, "ball_y_mm": y})
    with pytest.warns(RuntimeWarning, match="time column"):
        m = silc_measures(ts, 1.0, 1, dt_ms=DT / 10, cutoff_khz=NO_FILTER)
    assert m["fracture_force_N"] == pytest.approx(e["peak"])
    m2 = silc_measures(ts, 1.0, 1, dt_ms=None, cutoff_khz=NO_FILTER)
    assert m2["stiffness_N_per_mm"] == pytest.approx(e["k"])


def test_stiffness_uses_first_rise_only():
    """A load drop and reload before the peak must not enter the elastic fit."""
    d = np.linspace(0, 1, 1001)
    f = np.interp(d, [0, 0.3, 0.35, 1.0], [0, 600, 300, 1000])  # slope 2000 on first rise
    k, r2 = stiffness(d, f, int(np.argmax(f)), 0.1, 0.5)
    assert k == pytest.approx(2000.0, rel=1e-9) and r2 == pytest.approx(1.0)


def test_lognormal_fit_recovers_parameters():
    rng = np.random.default_rng(42)
    e50, sigma = 2.5, 0.4
    e = np.exp(rng.normal(math.log(e50), sigma, 2000))
    fit = fit_lognormal(e)
    assert fit["n"] == 2000
    assert fit["E50"] == pytest.approx(e50, rel=0.05)
    assert fit["sigma"] == pytest.approx(sigma, rel=0.05)
    assert fit["ks_statistic"] < 0.04
    assert fit["r_squared"] > 0.995
    assert lognormal_cdf(e50, e50, sigma) == pytest.approx(0.5)
    assert lognormal_cdf(e50 * math.exp(sigma), e50, sigma) == pytest.approx(0.8413447, rel=1e-6)
    assert lognormal_cdf(0.0, e50, sigma) == 0.0
    p = lognormal_cdf(np.sort(e), e50, sigma)
    assert np.all(np.diff(p) >= 0)


def test_lognormal_degenerate_inputs():
    assert math.isnan(fit_lognormal([])["E50"])
    one = fit_lognormal([3.0, -1.0, np.nan])
    assert one["n"] == 1 and one["E50"] == pytest.approx(3.0) and math.isnan(one["sigma"])
    same = fit_lognormal([2.0, 2.0, 2.0])
    assert same["sigma"] == 0.0 and math.isnan(same["ks_statistic"])
