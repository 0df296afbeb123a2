"""The adaptive stop rule (analysis.fracture_over, run.stop: adaptive): its decision is a
ratio of the run to itself, so it must not depend on how many bonds the specimen has."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from silcsim.analysis import breaking_rate, collapse_index, fracture_over
from silcsim.config import load_config
from silcsim.experiments import run_job

DEMO = str(Path(__file__).resolve().parent.parent / "configs" / "demo.yaml")

DT = 1e-4          # ms between samples
RULE = dict(window_ms=0.02, force_fraction=0.2, rate_fraction=0.05)


def _test_series(n_bonds: int, trickle_share: float, t_end: float = 0.8, lull=None):
    """A synthetic SILC record: a force peak at 0.2 ms collapsing by 0.24 ms, a burst of
    breaks (20 % of the bonds over 0.2-0.24 ms), then breaks at `trickle_share` of the
    burst's rate for as long as the record runs (the ball never stops). `lull`: (t0, t1)
    a pause in the burst."""
    t = np.arange(0.0, t_end, DT)
    force = np.where(t < 0.2, 1500.0 * t / 0.2, 1500.0 * np.exp(-(t - 0.2) / 0.01))
    burst_rate = 0.2 * n_bonds / 0.04                   # bonds per ms during the burst
    rate = np.where((t > 0.2) & (t < 0.24), burst_rate, trickle_share * burst_rate)
    rate[t < 0.2] = 0.0
    if lull is not None:
        rate[(t >= lull[0]) & (t < lull[1])] = 0.0
        rate[(t >= lull[1]) & (t < lull[1] + 0.04)] = burst_rate
    broken = np.floor(np.cumsum(rate) * DT)
    return t, force, broken


def _stop_time(t, force, broken, **rule):
    """The first multiple of 0.002 ms at which the rule says the fracture is over."""
    for k in range(200, len(t), 20):
        if fracture_over(t[:k], force[:k], broken[:k], **(rule or RULE))["over"]:
            return t[k - 1]
    return None


def test_breaking_rate_counts_the_bonds_of_each_window():
    t = np.arange(10) * 0.01
    broken = np.array([0, 1, 1, 3, 6, 6, 6, 7, 7, 7], float)
    r = breaking_rate(t, broken, 0.02)
    assert r.tolist() == [0, 1, 1, 2, 5, 3, 0, 1, 1, 0]


def test_collapse_index_is_the_first_sample_below_the_fraction_after_the_peak():
    f = np.array([0, 5, 10, 8, 1.9, 3, 0.5])
    assert collapse_index(f, 0.2) == 4
    assert collapse_index(np.array([0, 5, 10, 9]), 0.2) == -1
    assert collapse_index(np.zeros(5), 0.2) == -1


@pytest.mark.parametrize("n_bonds", [2_000, 20_000, 200_000, 2_000_000])
def test_stop_time_does_not_depend_on_the_bond_count(n_bonds):
    """A trickle at 1 % of the fracture's rate goes on for ever (a kinematic ball): the
    rule stops the same time after the collapse whatever the bond count, where 'no bond
    broken for a while' never stops a finely resolved specimen."""
    t, f, b = _test_series(n_bonds, trickle_share=0.01)
    stop = _stop_time(t, f, b)
    assert stop is not None
    ref = _stop_time(*_test_series(2_000, trickle_share=0.01))
    assert stop == pytest.approx(ref, abs=0.003)
    # after the collapse (0.2 + 0.01 ln 5 = 0.216 ms) the burst ends at 0.24 ms; the
    # window count is low from 0.26 ms and has to stay low for one more window: 0.28 ms
    assert 0.275 <= stop <= 0.285
    # with 2 million bonds the trickle breaks ~100 bonds in every 0.01 ms
    if n_bonds >= 200_000:
        k = np.searchsorted(t, 0.7)
        assert b[k] - b[k - 100] > 10


def test_a_rate_that_stays_high_is_not_over():
    """Crushing that goes on at a fifth of the fracture's rate: not over."""
    t, f, b = _test_series(20_000, trickle_share=0.2)
    assert _stop_time(t, f, b) is None


def test_no_collapse_no_stop():
    t = np.arange(0.0, 0.5, DT)
    f = 1000.0 * t                        # still rising
    b = np.floor(100 * t)
    assert not fracture_over(t, f, b, **RULE)["over"]
    assert not fracture_over(t, f, np.zeros_like(t), **RULE)["over"]


def test_a_lull_shorter_than_the_window_does_not_end_the_fracture():
    """A pause between two bursts of breaking, shorter than the window, is not the end."""
    t, f, b = _test_series(20_000, trickle_share=0.0, lull=(0.23, 0.245))
    stop = _stop_time(t, f, b)
    assert stop is not None and stop > 0.245 + 0.04


def test_demo_run_stops_on_the_rule_and_says_when(tmp_path):
    """A whole SILC run with the default adaptive stop ends on fracture_over, well before
    its cap, and its summary says which criterion ended it and when after the peak."""
    cfg = load_config(DEMO, ["specimen.seed=2"])
    row = run_job(cfg, tmp_path / "run", progress=False)
    assert row["stop_reason"] == "fracture_over"
    assert "collapsed" in row["stop_criterion"]
    assert row["time_end_ms"] < row["time_contact_analytic_ms"] + 0.5 * row["time_cap_ms"]
    assert 0 < row["collapse_time_after_peak_ms"] < row["stop_time_after_peak_ms"]
    window = cfg["run"]["stop_rate_window"]
    assert row["stop_time_after_peak_ms"] >= row["collapse_time_after_peak_ms"] + window
    # the rate it compared: at most rate_fraction of the peak rate
    assert row["breaking_rate_end_pct_per_ms"] <= (
        cfg["run"]["stop_rate_fraction"] * row["breaking_rate_peak_pct_per_ms"] + 1e-9)


def test_the_ball_loading_the_fragments_again_holds_the_stop():
    """After the collapse the ball meets the fragments and the force rises again above
    the collapse fraction with few breaks: not over until it has been low for a window."""
    t, f, b = _test_series(20_000, trickle_share=0.0)
    f = f.copy()
    assert _stop_time(t, f, b) == pytest.approx(0.28, abs=0.003)   # without: 0.28 ms
    again = (t > 0.25) & (t < 0.31)
    f[again] = 0.3 * 1500.0
    stop = _stop_time(t, f, b)
    assert stop is not None and stop >= 0.31 + RULE["window_ms"] - 1e-9


def test_ucs_stops_past_its_peak_even_with_a_residual_strength():
    """A crushed column under closing platens that keeps 40 % of its strength (above the
    0.2 collapse fraction) stops once the platens have gone as far past the peak as up
    to it; a stress still rising does not."""
    from silcsim.experiments.ucs import has_failed, past_peak

    strain = np.linspace(0, 0.03, 301)
    peak_at = 0.01
    stress = np.where(strain < peak_at, 30 * strain / peak_at,
                      np.maximum(0.4 * 30, 30 - 3000 * (strain - peak_at)))
    done = [k for k in range(2, len(strain)) if past_peak(stress[:k], strain[:k])]
    assert done and strain[done[0] - 1] == pytest.approx(2 * peak_at, abs=2e-4)
    assert not any(has_failed(stress[:k], 0.2) for k in range(2, len(strain)))
    assert not past_peak(30 * strain, strain)                    # still rising


def test_dynamic_ball_stops_on_the_rule_or_its_rebound(tmp_path):
    cfg = load_config(DEMO, ["ball.mode=dynamic", "specimen.seed=3"])
    row = run_job(cfg, tmp_path / "dyn", progress=False)
    assert row["stop_reason"] in ("fracture_over", "ball_rebounded"), row["stop_reason"]
    assert row["time_end_ms"] < row["time_contact_analytic_ms"] + 0.5 * row["time_cap_ms"]
