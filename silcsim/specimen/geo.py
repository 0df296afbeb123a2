"""ESyS-Particle geometry files ("LSMGeometry 1.2"): read and write."""
from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..errors import SilcsimError
from .model import Specimen

MAX_GEO_BYTES = 1_000_000_000


def read_geo(path: str | os.PathLike) -> Specimen:
    """Read an ESyS-Particle .geo file; bonds refer to particle ids, mapped to indices."""
    from ..layout import TextReadError, read_text_bounded

    path = Path(path)
    try:
        lines = read_text_bounded(path, MAX_GEO_BYTES).splitlines()
    except OSError as e:
        raise SilcsimError(f"specimen.from_geo: cannot read {path}: {e.strerror}") from None
    except TextReadError as e:
        why = {"size": f"is {e.size:,} bytes (a .geo of 2 million spheres is ~200 MB; "
                       f"limit {MAX_GEO_BYTES:,})",
               "nul": "holds NUL bytes: not a text LSMGeometry file",
               "utf8": f"byte {e.offset} is not text: not a LSMGeometry file"}[e.reason]
        raise SilcsimError(f"specimen.from_geo: {path} {why}") from None
    try:
        return _parse_geo(lines, path)
    except IndexError:
        raise SilcsimError(f"specimen.from_geo: {path} ends before the particles and bonds "
                           f"its header announces (a truncated LSMGeometry file?)") from None
    except (ValueError, OverflowError) as e:
        raise SilcsimError(f"specimen.from_geo: {path} is not a valid LSMGeometry file "
                           f"({e})") from None


def _parse_geo(lines: list[str], path: Path) -> Specimen:
    meta: dict = {"source": str(path)}
    i = 0
    if not lines or not lines[0].startswith("LSMGeometry"):
        raise ValueError("first line must be 'LSMGeometry <version>'")
    while i < len(lines) and not lines[i].startswith("BeginParticles"):
        tok = lines[i].split()
        if tok and tok[0] == "BoundingBox":
            meta["bounding_box"] = [float(t) for t in tok[1:7]]
        elif tok and tok[0] == "PeriodicBoundaries":
            meta["periodic"] = [int(t) for t in tok[1:4]]
        i += 1
    i += 1
    if lines[i].strip() != "Simple":
        raise ValueError(f"unsupported particle type {lines[i].strip()!r} (only 'Simple')")
    n = int(lines[i + 1])
    start = i + 2
    if n:
        pdata = np.loadtxt(io.StringIO("\n".join(lines[start:start + n])), ndmin=2)
    else:
        pdata = np.zeros((0, 6))
    if lines[start + n].strip() != "EndParticles":
        raise ValueError("particle count does not match the 'EndParticles' line")
    i = start + n + 1
    bonds = np.zeros((0, 2), dtype=np.int64)
    btags = np.zeros(0, dtype=np.int32)
    while i < len(lines) and not lines[i].startswith("BeginConnect"):
        i += 1
    if i < len(lines):
        m = int(lines[i + 1])
        if m:
            cdata = np.loadtxt(io.StringIO("\n".join(lines[i + 2:i + 2 + m])), dtype=np.int64,
                               ndmin=2)
            ids = pdata[:, 4].astype(np.int64)
            order = np.argsort(ids)
            pos1 = np.searchsorted(ids[order], cdata[:, 0])
            pos2 = np.searchsorted(ids[order], cdata[:, 1])
            if np.any(pos1 >= n) or np.any(pos2 >= n) or \
                    np.any(ids[order][np.minimum(pos1, n - 1)] != cdata[:, 0]) or \
                    np.any(ids[order][np.minimum(pos2, n - 1)] != cdata[:, 1]):
                raise ValueError("a bond refers to a particle id that is not in the file")
            bonds = np.stack([order[pos1], order[pos2]], axis=1)
            btags = cdata[:, 2].astype(np.int32)
        if lines[i + 2 + m].strip() != "EndConnect":
            raise ValueError("bond count does not match the 'EndConnect' line")
    return Specimen(positions=pdata[:, 0:3], radii=pdata[:, 3], tags=pdata[:, 5].astype(np.int32),
                    ids=pdata[:, 4].astype(np.int64), bonds=bonds, bond_tags=btags, meta=meta)


def write_geo(spec: Specimen, path: str | os.PathLike, margin: float | None = None) -> None:
    """Write an ESyS-Particle .geo file atomically (temporary name, then rename).

    The bounding box is the file's own (from meta) if present, else the particles' box
    widened by `margin` (default 10 Rmax): ESyS drops particles that leave it.
    """
    path = Path(path)
    bb = spec.meta.get("bounding_box")
    if bb is None:
        lo = (spec.positions - spec.radii[:, None]).min(axis=0) if spec.n_particles else np.zeros(3)
        hi = (spec.positions + spec.radii[:, None]).max(axis=0) if spec.n_particles else np.zeros(3)
        mg = 10 * spec.r_max if margin is None else margin
        bb = list(lo - mg) + list(hi + mg)
    buf = io.StringIO()
    buf.write("LSMGeometry 1.2\n")
    buf.write("BoundingBox " + " ".join(f"{v:.10g}" for v in bb) + "\n")
    buf.write("PeriodicBoundaries 0 0 0\nDimension 3D\nBeginParticles\nSimple\n")
    buf.write(f"{spec.n_particles}\n")
    if spec.n_particles:
        # repr-precision floats so a round trip is lossless
        for (x, y, z), r, pid, tag in zip(spec.positions.tolist(), spec.radii.tolist(),
                                           spec.ids.tolist(), spec.tags.tolist()):
            buf.write(f"{x!r} {y!r} {z!r} {r!r} {pid} {tag}\n")
    buf.write("EndParticles\nBeginConnect\n")
    buf.write(f"{spec.n_bonds}\n")
    ids = spec.ids
    for (a, b), t in zip(spec.bonds.tolist(), spec.bond_tags.tolist()):
        buf.write(f"{ids[a]} {ids[b]} {t}\n")
    buf.write("EndConnect\n")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, path)
