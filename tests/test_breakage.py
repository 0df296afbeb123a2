"""Breakage parameters (silcsim.analysis.breakage): analytic and synthetic cases."""
import math

import numpy as np
import pandas as pd
import pytest

from silcsim.analysis import breakage as B


def test_t_values_of_a_known_distribution():
    # fragments of 1, 2, 3, 5 and 11 mm with masses 1, 2, 3, 4, 10 g; initial size 20 mm:
    # t2 (10 mm) passes 1+2+3+4 = 10 g of 20 -> 50 %; t4 (5 mm, strictly smaller) 6 g
    # -> 30 %; t10 (2 mm) 1 g -> 5 %; t25 (0.8 mm) none
    d = [1.0, 2.0, 3.0, 5.0, 11.0]
    m = [1.0, 2.0, 3.0, 4.0, 10.0]
    t = B.t_values(d, m, 20.0, ns=(2, 4, 10, 25))
    assert t == {2: 50.0, 4: 30.0, 10: 5.0, 25: 0.0}


def test_t_family_flags_sieves_finer_than_the_spheres():
    df = pd.DataFrame({"equivalent_diameter_mm": [0.5, 12.0], "mass_g": [1.0, 99.0]})
    row = B.t_family(df, 12.0, sphere_diameter_max_mm=1.0)
    assert row["t10_pct"] == pytest.approx(1.0)
    assert row["t10_sieve_mm"] == pytest.approx(1.2) and row["t10_resolved"]
    assert not row["t25_resolved"] and not row["t75_resolved"] and row["t2_resolved"]


def test_kwh_per_t():
    # 3600 J/kg = 1 kWh/t; 3600 mJ on 1 g is 3600 J/kg
    assert B.kwh_per_t(3600.0, 1.0) == pytest.approx(1.0)


@pytest.mark.parametrize("A,b", [(45.0, 1.2), (60.0, 0.4), (30.0, 3.0)])
def test_jk_fit_recovers_known_parameters_within_their_se(A, b):
    """Over 100 noisy synthetic campaigns the fitted A, b and A*b lie within 2 standard
    errors of the truth about as often as they should (95 % nominal; the model is
    non-linear, so a little less), and on average they are unbiased."""
    ecs = np.repeat(np.geomspace(0.05, 5.0 / b, 8), 5)
    noise, hits, est = 1.0, {"A": 0, "b": 0, "Ab": 0}, []
    for seed in range(100):
        rng = np.random.default_rng(seed)
        fit = B.fit_jk(ecs, B.jk_t10(ecs, A, b) + rng.normal(0, noise, ecs.size))
        for k, v in (("A", A), ("b", b), ("Ab", A * b)):
            hits[k] += abs(fit[k] - v) < 2 * fit[k + "_se"]
        est.append((fit["A"], fit["b"], fit["Ab"]))
        assert fit["n"] == ecs.size
        assert fit["rms_residual_pct"] == pytest.approx(noise, rel=0.4)
    assert min(hits.values()) >= 85, hits
    assert np.mean(est, axis=0) == pytest.approx([A, b, A * b], rel=0.03)


def test_jk_fit_needs_a_rise_with_energy():
    assert math.isnan(B.fit_jk([1.0, 1.0, 1.0], [5.0, 6.0, 7.0])["A"])
    assert math.isnan(B.fit_jk([1.0, 2.0], [5.0, 6.0])["A"])


def test_lognormal_fit_and_breakage_probability():
    rng = np.random.default_rng(3)
    e = np.exp(rng.normal(math.log(80.0), 0.5, 4000))
    fit = B.lognormal_fit(e)
    assert abs(fit["E50"] - 80.0) < 3 * fit["E50_se"]
    assert abs(fit["sigma"] - 0.5) < 3 * fit["sigma_se"]
    assert B.breakage_probability(80.0, 80.0, 0.5) == pytest.approx(0.5)
    # one sigma above the median: Phi(1)
    assert B.breakage_probability(80.0 * math.exp(0.5), 80.0, 0.5) == pytest.approx(0.841345,
                                                                                   abs=1e-6)
    # the empirical fraction broken at E50 e^sigma matches the model
    assert np.mean(e < 80.0 * math.exp(0.5)) == pytest.approx(0.8413, abs=0.02)


def test_e50_size_fit_recovers_einf_d0_phi():
    Einf, d0, phi = 50.0, 6.0, 1.4
    d = np.array([2.0, 4.0, 6.0, 10.0, 16.0, 25.0, 40.0])
    rng = np.random.default_rng(11)
    truth = B.e50_size(d, Einf, d0, phi)
    se = 0.02 * truth
    fit = B.fit_e50_size(d, truth + rng.normal(0, se), se)
    for k, v in (("Einf", Einf), ("d0_mm", d0), ("phi", phi)):
        assert abs(fit[k] - v) < 3 * fit[k + "_se"], (k, fit)
    assert math.isnan(B.fit_e50_size(d[:3], truth[:3])["Einf"])


def test_tavares_king_damage_sequence_and_gamma_fit():
    Em0, Ek, gamma = 100.0, 40.0, 4.0
    seq = B.tk_damage_sequence(Ek, Em0, gamma, 100)
    # the fracture energy falls impact by impact until it is below the impact energy
    em = seq["fracture_energy_left"].to_numpy()
    assert seq["broken"].iloc[-1] and not seq["broken"].iloc[:-1].any()
    assert np.all(np.diff(em[:-1]) < 0)
    assert B.impacts_to_break(Ek, Em0, gamma) == len(seq)
    # the first impact's damage satisfies the implicit equation
    d1 = seq["damage"].iloc[0]
    assert d1 == pytest.approx((2 * gamma / (2 * gamma - 5 * d1 + 5) * Ek / Em0)
                               ** (2 * gamma / 5), rel=1e-12)
    assert len(seq) >= 4
    # gamma back from the damages before breakage, also with noise
    fit = B.fit_tk_gamma(Ek, Em0, seq["damage"].to_numpy()[:-1])
    assert fit["gamma"] == pytest.approx(gamma, rel=1e-6)
    # with measurement noise: within 2 SE about as often as a t-distribution with 4
    # degrees of freedom says (88 %)
    d = seq["damage"].to_numpy()[:-1]
    hits = 0
    for seed in range(100):
        rng = np.random.default_rng(seed)
        fit = B.fit_tk_gamma(Ek, Em0, d + rng.normal(0, 0.01, len(d)))
        hits += abs(fit["gamma"] - gamma) < 2 * fit["gamma_se"]
    assert hits >= 78
    # a weaker impact needs more of them
    assert B.impacts_to_break(20.0, Em0, gamma) > B.impacts_to_break(Ek, Em0, gamma)


def test_stiffness_damage():
    d = B.stiffness_damage([100.0, 90.0, 45.0])
    assert d[:2] == pytest.approx([0.1, 0.5]) and np.isnan(d[2])


def test_liberation_spectrum_of_known_fragments():
    # 4 fragments: pure strong (2 spheres), pure weak (1), half-half (2), one of 3 with
    # one weak sphere; equal spheres of volume v
    labels = np.array([0, 0, 1, 2, 2, 3, 3, 3])
    weak = np.array([0, 0, 1, 1, 0, 1, 0, 0], bool)
    r = np.full(8, 1.0)
    pc = B.fragment_phase_content(labels, weak, r, 2.0)
    assert pc["weak_fraction"].tolist() == pytest.approx([0.0, 1.0, 0.5, 1 / 3])
    spec = B.liberation_spectrum(pc).set_index("weak_content_class_pct")
    assert spec.loc["0", "mass_pct"] == pytest.approx(25.0)
    assert spec.loc["100", "mass_pct"] == pytest.approx(12.5)
    assert spec.loc["40-50", "mass_pct"] == pytest.approx(25.0)
    assert spec.loc["30-40", "mass_pct"] == pytest.approx(37.5)
    assert spec["mass_pct"].sum() == pytest.approx(100.0)
    # the weak phase: 3 spheres; one liberated (100 class)
    assert spec.loc["100", "weak_phase_mass_pct"] == pytest.approx(100 / 3)
    assert spec["weak_phase_mass_pct"].sum() == pytest.approx(100.0)
