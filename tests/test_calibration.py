"""Calibration relations, K-value fits, inversion and the `silcsim calibrate` CLI."""
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from silcsim.calibration import (
    RELATIONS,
    THESIS,
    THESIS_K,
    THESIS_R2,
    Calibration,
    calibration_points,
    comparison_table,
    compressive_modulus,
    compressive_strength,
    fit_calibration,
    fit_relation,
    format_comparison,
    invert,
    load_calibration,
    plot_calibration,
    tensile_modulus,
    tensile_strength,
)
from silcsim.cli import main
from silcsim.config import flatten, load_config
from silcsim.errors import SilcsimError

# known constants for the synthetic data (deliberately not the thesis's)
TRUE = {"K1": 0.61, "K2": 0.31, "K3": 0.49, "K4": 0.19,
        "K5": 2.10, "K6": 1.20, "K7": 0.33, "K8": 0.55}
GRID_YB = [25e3, 50e3, 75e3, 100e3, 125e3]          # MPa (Table 3.2)
GRID_NU = [0.1, 0.3, 0.5, 0.7, 0.9]
GRID_CB = [25.0, 75.0, 125.0, 175.0, 225.0, 275.0, 325.0]
GRID_TAN = [0.1, 0.6, 1.1, 1.6, 2.1]
NOISE = {"Yc": 0.004, "Yt": 0.004, "UCS": 0.02, "UTS": 0.03}   # relative SD


def _row(exp, yb, nu, cb, tan, k, rng, noise=True):
    e = (lambda rel: 1 + rng.normal(0, NOISE[rel])) if noise else (lambda rel: 1.0)
    r = {"config.experiment": exp, "config.material.youngs_modulus": yb,
         "config.material.poisson_ratio": nu, "config.material.cohesion": cb,
         "config.material.tan_angle": tan, "poisson_ratio": 0.2}
    if exp == "ucs":
        r["youngs_modulus_MPa"] = compressive_modulus(yb, nu, k["K1"], k["K2"]) * e("Yc")
        r["ucs_MPa"] = compressive_strength(cb, tan, k["K5"], k["K6"]) * e("UCS")
        r["peak_stress_MPa"] = r["ucs_MPa"]
    else:
        r["youngs_modulus_MPa"] = tensile_modulus(yb, nu, k["K3"], k["K4"]) * e("Yt")
        r["uts_MPa"] = tensile_strength(cb, tan, k["K7"], k["K8"]) * e("UTS")
        r["peak_stress_MPa"] = r["uts_MPa"]
    return r


def synthetic(k=TRUE, seed=0, noise=True, experiments=("ucs", "tension"),
              yb=GRID_YB, nu=GRID_NU, cb=GRID_CB, tan=GRID_TAN):
    """Summary rows of a Table 3.2 campaign: a (Yb, nu_b) sweep at Cb 175 MPa, tan 1 and a
    (Cb, tan) sweep at Yb 75 GPa, nu_b 0.25, for each experiment."""
    rng = np.random.default_rng(seed)
    rows = []
    for exp in experiments:
        rows += [_row(exp, a, b, 175.0, 1.0, k, rng, noise) for a, b in itertools.product(yb, nu)]
        rows += [_row(exp, 75e3, 0.25, a, b, k, rng, noise)
                 for a, b in itertools.product(cb, tan)]
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ relations

def test_relations_are_the_thesis_equations():
    assert compressive_modulus(75e3, 0.25, 0.568, 0.236) == pytest.approx(
        0.568 * 75e3 / (1 + 0.236 * 0.25))
    assert tensile_modulus(2.0, 0.5, 0.5, 1.0) == pytest.approx(2.0 / 3.0)
    assert compressive_strength(175.0, 1.0, 1.85, 1.46) == pytest.approx(1.85 * 175 / 2.46)
    assert tensile_strength(10.0, 0.5, 0.3, 0.5) == pytest.approx(3.0)
    # numpy arrays broadcast
    v = compressive_strength(np.array([25.0, 50.0]), np.array([0.1, 2.1]), 1.85, 1.46)
    assert v.shape == (2,)
    assert [RELATIONS[r].ks for r in ("Yc", "Yt", "UCS", "UTS")] == [
        ("K1", "K2"), ("K3", "K4"), ("K5", "K6"), ("K7", "K8")]


def test_thesis_table_3_3():
    assert THESIS_K == {"K1": (0.568, 0.00187), "K2": (0.236, 0.00612),
                        "K3": (0.526, 0.00135), "K4": (0.245, 0.00480),
                        "K5": (1.850, 0.0470), "K6": (1.46, 0.0491),
                        "K7": (0.286, 0.0110), "K8": (0.471, 0.0260)}
    assert THESIS_R2 == {"Yc": 0.9996, "Yt": 0.9998, "UCS": 0.9956, "UTS": 0.9868}
    assert THESIS["K5"] == 1.85 and THESIS.SE["K6"] == 0.0491 and THESIS.R2["UTS"] == 0.9868
    assert THESIS.relations == ["Yc", "Yt", "UCS", "UTS"]
    assert load_calibration(None) is THESIS


# --------------------------------------------------------------------- invert

def test_invert_thesis_case_exact_formula():
    yb, cb = invert(1800.0, 27.9)                     # defaults nu_b 0.25, tan 1
    assert yb == 1800.0 * (1 + 0.236 * 0.25) / 0.568
    assert cb == 27.9 * (1.46 + 1.0) / 1.85
    # and back through Eqs 3.1 / 3.3
    assert THESIS.predict("Yc", yb, 0.25) == pytest.approx(1800.0, rel=1e-12)
    assert THESIS.predict("UCS", cb, 1.0) == pytest.approx(27.9, rel=1e-12)


def test_invert_thesis_case_against_table_6_6():
    """Table 6.6 prints Yb 3.35 GPa and Cb 37.2 MPa. Eqs 6.1-6.2 with the printed K values
    give 3.356 GPa and 37.10 MPa: to three significant figures 3.36 and 37.1, i.e. the
    thesis's last printed digit is off by one (it truncated Yb, and its Cb needs K values
    rounded differently, e.g. K6 = 1.471, within the SE). Both agree to 0.3 %."""
    yb, cb = invert(1800.0, 27.9)
    assert f"{yb / 1000:.3g}" == "3.36" and f"{cb:.3g}" == "37.1"
    assert yb / 1000 == pytest.approx(3.35, rel=3e-3)
    assert cb == pytest.approx(37.2, rel=3e-3)
    # the printed Cb lies within the Table 3.3 standard errors of K5, K6
    lo = 27.9 * (1.46 - 0.0491 + 1.0) / (1.85 + 0.047)
    hi = 27.9 * (1.46 + 0.0491 + 1.0) / (1.85 - 0.047)
    assert lo < 37.2 < hi


def test_invert_other_values_and_calibration():
    cal = Calibration(K=TRUE, source="mine")
    yb, cb = invert(2500.0, 40.0, nu_b=0.5, tan_angle=0.6, calibration=cal)
    assert yb == pytest.approx(2500.0 * (1 + 0.31 * 0.5) / 0.61)
    assert cb == pytest.approx(40.0 * (1.2 + 0.6) / 2.1)


@pytest.mark.parametrize("args, fragment", [
    ((-1800.0, 27.9), "youngs_modulus: the macroscopic Young's modulus must be > 0"),
    ((0.0, 27.9), "youngs_modulus"),
    ((1800.0, -27.9), "ucs: the UCS must be > 0"),
    ((1800.0, 0.0), "ucs"),
    ((1800.0, 27.9, 0.25, -1.46), "tan_angle: must be > -K6 = -1.46"),
    ((1800.0, 27.9, 0.25, -3.0), "tan_angle: must be > -K6"),
    ((1800.0, 27.9, -1 / 0.236), "nu_b: must be > -1/K2 = -4.237"),
    ((1800.0, 27.9, -10.0), "nu_b"),
    (("abc", 27.9), "youngs_modulus: expected a number"),
    ((float("nan"), 27.9), "youngs_modulus: expected a finite number"),
    ((1800.0, 27.9, True), "nu_b: expected a number"),
])
def test_invert_bad_inputs_one_line(args, fragment):
    with pytest.raises(SilcsimError) as e:
        invert(*args)
    assert fragment in str(e.value)
    assert "\n" not in str(e.value)


def test_invert_names_the_option_and_missing_k():
    with pytest.raises(SilcsimError, match=r"^--ucs: "):
        invert(1800.0, -1.0, names={"ucs": "--ucs"})
    partial = Calibration(K={"K1": 0.5, "K2": 0.2}, source="half.yaml")
    assert invert(1800.0, 27.9, calibration=Calibration(K=THESIS.K))[0] > 0
    with pytest.raises(SilcsimError, match=r"calibration half.yaml: has no K5 \(Eq. 3.3"):
        invert(1800.0, 27.9, calibration=partial)
    with pytest.raises(SilcsimError, match="K1 must be > 0"):
        invert(1800.0, 27.9, calibration=Calibration(K={**THESIS.K, "K1": -0.5}))


# ------------------------------------------------------------------------ fit

def test_fit_recovers_exact_constants_without_noise():
    cal = fit_calibration(synthetic(noise=False))
    for k, v in TRUE.items():
        assert cal.K[k] == pytest.approx(v, rel=1e-6), k
        assert cal.SE[k] < 1e-6 * v
    assert all(cal.R2[r] == pytest.approx(1.0, abs=1e-9) for r in RELATIONS)
    assert cal.n_points == {"Yc": 25, "Yt": 25, "UCS": 35, "UTS": 35}


def test_fit_recovers_constants_within_their_standard_errors():
    cal = fit_calibration(synthetic(seed=1), source="synthetic")
    for k, v in TRUE.items():
        se = cal.SE[k]
        assert 0 < se < 0.05 * v, (k, se)
        assert abs(cal.K[k] - v) < 4 * se, (k, cal.K[k], v, se)
    for r in RELATIONS:
        assert 0.99 < cal.R2[r] < 1.0, r
    assert cal.source == "synthetic"


@pytest.mark.parametrize("relation, k", [("UCS", "K5"), ("Yt", "K3")])
def test_fit_standard_errors_match_the_scatter_of_repeated_fits(relation, k):
    """The covariance SE is the SD of the estimate over independent noise draws (on the
    quick campaign's 3 x 3 grids, relative scatter)."""
    exp = "ucs" if relation == "UCS" else "tension"
    est, ses = [], []
    for seed in range(60):
        df = synthetic(seed=100 + seed, experiments=(exp,), yb=[25e3, 75e3, 125e3],
                       nu=[0.1, 0.5, 0.9], cb=[25.0, 175.0, 325.0], tan=[0.1, 1.1, 2.1])
        p = calibration_points(df)
        p = p[p.relation == relation]
        res = fit_relation(relation, p.x, p.x2, p.measured)
        est.append(res["K"][k])
        ses.append(res["SE"][k])
    ratio = np.std(est, ddof=1) / np.mean(ses)
    assert 0.7 < ratio < 1.4, ratio
    assert abs(np.mean(est) - TRUE[k]) < 3 * np.std(est) / np.sqrt(len(est))


def test_fit_unweighted_is_plain_least_squares():
    df = synthetic(seed=7, experiments=("ucs",))
    p = calibration_points(df)
    p = p[p.relation == "Yc"]
    from scipy.optimize import curve_fit
    popt, _ = curve_fit(lambda X, a, b: compressive_modulus(X[0], X[1], a, b),
                        np.vstack([p.x, p.x2]), p.measured, p0=[0.568, 0.236])
    cal = fit_calibration(df, weighting="none")
    assert cal.K["K1"] == pytest.approx(popt[0], rel=1e-7)
    assert fit_calibration(df).K["K1"] != cal.K["K1"]
    with pytest.raises(SilcsimError, match="weighting must be relative or none"):
        fit_calibration(df, weighting="log")


def test_fit_compression_only_leaves_tension_unfitted():
    cal = fit_calibration(synthetic(seed=2, experiments=("ucs",)))
    assert cal.relations == ["Yc", "UCS"]
    assert cal.K["K3"] is None and cal.R2["UTS"] is None
    text = format_comparison(cal)
    assert "K3" in text and "-" in text
    with pytest.raises(SilcsimError, match="has no K7"):
        cal.predict("UTS", 100.0, 1.0)
    with pytest.raises(SilcsimError, match=r"Yt \(Eq. 3.2\) needs tension runs"):
        fit_calibration(synthetic(seed=2, experiments=("ucs",)), relations=["Yc", "Yt"])


@pytest.mark.parametrize("nu, fragment", [
    ([0.25, 0.25], "got 1 point (1 value of nu_b)"),
    ([0.1, 0.9], "got 2 points (2 values of nu_b)"),
    ([0.5], "got 1 point (1 value of nu_b)"),
])
def test_fit_too_few_distinct_points_is_one_line(nu, fragment):
    rng = np.random.default_rng(0)
    rows = [_row("ucs", 75e3, n, 175.0, 1.0, TRUE, rng) for n in nu for _ in range(3)]
    rows += [_row("ucs", 75e3, 0.25, c, t, TRUE, rng) for c in GRID_CB for t in GRID_TAN]
    with pytest.raises(SilcsimError) as e:
        fit_calibration(pd.DataFrame(rows))
    msg = str(e.value)
    assert msg.startswith("fit: Yc (Eq. 3.1, K1, K2) needs ucs runs at >= 3 distinct")
    assert fragment in msg and "\n" not in msg


def test_fit_one_yb_is_enough_but_one_tan_is_not():
    rng = np.random.default_rng(0)
    rows = [_row("ucs", 75e3, n, 175.0, 1.0, TRUE, rng, noise=False) for n in GRID_NU]
    rows += [_row("ucs", 75e3, 0.25, c, 1.0, TRUE, rng, noise=False) for c in GRID_CB]
    with pytest.raises(SilcsimError, match=r"UCS \(Eq. 3.3, K5, K6\).*\(1 value of tanAngle\)"):
        fit_calibration(pd.DataFrame(rows))
    # with UCS left out, Yc alone (one Yb, five nu_b) fits
    cal = fit_calibration(pd.DataFrame(rows), relations=["Yc"])
    assert cal.K["K1"] == pytest.approx(TRUE["K1"]) and cal.K["K5"] is None


def test_fit_no_usable_rows():
    with pytest.raises(SilcsimError, match="fit: no ucs or tension runs"):
        fit_calibration(pd.DataFrame())
    silc = pd.DataFrame({"config.experiment": ["silc"] * 3, "fracture_force_N": [1, 2, 3]})
    with pytest.raises(SilcsimError, match="among the 3 summary rows"):
        fit_calibration(silc)
    nan = synthetic(seed=0, experiments=("ucs",))
    nan["ucs_MPa"] = np.nan
    cal = fit_calibration(nan)         # failed strength measurements drop out
    assert cal.relations == ["Yc"]
    with pytest.raises(SilcsimError, match="config.experiment"):
        fit_calibration(pd.DataFrame({"x": [1.0]}))


def test_fit_pairs_use_each_relation_own_sweep():
    """Strength rows of the (Yb, nu_b) sweep (all at Cb 175, tan 1) follow no Eq. 3.3 in
    this synthetic set: the paired fit ignores them, --all-rows does not."""
    df = synthetic(noise=False, experiments=("ucs",))
    sweep_y = df["config.material.cohesion"].eq(175.0) & df["config.material.tan_angle"].eq(1.0)
    df.loc[sweep_y, "ucs_MPa"] *= 1 + df.loc[sweep_y, "config.material.poisson_ratio"]
    paired = fit_calibration(df)
    assert paired.K["K5"] == pytest.approx(TRUE["K5"], rel=1e-6)
    assert paired.n_points["UCS"] == 35 and paired.n_points["Yc"] == 25
    every = fit_calibration(df, pairs=False)
    assert every.n_points["UCS"] == 60 and every.R2["UCS"] < 0.999
    assert every.K["K1"] == pytest.approx(TRUE["K1"], rel=1e-6)     # moduli unaffected


def test_fit_tension_strength_sign_and_repeats():
    df = synthetic(seed=4, experiments=("tension",))
    df["uts_MPa"] = -df["uts_MPa"]          # a signed tensile peak
    df = pd.concat([df, synthetic(seed=5, experiments=("tension",))], ignore_index=True)
    cal = fit_calibration(df)
    assert cal.K["K7"] == pytest.approx(TRUE["K7"], rel=0.05)
    assert cal.n_points["UTS"] == 70      # repeats count as points, distinct points 35


def test_comparison_table_ratios():
    cal = fit_calibration(synthetic(noise=False))
    t = comparison_table(cal)
    assert list(t["K"]) == [f"K{i}" for i in range(1, 9)]
    r = t.set_index("K")
    assert r.loc["K1", "ratio"] == pytest.approx(TRUE["K1"] / 0.568, rel=1e-6)
    assert r.loc["K6", "reference"] == 1.46 and r.loc["K6", "reference_se"] == 0.0491
    assert r.loc["K8", "reference_r2"] == 0.9868
    text = format_comparison(cal)
    assert "thesis Table 3.3" in text and "R^2" in text
    assert f"{TRUE['K1'] / 0.568:.3f}" in text and "0.568 ± 0.00187" in text


def test_calibration_yaml_round_trip(tmp_path):
    cal = fit_calibration(synthetic(seed=3), source="round trip")
    path = cal.save(tmp_path / "sub" / "cal.yaml")
    assert path.exists() and not list(path.parent.glob(".*"))
    back = Calibration.load(path)
    assert back == cal
    data = yaml.safe_load(path.read_text())
    assert set(data["K"]) == {f"K{i}" for i in range(1, 9)}
    assert data["K"]["K1"]["value"] == cal.K["K1"] and data["r_squared"]["Yc"] == cal.R2["Yc"]
    # partial calibrations keep their nulls
    part = fit_calibration(synthetic(seed=3, experiments=("ucs",)))
    part.save(tmp_path / "part.yaml")
    again = Calibration.load(tmp_path / "part.yaml")
    assert again.K["K3"] is None and again.relations == ["Yc", "UCS"]
    # plain numbers are accepted for hand-written files
    (tmp_path / "hand.yaml").write_text("K: {K1: 0.5, K2: 0.2, K5: 1.9, K6: 1.5}\n")
    hand = Calibration.load(tmp_path / "hand.yaml")
    assert hand.K["K5"] == 1.9 and hand.source.endswith("hand.yaml")


@pytest.mark.parametrize("text, fragment", [
    ("[1, 2]\n", "not a calibration file"),
    ("K: {K9: 1.0}\n", "K.K9: unknown constant"),
    ("K: {K1: abc}\n", "K.K1: expected a finite number or null"),
    ("K: {K1: {value: 1, sd: 2}}\n", "K.K1: unknown field 'sd'"),
    ("K: {K1: 1}\nr_squared: {Yx: 1}\n", "Yx: unknown relation"),
    ("K: [\n", "YAML error"),
])
def test_calibration_file_errors(tmp_path, text, fragment):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(SilcsimError) as e:
        Calibration.load(p)
    assert fragment in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(SilcsimError, match="calibration file not found"):
        Calibration.load(tmp_path / "none.yaml")


def test_plot_writes_png_and_csv(tmp_path):
    df = synthetic(seed=6)
    cal = fit_calibration(df)
    files = plot_calibration(df, cal, tmp_path / "fig")
    assert files["png"].stat().st_size > 10_000
    pts = pd.read_csv(files["points_csv"])
    cur = pd.read_csv(files["curves_csv"])
    assert set(pts["relation"]) == {"Yc", "Yt", "UCS", "UTS"} and len(pts) == 120
    assert np.allclose(pts["ratio"], pts["measured"] / pts["x"])
    c = cur[cur.relation == "UCS"]
    assert np.allclose(c["reference_ratio"], 1.85 / (1.46 + c["x2"]))
    assert np.allclose(c["fitted_ratio"], cal.K["K5"] / (cal.K["K6"] + c["x2"]))
    # one relation only: a single panel
    only = fit_calibration(df, relations=["UCS"])
    files = plot_calibration(df, only, tmp_path / "one")
    assert set(pd.read_csv(files["points_csv"])["relation"]) == {"UCS"}


# ------------------------------------------------------------------------ CLI

def _one_line_error(res, fragment):
    assert res.exit_code == 3, res.output
    assert "Traceback" not in res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), res.output
    assert fragment in lines[0], lines[0]


def test_cli_invert_thesis_case():
    res = CliRunner().invoke(main, ["calibrate", "invert", "--youngs-modulus", "1.8GPa",
                                    "--ucs", "27.9MPa"])
    assert res.exit_code == 0, res.output
    assert "Yb 3.356 GPa" in res.output and "Cb 37.1 MPa" in res.output
    # a bare number where MPa and GPa are both plausible is refused, not read as MPa
    res = CliRunner().invoke(main, ["calibrate", "invert", "--youngs-modulus", "1.8",
                                    "--ucs", "27.9 MPa"])
    assert res.exit_code == 3 and "give the unit" in res.output, res.output
    res = CliRunner().invoke(main, ["calibrate", "invert", "--youngs-modulus", "1800MPa",
                                    "--ucs", "27.9 MPa", "--nu-b", "0.25", "--tan-angle", "1",
                                    "--json"])
    d = json.loads(res.output)
    assert d["beam_youngs_modulus_MPa"] == 1800.0 * (1 + 0.236 * 0.25) / 0.568
    assert d["cohesion_MPa"] == 27.9 * 2.46 / 1.85


@pytest.mark.parametrize("args, fragment", [
    (["--youngs-modulus", "-1.8GPa", "--ucs", "27.9MPa"], "--youngs-modulus: the macro"),
    (["--youngs-modulus", "0", "--ucs", "27.9MPa"], "--youngs-modulus"),
    (["--youngs-modulus", "1.8GPa", "--ucs", "-1MPa"], "--ucs: the UCS must be > 0"),
    (["--youngs-modulus", "1.8GPa", "--ucs", "27.9MPa", "--tan-angle", "-1.46"],
     "--tan-angle: must be > -K6 = -1.46"),
    (["--youngs-modulus", "1.8GPa", "--ucs", "27.9MPa", "--nu-b", "-5"],
     "--nu-b: must be > -1/K2"),
    (["--youngs-modulus", "1.8mm", "--ucs", "27.9MPa"], "--youngs-modulus: unit 'mm'"),
    (["--youngs-modulus", "1.8GPa", "--ucs", "27.9MPa", "--nu-b", "x"], "--nu-b: cannot read"),
    (["--youngs-modulus", "1.8GPa", "--ucs", "27.9MPa", "--calibration", "/nonexistent.yaml"],
     "calibration file not found"),
    (["--youngs-modulus", "1.8GPa", "--ucs", "27.9MPa", "--out", "x.yaml"],
     "--config IN.yaml and --out OUT.yaml go together"),
])
def test_cli_invert_bad_inputs(args, fragment):
    _one_line_error(CliRunner().invoke(main, ["calibrate", "invert"] + args), fragment)


def test_cli_invert_with_calibration_writes_config(tmp_path):
    cal = Calibration(K=TRUE, source="mine")
    cal.save(tmp_path / "cal.yaml")
    demo = str(Path(__file__).resolve().parent.parent / "configs" / "demo.yaml")
    out = tmp_path / "out" / "demo-calibrated.yaml"
    res = CliRunner().invoke(main, ["calibrate", "invert", "--youngs-modulus", "2 GPa",
                                    "--ucs", "30MPa", "--calibration", str(tmp_path / "cal.yaml"),
                                    "--config", demo, "--out", str(out), "--tan-angle", "0.6"])
    assert res.exit_code == 0, res.output
    cfg = load_config(out)
    yb, cb = invert(2000.0, 30.0, 0.25, 0.6, cal)
    assert cfg["material"]["youngs_modulus"] == pytest.approx(yb, rel=1e-6)
    assert cfg["material"]["cohesion"] == pytest.approx(cb, rel=1e-6)
    assert cfg["material"]["tan_angle"] == 0.6 and cfg["material"]["poisson_ratio"] == 0.25
    assert cfg["specimen"]["resolution"] == 0.128 and cfg["name"] == "demo"
    assert "calibrate invert" in out.read_text().splitlines()[0]


def _campaign_results(tmp_path, name, experiment, k=TRUE, seed=0):
    """A real campaign folder (manifest + job folders) whose summaries hold synthetic
    measurements of the known constants."""
    from silcsim.campaign import expand, load_campaign, write_manifest

    camp_file = tmp_path / f"{name}.yaml"
    camp_file.write_text(yaml.safe_dump({
        "name": name,
        "base": {"experiment": experiment,
                 "specimen": {"shape": "cylinder", "diameter": "10 mm", "length": "20 mm",
                              "axis": "y", "resolution": 0.128},
                 "material": {"youngs_modulus": "75 GPa", "poisson_ratio": 0.25,
                              "cohesion": "175 MPa", "tan_angle": 1.0}},
        "grid": [{"material.youngs_modulus": ["25 GPa", "75 GPa", "125 GPa"],
                  "material.poisson_ratio": [0.1, 0.5, 0.9]},
                 {"material.cohesion": ["25 MPa", "175 MPa", "325 MPa"],
                  "material.tan_angle": [0.1, 1.1, 2.1]}],
        "output": str(tmp_path / "results" / name)}))
    camp = load_campaign(camp_file)
    jobs = expand(camp)
    write_manifest(camp, jobs)
    rng = np.random.default_rng(seed)
    for j in jobs[:-1]:                   # the last job "not finished yet"
        m = j.config["material"]
        row = {f"config.{a}": b for a, b in flatten(j.config).items()}
        row.update(_row(experiment, m["youngs_modulus"], m["poisson_ratio"], m["cohesion"],
                        m["tan_angle"], k, rng))
        row["job_id"] = j.job_id
        j.out_dir.mkdir(parents=True, exist_ok=True)
        pd.DataFrame([row]).to_parquet(j.out_dir / "summary.parquet")
    return camp.output


def test_cli_fit_campaigns(tmp_path):
    ucs = _campaign_results(tmp_path, "cal-ucs", "ucs")
    ten = _campaign_results(tmp_path, "cal-ten", "tension", seed=1)
    out = tmp_path / "cal.yaml"
    res = CliRunner().invoke(main, ["calibrate", "fit", str(ucs), str(ten), "--out", str(out),
                                    "--plot", str(tmp_path / "plot")])
    assert res.exit_code == 0, res.output
    assert "thesis Table 3.3" in res.output and "K8" in res.output
    assert (tmp_path / "plot" / "fig3_11.png").exists()
    cal = Calibration.load(out)
    assert cal.relations == ["Yc", "Yt", "UCS", "UTS"]
    assert cal.n_points == {"Yc": 9, "Yt": 9, "UCS": 8, "UTS": 8}
    for k, v in TRUE.items():
        assert abs(cal.K[k] - v) < 4 * cal.SE[k], k
    assert "34 runs" in cal.source
    # compression only: the tension constants are reported as not fitted
    res = CliRunner().invoke(main, ["calibrate", "fit", str(ucs), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "not fitted (no runs of their experiment): Yt, UTS" in res.output


def test_cli_fit_errors(tmp_path):
    _one_line_error(CliRunner().invoke(main, ["calibrate", "fit", str(tmp_path / "none")]),
                    "results folder not found")
    _one_line_error(CliRunner().invoke(main, ["calibrate", "fit", str(tmp_path)]),
                    "has no jobs.parquet")
    ucs = _campaign_results(tmp_path, "few", "ucs")
    for p in list((ucs / "jobs").glob("*/summary.parquet"))[3:]:
        p.unlink()
    _one_line_error(CliRunner().invoke(main, ["calibrate", "fit", str(ucs), "--out",
                                              str(tmp_path / "c.yaml")]), "distinct")


def test_calibration_points_columns():
    p = calibration_points(synthetic(seed=0, experiments=("ucs",)))
    assert list(p.columns[:6]) == ["relation", "experiment", "x", "x2", "measured", "ratio"]
    assert math.isclose(p.iloc[0]["ratio"], p.iloc[0]["measured"] / p.iloc[0]["x"])


def test_cli_invert_config_with_macro_targets(tmp_path):
    """A config giving macroscopic targets becomes one with explicit beam values."""
    demo = Path(__file__).resolve().parent.parent / "configs" / "demo.yaml"
    src = tmp_path / "rock.yaml"
    src.write_text(f"base: {demo}\nmaterial:\n  youngs_modulus: null\n  cohesion: null\n"
                   "  macro: {youngs_modulus: 1.8 GPa, ucs: 27.9 MPa}\n")
    out = tmp_path / "beam.yaml"
    res = CliRunner().invoke(main, ["calibrate", "invert", "--youngs-modulus", "2GPa",
                                    "--ucs", "20MPa", "--config", str(src), "--out", str(out)])
    assert res.exit_code == 0, res.output
    m = load_config(out)["material"]
    assert m["macro"] == {"youngs_modulus": None, "ucs": None}
    assert m["youngs_modulus"] == pytest.approx(2000.0 * 1.059 / 0.568, rel=1e-6)
    assert m["cohesion"] == pytest.approx(20.0 * 2.46 / 1.85, rel=1e-6)
