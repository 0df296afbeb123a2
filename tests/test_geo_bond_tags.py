"""specimen.from_geo with several bond materials: the file's bond tags map to the strong,
weak and interface bonds (specimen.geo_bond_tags); a tag with no material is refused."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from silcsim.config import load_config
from silcsim.errors import ConfigError
from silcsim.specimen import build_specimen, write_geo
from silcsim.specimen.model import BOND_INTERFACE, BOND_STRONG, BOND_WEAK

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "configs" / "demo.yaml"


def _spec(overrides=()):
    cfg = load_config(DEMO, list(overrides))
    return build_specimen(cfg["specimen"], ROOT / "configs")


def test_a_two_phase_specimen_round_trips_through_geo(tmp_path):
    two = _spec(["specimen.phases.grade=0.4", "specimen.phases.grains=20"])
    assert set(np.unique(two.bond_material)) == {BOND_STRONG, BOND_WEAK, BOND_INTERFACE}
    geo = tmp_path / "two.geo"
    write_geo(two, geo)
    back = _spec([f"specimen.from_geo={geo}"])
    assert np.array_equal(back.bond_material, two.bond_material)
    # another numbering of the three families
    swapped = _spec([f"specimen.from_geo={geo}", "specimen.geo_bond_tags=[2, 1, 3]"])
    assert np.array_equal(swapped.bond_material == BOND_WEAK, two.bond_material == BOND_STRONG)


def test_a_tag_without_material_is_refused(tmp_path):
    one = _spec()
    one.bond_tags[:5] = 7
    geo = tmp_path / "odd.geo"
    write_geo(one, geo)
    with pytest.raises(ConfigError, match=r"bonds tagged 7, which specimen.geo_bond_tags"):
        _spec([f"specimen.from_geo={geo}"])
    ok = _spec([f"specimen.from_geo={geo}", "specimen.geo_bond_tags=[1, 7, 3]"])
    assert (ok.bond_material == BOND_WEAK).sum() == 5
    with pytest.raises(ConfigError, match="specimen.geo_bond_tags: .*two bond materials"):
        _spec([f"specimen.from_geo={geo}", "specimen.geo_bond_tags=[1, 1, 7]"])
