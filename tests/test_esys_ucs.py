"""silcsim's virtual UCS / direct-tension test against ESyS-Particle 2.3.5 on the same
specimen (tests/data/esys_ucs): stress-strain series, Y, peak stress, first failure."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "esys_ucs"
_spec = importlib.util.spec_from_file_location("esys_ucs_compare",
                                               ROOT / "benchmarks" / "esys_ucs" / "compare.py")
compare = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compare)


@pytest.mark.parametrize("case, steps", [("ucs", 11500), ("tension", 4500)])
def test_matches_esys_on_the_same_specimen(tmp_path, case, steps):
    e = compare.esys_series(DATA / case)
    s = compare.silcsim_series(DATA / case, tmp_path / "run", steps=steps)
    e = e[e["step"] <= s["step"].max()]
    r = compare.comparison(DATA / case, e, s)
    assert r["pre_break_samples"] >= 30
    # same forces until the first bond breaks: round-off only
    assert r["pre_break_max_rel_diff_stress"] < 1e-4, r
    # strains agree to ESyS's print resolution of its layer sums
    assert r["pre_break_max_abs_diff_strain"] < 2 * r["esys_strain_print_resolution"], r
    assert r["esys"]["first_break_step"] == r["silcsim"]["first_break_step"]
    assert abs(r["youngs_modulus_MPa_ratio"] - 1) < 1e-3, r
    assert abs(r["peak_stress_MPa_ratio"] - 1) < 0.01, r
    assert abs(r["esys"]["step_at_peak"] - r["silcsim"]["step_at_peak"]) <= 200, r
