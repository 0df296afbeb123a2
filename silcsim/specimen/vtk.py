"""VTK XML UnstructuredGrid (.vtu) output for ParaView: particles as vertex cells, bonds
as line cells (docs/model.md §8)."""
from __future__ import annotations

import base64
import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .model import Specimen

_VTK_TYPES = {
    np.dtype("float64"): "Float64", np.dtype("float32"): "Float32",
    np.dtype("int64"): "Int64", np.dtype("int32"): "Int32", np.dtype("int16"): "Int16",
    np.dtype("int8"): "Int8", np.dtype("uint8"): "UInt8", np.dtype("uint16"): "UInt16",
    np.dtype("uint32"): "UInt32", np.dtype("uint64"): "UInt64",
}
VTK_VERTEX = 1
VTK_LINE = 3
ENCODINGS = ("binary", "ascii", "appended")


def _as_vtk_array(name: str, a, n: int) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype == bool:
        a = a.astype(np.uint8)
    if a.dtype.kind not in "iuf":
        raise ValueError(f"VTK data array {name!r}: numeric data needed, got {a.dtype}")
    if a.dtype not in _VTK_TYPES:
        a = a.astype(np.float64 if a.dtype.kind == "f" else np.int64)
    if len(a) != n:
        raise ValueError(f"VTK data array {name!r}: {len(a)} values for {n} items")
    if a.ndim > 2:
        raise ValueError(f"VTK data array {name!r}: at most 2-D (items x components)")
    return np.ascontiguousarray(a.astype(a.dtype.newbyteorder("<"), copy=False))


class _Writer:
    def __init__(self, encoding: str):
        if encoding not in ENCODINGS:
            raise ValueError(f"VTK encoding must be one of {ENCODINGS}, got {encoding!r}")
        self.enc = encoding
        self.parts: list[str] = []
        self.appended: list[bytes] = []
        self.offset = 0

    def array(self, name: str, a: np.ndarray, indent: str) -> None:
        ncomp = 1 if a.ndim == 1 else a.shape[1]
        head = (f'{indent}<DataArray type="{_VTK_TYPES[a.dtype]}" Name={quoteattr(name)}'
                + (f' NumberOfComponents="{ncomp}"' if ncomp != 1 else ""))
        if self.enc == "ascii":
            if a.dtype.kind == "f":
                body = " ".join(repr(float(v)) for v in a.ravel().tolist())
            else:
                body = " ".join(str(v) for v in a.ravel().tolist())
            self.parts.append(f'{head} format="ascii">\n{indent}  {body}\n{indent}</DataArray>\n')
        elif self.enc == "binary":
            raw = a.tobytes()
            blob = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")
            self.parts.append(f'{head} format="binary">\n{indent}  {blob}\n{indent}</DataArray>\n')
        else:
            raw = a.tobytes()
            self.parts.append(f'{head} format="appended" offset="{self.offset}"/>\n')
            self.appended.append(np.uint64(len(raw)).tobytes() + raw)
            self.offset += 8 + len(raw)


def write_vtu(spec: Specimen, path: str | os.PathLike, point_data: dict | None = None,
              bond_alive=None, encoding: str = "binary", positions=None) -> None:
    """Write `spec` as a VTK UnstructuredGrid file (ParaView opens it directly).

    Points are the particle centres (or `positions`, e.g. a later state of a run); cells
    are N vertices (the particles) followed by M lines (the bonds).  Point data: radius,
    id, tag, phase, grain plus any `point_data` arrays (N values or N x k components).
    Cell data: kind (0 particle, 1 bond), bond_tag, bond_material (-1 on particles),
    bond_alive (1 = intact; from `bond_alive`, default all intact).  Use a Glyph filter
    (sphere, scale by radius, factor 2) to see the spheres.

    encoding: "binary" (inline base64, valid XML, default), "ascii", or "appended"
    (raw binary appended data: smallest and fastest, not parseable as plain XML).
    The file is written to a temporary name and then renamed.
    """
    path = Path(path)
    n, m = spec.n_particles, spec.n_bonds
    pts = spec.positions if positions is None else np.asarray(positions, dtype=np.float64)
    if pts.shape != (n, 3):
        raise ValueError(f"positions must be ({n}, 3)")
    w = _Writer(encoding)
    ind = "      "
    # points
    w.parts.append("    <Points>\n")
    w.array("Points", _as_vtk_array("Points", pts, n), ind)
    w.parts.append("    </Points>\n    <Cells>\n")
    conn = np.concatenate([np.arange(n, dtype=np.int64), spec.bonds.ravel()])
    offs = np.concatenate([np.arange(1, n + 1, dtype=np.int64),
                           n + 2 * np.arange(1, m + 1, dtype=np.int64)])
    types = np.concatenate([np.full(n, VTK_VERTEX, np.uint8), np.full(m, VTK_LINE, np.uint8)])
    w.array("connectivity", conn, ind)
    w.array("offsets", offs, ind)
    w.array("types", types, ind)
    w.parts.append("    </Cells>\n")
    # point data
    pd = {"radius": spec.radii, "id": spec.ids, "tag": spec.tags, "phase": spec.phase,
          "grain": spec.grain}
    for k, v in (point_data or {}).items():
        pd[str(k)] = v
    w.parts.append('    <PointData Scalars="radius">\n')
    for k, v in pd.items():
        w.array(k, _as_vtk_array(k, v, n), ind)
    w.parts.append("    </PointData>\n")
    # cell data
    alive = np.ones(m, dtype=np.uint8) if bond_alive is None else \
        _as_vtk_array("bond_alive", bond_alive, m).astype(np.uint8)
    cd = {
        "kind": np.concatenate([np.zeros(n, np.uint8), np.ones(m, np.uint8)]),
        "bond_tag": np.concatenate([np.full(n, -1, np.int32), spec.bond_tags.astype(np.int32)]),
        "bond_material": np.concatenate([np.full(n, -1, np.int32),
                                         spec.bond_material.astype(np.int32)]),
        "bond_alive": np.concatenate([np.ones(n, np.uint8), alive]),
    }
    w.parts.append("    <CellData>\n")
    for k, v in cd.items():
        w.array(k, _as_vtk_array(k, v, n + m), ind)
    w.parts.append("    </CellData>\n")

    head = ('<?xml version="1.0"?>\n'
            '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" '
            'header_type="UInt64">\n  <UnstructuredGrid>\n'
            f'    <Piece NumberOfPoints="{n}" NumberOfCells="{n + m}">\n')
    tail = "    </Piece>\n  </UnstructuredGrid>\n"
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(head.encode())
        f.write("".join(w.parts).encode())
        f.write(tail.encode())
        if w.enc == "appended":
            f.write(b'  <AppendedData encoding="raw">\n   _')
            for blob in w.appended:
                f.write(blob)
            f.write(b"\n  </AppendedData>\n")
        f.write(b"</VTKFile>\n")
    os.replace(tmp, path)
