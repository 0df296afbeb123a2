"""build_specimen: a resolved `specimen:` config block -> a bonded Specimen."""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .bonds import find_bonds, tag_rod_band
from .cracks import add_cracks
from .gengeo_packer import pack_gengeo
from .geo import read_geo
from .model import BOND_INTERFACE, BOND_STRONG, BOND_WEAK, Specimen
from .packing import last_stats, pack
from .phases import assign_phases
from .shapes import make_shape


def resolve_config(spec_cfg: dict | None, base_dir=None) -> dict:
    """A `specimen:` block resolved by the configuration schema (silcsim.config: the one
    source of defaults, units and ranges), lengths in mm. A relative mesh / from_geo path
    is tried as given, then against base_dir."""
    from ..config import resolve

    if spec_cfg is None:
        spec_cfg = {}
    if not isinstance(spec_cfg, dict):
        raise ConfigError("specimen: expected a mapping of specimen settings")
    raw = dict(spec_cfg)
    for key in ("mesh", "from_geo"):
        if raw.get(key) is not None:
            raw[key] = str(_resolve_path(key, raw[key], base_dir))
    return resolve({"specimen": raw})["specimen"]


def specimen_radii(cfg: dict, largest_dimension: float) -> tuple[float, float]:
    """(r_min, r_max) from r_max/r_min if given, else resolution * L and radius_ratio
    (each already range-checked by the schema)."""
    ratio = float(cfg["radius_ratio"])
    r_max, r_min = cfg.get("r_max"), cfg.get("r_min")
    if r_max is None and r_min is None:
        r_max = float(cfg["resolution"]) * largest_dimension
    elif r_max is None:
        r_max = r_min * ratio
    if r_min is None:
        r_min = r_max / ratio
    if not (0 < r_min <= r_max):
        raise ConfigError(f"specimen.r_min: need 0 < r_min <= r_max ({r_max:g} mm), got {r_min:g}")
    return float(r_min), float(r_max)


# spheres of a packing (radius ratio 4) per Rmax^3 of specimen volume: 1.63-1.76 over
# Rmax/L 0.128-0.032 for the 10 mm cylinder (612 ... 42,153 spheres); the finer value
SPHERES_PER_RMAX3 = 1.75


def estimated_spheres(volume_mm3: float, r_max: float) -> float:
    """How many spheres the packer puts into a shape, before packing it."""
    return SPHERES_PER_RMAX3 * float(volume_mm3) / float(r_max) ** 3


def spatial_order(positions: np.ndarray, cell: float) -> np.ndarray:
    """A permutation listing the particles cell by cell (x fastest, then y, then z), so
    that neighbours in space are mostly neighbours in memory."""
    c = np.floor((positions - positions.min(axis=0)) / cell).astype(np.int64)
    dims = c.max(axis=0) + 1
    key = (c[:, 2] * dims[1] + c[:, 1]) * dims[0] + c[:, 0]
    return np.argsort(key, kind="stable")


def hull_volume(positions: np.ndarray, radii: np.ndarray) -> float:
    """Volume of the convex hull of the spheres (each sampled at 26 surface points)."""
    from scipy.spatial import ConvexHull

    d = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                  if (i, j, k) != (0, 0, 0)], dtype=float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = (positions[:, None, :] + radii[:, None, None] * d[None]).reshape(-1, 3)
    return float(ConvexHull(pts).volume)


def _resolve_path(key: str, p, base_dir) -> Path:
    path = Path(os.path.expanduser(str(p)))
    if not path.is_absolute() and base_dir is not None and not path.exists():
        alt = Path(base_dir) / path
        if alt.exists():
            path = alt
    if not path.is_file():
        raise ConfigError(f"specimen.{key}: file not found: {p}")
    return path


def _sub_rng(block: dict, seed: int, stream: int) -> np.random.Generator:
    """The generator of the cracks (stream 1) or phases (stream 2): the block's own seed
    if given, else one derived from the specimen seed (independent of the packing)."""
    own = block.get("seed")
    if own is not None:
        return np.random.default_rng([int(own), stream, 1])
    return np.random.default_rng([seed, stream])


def build_specimen(spec_cfg: dict | None, base_dir: str | os.PathLike | None = None) -> Specimen:
    """Build the bonded specimen described by a resolved `specimen:` block (mm).

    Packs the shape (box | cylinder | sphere | mesh) with spheres in [Rmin, Rmax] —
    Rmax = resolution * L with L the specimen's largest dimension (cylinder
    max(length, diameter), sphere diameter, box longest edge, mesh longest bounding-box
    edge), Rmin = Rmax / radius_ratio, unless r_max / r_min are given — rests it on the
    rod (lowest sphere surface at y = 0, shape centred on x = z = 0), bonds pairs with a
    gap below bond_tolerance, tags the rod band (tag 2), then adds mineral phases
    (phases.grade > 0) and cracks (cracks.count > 0).  Particles are stored cell by
    cell (spatially coherent order), ids 0..N-1.  With from_geo the ESyS geometry
    file is used exactly as written (positions, tags, bonds).  Relative paths are tried
    as given, then against base_dir.
    """
    cfg = resolve_config(spec_cfg, base_dir)     # validated by the schema
    seed, tol, rod_d = cfg["seed"], cfg["bond_tolerance"], cfg["rod_tag_distance"]
    ph, cr = cfg["phases"], cfg["cracks"]
    grade, grains, weak_factor = ph["grade"], ph["grains"], ph["weak_factor"]
    n_cracks = cr["count"]

    t_start = time.perf_counter()
    if cfg.get("from_geo"):
        path = _resolve_path("from_geo", cfg["from_geo"], base_dir)
        t0 = time.perf_counter()
        spec = read_geo(path)
        spec.bond_material = geo_bond_materials(spec.bond_tags, cfg["geo_bond_tags"], path)
        vol = hull_volume(spec.positions, spec.radii) if spec.n_particles >= 4 else 0.0
        spec.meta.update(
            shape="geo", from_geo=str(path), r_min=spec.r_min, r_max=spec.r_max,
            seed=seed, volume_mm3=vol, volume_source="convex_hull",
            pack_seconds=0.0, read_seconds=time.perf_counter() - t0,
            n_rod_tagged=int((spec.tags == 2).sum()))
    else:
        shape = make_shape(cfg, base_dir)
        r_min, r_max = specimen_radii(cfg, shape.largest_dimension)
        if shape.volume / (4.0 / 3.0 * np.pi * r_max**3) < 10:
            key = "r_max" if cfg.get("r_max") is not None else "resolution"
            raise ConfigError(
                f"specimen.{key}: Rmax = {r_max:g} mm is too coarse for this {shape.name} "
                f"(fewer than 10 spheres fit); use a smaller {key}")
        n_est = estimated_spheres(shape.volume, r_max)
        if n_est > cfg["max_spheres"]:
            key = "r_max" if cfg.get("r_max") is not None else "resolution"
            raise ConfigError(
                f"specimen.{key}: Rmax = {r_max:g} mm packs ~{n_est:,.0f} spheres into this "
                f"{shape.name} (limit specimen.max_spheres = {cfg['max_spheres']:,}, about "
                f"{cfg['max_spheres'] * 2 / 1e6:,.0f} GB); use a coarser {key} or raise "
                f"specimen.max_spheres")
        fails = cfg["insert_fails"]
        if cfg["packer"] == "gengeo":
            t0 = time.perf_counter()
            pos, rad = pack_gengeo(shape, r_min, r_max, seed, fails)
            st = {"seconds": time.perf_counter() - t0, "n_seeds": 0, "tries": 0}
        else:
            pos, rad = pack(shape, r_min, r_max, seed, max_fails=fails)
            st = last_stats()
        if len(rad) < 10:
            key = "r_max" if cfg.get("r_max") is not None else "resolution"
            raise ConfigError(f"specimen.{key}: only {len(rad)} spheres fit in this "
                              f"{shape.name} at Rmax = {r_max:g} mm; use a smaller {key}")
        # rest on the rod: lowest sphere surface exactly at y = 0
        dy = -float(np.min(pos[:, 1] - rad))
        pos[:, 1] += dy
        order = spatial_order(pos, 2.0 * r_max)
        pos, rad = pos[order], rad[order]
        shape = shape.translated(dy)
        t0 = time.perf_counter()
        bonds = find_bonds(pos, rad, tol)
        t_bond = time.perf_counter() - t0
        spec = Specimen(pos, rad, bonds=bonds, meta={
            "shape": shape.name, "geometry": shape.to_meta(), "r_min": r_min, "r_max": r_max,
            "resolution": r_max / shape.largest_dimension,
            "largest_dimension_mm": shape.largest_dimension,
            "radius_ratio": r_max / r_min, "seed": seed, "volume_mm3": shape.volume,
            "volume_source": "shape", "y_shift_mm": dy, "pack_seconds": st["seconds"],
            "bond_seconds": t_bond, "n_seeds": st["n_seeds"], "pack_tries": st["tries"],
            "insert_fails": fails, "bond_tolerance": tol, "packer": cfg["packer"]})
        spec = tag_rod_band(spec, rod_d * r_max)
    spec.meta["coordination_number_intact"] = 2.0 * spec.n_bonds / max(spec.n_particles, 1)
    if grade > 0:
        spec = assign_phases(spec, grade, grains, _sub_rng(ph, seed, 2), weak_factor)
    else:
        spec.meta.update(grade=0.0, grade_achieved=0.0)
    if n_cracks > 0:
        spec = add_cracks(spec, n_cracks, cr["side_min"], cr["side_max"],
                          _sub_rng(cr, seed, 1))
    else:
        spec.meta.setdefault("n_cracks", 0)
        spec.meta.setdefault("damage_pct", 0.0)
        spec.meta.setdefault("fsa_mm2", 0.0)
    m = spec.meta
    vol = m.get("volume_mm3") or 0.0
    m["solid_fraction"] = spec.volume() / vol if vol else float("nan")
    m["coordination_number"] = 2.0 * spec.n_bonds / max(spec.n_particles, 1)
    m["build_seconds"] = time.perf_counter() - t_start
    return spec


def geo_bond_materials(bond_tags, tags, path) -> np.ndarray:
    """The bond material of each bond of a .geo file from its tag: tags = the tags of the
    strong, weak and interface bonds (specimen.geo_bond_tags). A tag not among them, or a
    tag given for two families, is a ConfigError naming the key."""
    tags = [int(t) for t in tags]
    if len(set(tags)) != len(tags):
        raise ConfigError(f"specimen.geo_bond_tags: {tags} gives one tag to two bond "
                          f"materials; give three different tags (strong, weak, interface)")
    found = np.unique(bond_tags)
    other = [int(t) for t in found if int(t) not in tags]
    if other:
        raise ConfigError(
            f"specimen.from_geo: {path} has bonds tagged {', '.join(map(str, other))}, "
            f"which specimen.geo_bond_tags {tags} (strong, weak, interface) gives no "
            f"material; list each of the file's bond tags there")
    out = np.full(len(bond_tags), BOND_STRONG, dtype=np.int32)
    for tag, mat in zip(tags, (BOND_STRONG, BOND_WEAK, BOND_INTERFACE)):
        out[bond_tags == tag] = mat
    return out


def summary(spec: Specimen) -> dict:
    """The figures `silcsim specimen --json` prints."""
    m = spec.meta
    out = {
        "n_particles": spec.n_particles,
        "n_bonds": spec.n_bonds,
        "solid_fraction": m.get("solid_fraction"),
        "coordination_number": m.get("coordination_number",
                                     2.0 * spec.n_bonds / max(spec.n_particles, 1)),
        "r_min_mm": m.get("r_min", spec.r_min if spec.n_particles else None),
        "r_max_mm": m.get("r_max", spec.r_max if spec.n_particles else None),
        "pack_seconds": m.get("pack_seconds"),
    }
    for k in ("damage_pct", "fsa_mm2", "n_cracks", "grade_achieved", "shape", "seed",
              "n_rod_tagged", "build_seconds"):
        if k in m:
            out[k] = m[k]
    return out
