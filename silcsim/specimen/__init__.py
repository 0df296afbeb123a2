"""silcsim.specimen: bonded sphere packings of the test specimens (docs/model.md §8).

    build_specimen(spec_cfg)                 config block -> Specimen (pack, bond, tag,
                                             phases, cracks) or from_geo
    pack(shape, r_min, r_max, seed)          insertion packing -> (positions, radii)
    find_bonds(positions, radii, tolerance)  touching pairs -> (M, 2)
    tag_rod_band(spec, distance)             ESyS rod-band tags (2 near y = 0, else 1)
    add_cracks(spec, count, side_min, side_max, seed)
    assign_phases(spec, grade, grains, seed)
    read_geo / write_geo                     ESyS-Particle .geo
    write_vtu                                ParaView .vtu
    save_npz / load_npz                      lossless silcsim files
    make_shape / Box / Cylinder / Sphere / Mesh
"""
from .bonds import BOND_TOLERANCE, find_bonds, gaps, min_gap, tag_rod_band
from .build import build_specimen, hull_volume, resolve_config, summary
from .cracks import add_cracks, bonds_crossing
from .geo import read_geo, write_geo
from .model import BOND_INTERFACE, BOND_STRONG, BOND_WEAK, TAG_ROD, Specimen
from .npz import load_npz, save_npz
from .packing import MAX_FAILS, last_stats, pack
from .phases import assign_phases, grow_grains
from .shapes import Box, Cylinder, Mesh, Shape, Sphere, make_shape, shape_from_meta
from .vtk import write_vtu


def load_specimen(path) -> Specimen:
    """Read a specimen file by extension: .geo (ESyS) or .npz (silcsim)."""
    from pathlib import Path

    from ..errors import SilcsimError

    suffix = Path(path).suffix.lower()
    if suffix == ".geo":
        return read_geo(path)
    if suffix == ".npz":
        return load_npz(path)
    raise SilcsimError(f"{path}: unknown specimen file type (use .geo or .npz)")


def save_specimen(spec: Specimen, path) -> None:
    """Write a specimen by extension: .geo, .vtu or .npz."""
    from pathlib import Path

    from ..errors import SilcsimError

    suffix = Path(path).suffix.lower()
    if suffix == ".geo":
        write_geo(spec, path)
    elif suffix == ".vtu":
        write_vtu(spec, path)
    elif suffix == ".npz":
        save_npz(spec, path)
    else:
        raise SilcsimError(f"--out {path}: unknown output type; use .geo, .vtu or .npz")


__all__ = [
    "BOND_INTERFACE", "BOND_STRONG", "BOND_TOLERANCE", "BOND_WEAK", "MAX_FAILS",
    "TAG_ROD", "Box", "Cylinder", "Mesh", "Shape", "Specimen", "Sphere", "add_cracks",
    "assign_phases", "bonds_crossing", "build_specimen", "find_bonds", "gaps", "grow_grains",
    "hull_volume", "last_stats", "load_npz", "load_specimen", "make_shape", "min_gap", "pack",
    "read_geo", "resolve_config", "save_npz", "save_specimen", "shape_from_meta", "summary",
    "tag_rod_band", "write_geo", "write_vtu",
]
