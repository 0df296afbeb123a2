"""material.macro / material.calibration: macroscopic targets inverted at load time."""
from pathlib import Path

import pytest
import yaml

from silcsim.calibration import THESIS, Calibration, invert
from silcsim.config import DEFAULTS, dump_yaml, flatten, load_config, load_raw, resolve
from silcsim.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
MACRO = {"material": {"macro": {"youngs_modulus": "1.8 GPa", "ucs": "27.9 MPa"}}}


def test_defaults_have_no_macro_targets():
    assert DEFAULTS["material"]["macro"] == {"youngs_modulus": None, "ucs": None}
    assert DEFAULTS["material"]["calibration"] is None
    assert resolve({}) == DEFAULTS


def test_macro_resolves_to_the_inverted_beam_values_and_is_recorded():
    c = resolve(MACRO)
    yb, cb = invert(1800.0, 27.9, 0.25, 1.0, THESIS)
    assert c["material"]["youngs_modulus"] == yb
    assert c["material"]["cohesion"] == cb
    assert c["material"]["macro"] == {"youngs_modulus": 1800.0, "ucs": 27.9}
    flat = flatten(c)                           # the summary.parquet config.* columns
    assert flat["material.macro.youngs_modulus"] == 1800.0
    assert flat["material.macro.ucs"] == 27.9
    assert flat["material.youngs_modulus"] == yb and flat["material.cohesion"] == cb


def test_macro_resolve_is_idempotent_and_round_trips(tmp_path):
    c = resolve(MACRO)
    assert resolve(c) == c
    assert resolve(resolve(c)) == c
    p = tmp_path / "resolved.yaml"
    p.write_text(dump_yaml(c))
    assert load_config(p) == c


def test_macro_uses_the_beam_poisson_ratio_and_friction():
    c = resolve({"material": {"poisson_ratio": 0.5, "tan_angle": 0.6,
                              "macro": {"youngs_modulus": "2 GPa", "ucs": "30 MPa"}}})
    yb, cb = invert(2000.0, 30.0, 0.5, 0.6)
    assert c["material"]["youngs_modulus"] == yb and c["material"]["cohesion"] == cb


def test_one_target_only():
    c = resolve({"material": {"macro": {"ucs": "27.9 MPa"}}})
    assert c["material"]["youngs_modulus"] == DEFAULTS["material"]["youngs_modulus"]
    assert c["material"]["cohesion"] == pytest.approx(37.0995, abs=1e-4)
    c = resolve({"material": {"youngs_modulus": "50 GPa", "macro": {"ucs": "27.9 MPa"}}})
    assert c["material"]["youngs_modulus"] == 50000.0      # not a target: stays as given


def test_explicit_beam_value_and_target_conflict_is_one_line():
    with pytest.raises(ConfigError) as e:
        resolve({"material": {"cohesion": "40 MPa", "macro": {"ucs": "27.9 MPa"}}})
    msg = str(e.value)
    assert msg.startswith("material.cohesion: given (40 MPa) together with "
                          "material.macro.ucs (27.9 MPa")
    assert "material.cohesion: null" in msg and "\n" not in msg
    with pytest.raises(ConfigError, match=r"^material.youngs_modulus: given"):
        resolve({"material": {"youngs_modulus": "3.35 GPa",
                              "macro": {"youngs_modulus": "1.8 GPa"}}})


def test_explicit_value_that_agrees_is_accepted():
    yb, cb = invert(1800.0, 27.9)
    c = resolve({"material": {"youngs_modulus": yb, "cohesion": cb, **MACRO["material"]}})
    assert c == resolve(MACRO)


def test_null_drops_a_base_files_beam_values(tmp_path):
    (tmp_path / "rock.yaml").write_text(
        f"base: {CONFIGS / 'demo.yaml'}\nmaterial:\n  youngs_modulus: null\n"
        "  cohesion: null\n  macro: {youngs_modulus: 1.8 GPa, ucs: 27.9 MPa}\n")
    c = load_config(tmp_path / "rock.yaml")
    yb, cb = invert(1800.0, 27.9)
    assert c["material"]["youngs_modulus"] == yb and c["material"]["cohesion"] == cb
    assert c["specimen"]["resolution"] == 0.128
    # without the nulls the demo's explicit 3.35 GPa / 37.2 MPa conflict
    (tmp_path / "bad.yaml").write_text(
        f"base: {CONFIGS / 'demo.yaml'}\nmaterial:\n  macro: {{ucs: 27.9 MPa}}\n")
    with pytest.raises(ConfigError, match="material.cohesion: given"):
        load_config(tmp_path / "bad.yaml")
    # a null beam value without a target is still missing
    with pytest.raises(ConfigError, match="material.cohesion: missing value"):
        resolve({"material": {"cohesion": None}})


def test_overrides_set_macro_targets():
    c = load_config(CONFIGS / "demo.yaml", ["material.cohesion=", "material.macro.ucs=20MPa"])
    assert c["material"]["cohesion"] == pytest.approx(20.0 * 2.46 / 1.85)


def test_calibration_file_relative_to_the_config(tmp_path):
    cal = Calibration(K={**THESIS.K, "K1": 0.5, "K2": 0.2, "K5": 2.0, "K6": 1.0},
                      source="my fit")
    (tmp_path / "cal").mkdir()
    cal.save(tmp_path / "cal" / "rock.yaml")
    (tmp_path / "run.yaml").write_text(
        "material:\n  calibration: cal/rock.yaml\n"
        "  macro: {youngs_modulus: 1.8 GPa, ucs: 27.9 MPa}\n")
    c = load_config(tmp_path / "run.yaml")
    assert c["material"]["calibration"] == str(tmp_path / "cal" / "rock.yaml")
    assert c["material"]["youngs_modulus"] == pytest.approx(1800.0 * 1.05 / 0.5)
    assert c["material"]["cohesion"] == pytest.approx(27.9 * 2.0 / 2.0)
    assert resolve(c) == c
    # a calibration without a target changes nothing
    c = resolve({"material": {"calibration": str(tmp_path / "cal" / "rock.yaml")}})
    assert c["material"]["youngs_modulus"] == DEFAULTS["material"]["youngs_modulus"]


@pytest.mark.parametrize("material, fragment", [
    ({"macro": {"ucs": "-27.9 MPa"}}, "material.macro.ucs: must be > 0"),
    ({"macro": {"youngs_modulus": "1.8 mm"}}, "material.macro.youngs_modulus: unit 'mm'"),
    ({"macro": {"modulus": "1.8 GPa"}}, "material.macro.modulus: unknown key"),
    ({"macro": {"ucs": "27.9 MPa"}, "calibration": "/nonexistent/cal.yaml"},
     "material.calibration: file not found"),
])
def test_bad_macro_configs_are_one_line(material, fragment):
    with pytest.raises(ConfigError) as e:
        resolve({"material": material})
    assert str(e.value).startswith(fragment) and "\n" not in str(e.value)


def test_bad_calibration_file_and_impossible_inversion(tmp_path):
    (tmp_path / "bad.yaml").write_text("K: {K1: oops}\n")
    with pytest.raises(ConfigError, match=r"^material.calibration: .*K.K1: expected"):
        resolve({"material": {"calibration": str(tmp_path / "bad.yaml"),
                              "macro": {"ucs": "27.9 MPa"}}})
    (tmp_path / "half.yaml").write_text("K: {K1: 0.5, K2: 0.2}\n")
    with pytest.raises(ConfigError, match=r"^material.macro.ucs: calibration .*has no K5"):
        resolve({"material": {"calibration": str(tmp_path / "half.yaml"),
                              "macro": {"ucs": "27.9 MPa"}}})
    (tmp_path / "neg.yaml").write_text("K: {K1: 0.5, K2: 0.2, K5: 1.8, K6: -1.5}\n")
    with pytest.raises(ConfigError, match=r"^material.tan_angle: must be > -K6 = 1.5"):
        resolve({"material": {"calibration": str(tmp_path / "neg.yaml"),
                              "macro": {"ucs": "27.9 MPa"}}})


def test_campaign_sweeps_macro_targets(tmp_path):
    """The thesis 5.3 UCS x Y study can sweep the macroscopic values its figures plot."""
    from silcsim.campaign import expand, load_campaign

    # the base (with set:) must be valid by itself: beam values replaced by targets
    (tmp_path / "rock.yaml").write_text(
        f"base: {CONFIGS / 'demo.yaml'}\nmaterial:\n  youngs_modulus: null\n"
        "  cohesion: null\n  macro: {youngs_modulus: 1.8 GPa, ucs: 27.9 MPa}\n")
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({
        "name": "ucs-y-macro", "base": "rock.yaml",
        "grid": {"material.macro.youngs_modulus": ["1 GPa", "2 GPa"],
                 "material.macro.ucs": ["20 MPa", "30 MPa", "40 MPa"]},
        "output": str(tmp_path / "out")}))
    jobs = expand(load_campaign(tmp_path / "c.yaml"))
    assert len(jobs) == 6
    for j in jobs:
        m = j.config["material"]
        yb, cb = invert(m["macro"]["youngs_modulus"], m["macro"]["ucs"])
        assert m["youngs_modulus"] == yb and m["cohesion"] == cb
    assert len({j.job_id for j in jobs}) == 6


def test_presets_unchanged():
    for p in sorted(CONFIGS.glob("*.yaml")):
        c = load_config(p)
        assert c["material"]["macro"] == {"youngs_modulus": None, "ucs": None}
        assert resolve(load_raw(p)) == c
