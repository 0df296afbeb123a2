"""Specimen shapes, placed resting on the rod plane: lowest point y = 0, centred on x = z = 0.

Each shape knows its volume, bounding box, largest dimension (the L of the resolution
Rmax/L), exact inside tests for spheres, and the arrays the Numba packing kernel needs
(see `_kernels` for the encoding).  Internal units: mm.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..layout import BinaryReadError, check_binary
from . import _kernels as K

_AXES = {"x": 0, "y": 1, "z": 2}


def _positive(key: str, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ConfigError(f"specimen.{key}: expected a length in mm, got {v!r}") from None
    if not np.isfinite(f) or f <= 0:
        raise ConfigError(f"specimen.{key}: must be a positive length, got {v!r} "
                          f"(give e.g. '{key}: 10 mm')")
    return f


class Shape:
    """Base class: analytic convex shapes bounded by planes, an inner sphere or a cylinder."""

    name = "shape"
    is_mesh = False

    def boundary_array(self) -> np.ndarray:
        raise NotImplementedError

    @property
    def volume(self) -> float:
        raise NotImplementedError

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    @property
    def largest_dimension(self) -> float:
        lo, hi = self.bounds()
        return float(np.max(hi - lo))

    def translated(self, dy: float) -> "Shape":
        raise NotImplementedError

    def to_meta(self) -> dict:
        raise NotImplementedError

    # ---- inside tests
    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of each point to the boundary (positive inside)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        bnd = self.boundary_array()
        out = np.full(len(pts), np.inf)
        for b in bnd:
            t = int(b[0])
            if t == K.T_PLANE:
                d = pts @ b[1:4] - b[7]
            elif t == K.T_SPHERE_IN:
                d = b[7] - np.linalg.norm(pts - b[1:4], axis=1)
            else:
                rel = pts - b[1:4]
                perp = rel - np.outer(rel @ b[4:7], b[4:7])
                d = b[7] - np.linalg.norm(perp, axis=1)
            out = np.minimum(out, d)
        return out

    def contains_spheres(self, positions, radii, tol: float = 1e-9) -> np.ndarray:
        """True for each sphere lying wholly inside the shape (up to tol mm)."""
        return self.clearance(positions) >= np.asarray(radii, dtype=float) - tol

    def contains_points(self, points) -> np.ndarray:
        return self.clearance(points) >= 0.0

    # ---- kernel data
    def kernel_data(self, r_max: float):
        """(bnd, is_mesh, tv, tn, td, tg_lo, tg_h, tg_dims, tg_start, tg_items, tg_flag)."""
        return (np.ascontiguousarray(self.boundary_array(), dtype=np.float64), False,
                np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros(0),
                np.zeros(3), 1.0, np.ones(3, dtype=np.int64),
                np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64),
                np.zeros(1, dtype=np.int8))


class Box(Shape):
    name = "box"

    def __init__(self, size, y0: float = 0.0):
        try:
            vals = [float(v) for v in size]
        except TypeError:
            raise ConfigError("specimen.size: a box needs size: [x, y, z] in mm") from None
        if len(vals) != 3:
            raise ConfigError("specimen.size: a box needs three edge lengths [x, y, z]")
        self.size = np.array([_positive("size", v) for v in vals])
        self.y0 = float(y0)

    @property
    def volume(self):
        return float(np.prod(self.size))

    def bounds(self):
        sx, sy, sz = self.size
        return (np.array([-sx / 2, self.y0, -sz / 2]), np.array([sx / 2, self.y0 + sy, sz / 2]))

    def boundary_array(self):
        lo, hi = self.bounds()
        rows = []
        for k in range(3):
            n = np.zeros(3)
            n[k] = 1.0
            rows.append([K.T_PLANE, *n, 0, 0, 0, lo[k]])        # x_k - lo >= 0
            rows.append([K.T_PLANE, *(-n), 0, 0, 0, -hi[k]])    # hi - x_k >= 0
        return np.array(rows, dtype=float)

    def translated(self, dy):
        return Box(self.size, self.y0 + dy)

    def to_meta(self):
        return {"shape": "box", "size": self.size.tolist(), "y0": self.y0}


class Cylinder(Shape):
    name = "cylinder"

    def __init__(self, diameter, length, axis: str = "z", y0: float = 0.0):
        self.diameter = _positive("diameter", diameter)
        self.length = _positive("length", length)
        if str(axis) not in _AXES:
            raise ConfigError(f"specimen.axis: must be x, y or z, got {axis!r}")
        self.axis = str(axis)
        self.y0 = float(y0)

    @property
    def radius(self):
        return self.diameter / 2

    @property
    def axis_vector(self):
        a = np.zeros(3)
        a[_AXES[self.axis]] = 1.0
        return a

    @property
    def centre(self):
        if self.axis == "y":
            return np.array([0.0, self.y0 + self.length / 2, 0.0])
        return np.array([0.0, self.y0 + self.radius, 0.0])

    @property
    def volume(self):
        return float(np.pi * self.radius**2 * self.length)

    def bounds(self):
        c = self.centre
        half = np.full(3, self.radius)
        half[_AXES[self.axis]] = self.length / 2
        return c - half, c + half

    def boundary_array(self):
        c, a = self.centre, self.axis_vector
        ac = float(a @ c)
        return np.array([
            [K.T_CYL_IN, *c, *a, self.radius],
            [K.T_PLANE, *a, 0, 0, 0, ac - self.length / 2],
            [K.T_PLANE, *(-a), 0, 0, 0, -ac - self.length / 2],
        ], dtype=float)

    @property
    def largest_dimension(self):
        return max(self.length, self.diameter)

    def translated(self, dy):
        return Cylinder(self.diameter, self.length, self.axis, self.y0 + dy)

    def to_meta(self):
        return {"shape": "cylinder", "diameter": self.diameter, "length": self.length,
                "axis": self.axis, "y0": self.y0}


class Sphere(Shape):
    name = "sphere"

    def __init__(self, diameter, y0: float = 0.0):
        self.diameter = _positive("diameter", diameter)
        self.y0 = float(y0)

    @property
    def radius(self):
        return self.diameter / 2

    @property
    def centre(self):
        return np.array([0.0, self.y0 + self.radius, 0.0])

    @property
    def volume(self):
        return float(4.0 / 3.0 * np.pi * self.radius**3)

    def bounds(self):
        return self.centre - self.radius, self.centre + self.radius

    def boundary_array(self):
        return np.array([[K.T_SPHERE_IN, *self.centre, 0, 0, 0, self.radius]], dtype=float)

    def translated(self, dy):
        return Sphere(self.diameter, self.y0 + dy)

    def to_meta(self):
        return {"shape": "sphere", "diameter": self.diameter, "y0": self.y0}


class Mesh(Shape):
    """A closed, consistently oriented triangle surface (STL, OBJ, PLY, ... via trimesh)."""

    name = "mesh"
    is_mesh = True

    def __init__(self, source, y0: float = 0.0, _placed_vertices=None, _faces=None):
        import trimesh

        self.path = None
        if _placed_vertices is not None:
            mesh = trimesh.Trimesh(vertices=_placed_vertices, faces=_faces, process=False)
        else:
            if isinstance(source, trimesh.Trimesh):
                mesh = source.copy()
            else:
                self.path = str(source)
                if not Path(source).is_file():
                    raise ConfigError(f"specimen.mesh: file not found: {source} "
                                      "(give the path of a closed STL/OBJ surface)")
                try:
                    check_binary(source, "mesh")
                    mesh = trimesh.load(source, force="mesh")
                except BinaryReadError as e:
                    raise ConfigError(f"specimen.mesh: {e}") from None
                except Exception as e:  # trimesh raises many types for bad files
                    raise ConfigError(f"specimen.mesh: cannot read {source}: {e}") from None
            if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) < 4:
                raise ConfigError(f"specimen.mesh: {source} holds no triangle surface")
            mesh.merge_vertices()
            mesh.remove_unreferenced_vertices()
            if not mesh.is_watertight:
                raise ConfigError(f"specimen.mesh: {source} is not a closed (watertight) "
                                  "surface; repair it (fill holes, merge vertices) first")
            if not mesh.is_winding_consistent:
                raise ConfigError(f"specimen.mesh: {source} has inconsistent facet "
                                  "orientation; fix the normals first")
            if mesh.volume < 0:
                mesh.invert()
            # rest on the rod: lowest point y = 0, bounding-box centre on x = z = 0
            lo, hi = mesh.bounds
            shift = np.array([-(lo[0] + hi[0]) / 2, -lo[1], -(lo[2] + hi[2]) / 2])
            mesh.apply_translation(shift)
        self._base_vertices = np.array(mesh.vertices, dtype=float)
        if y0:
            mesh.apply_translation([0.0, y0, 0.0])
        self.y0 = float(y0)
        self.mesh = mesh
        self.tv = np.array(mesh.triangles, dtype=np.float64, order="C")
        self.tn = np.array(-mesh.face_normals, dtype=np.float64, order="C")  # inward
        self.td = np.einsum("ij,ij->i", self.tn, self.tv[:, 0, :])
        self._grid_cache = {}

    @property
    def volume(self):
        return float(self.mesh.volume)

    def bounds(self):
        lo, hi = self.mesh.bounds
        return np.array(lo, dtype=float), np.array(hi, dtype=float)

    def translated(self, dy):
        m = Mesh(None, self.y0 + dy, _placed_vertices=self._base_vertices,
                 _faces=np.asarray(self.mesh.faces))
        m.path = self.path
        return m

    def to_meta(self):
        return {"shape": "mesh", "mesh": self.path, "n_facets": int(len(self.tv)),
                "y0": self.y0}

    def boundary_array(self):
        return np.zeros((0, 8))

    def _grid(self, h: float):
        key = round(h, 12)
        if key not in self._grid_cache:
            lo, hi = self.bounds()
            ext = hi - lo
            # keep the grid below ~2M cells
            h = max(h, float((np.prod(ext + 2 * h) / 2e6) ** (1 / 3)))
            glo = lo - h
            dims = (np.ceil((hi - glo) / h).astype(np.int64) + 1)
            start, items = K.build_triangle_grid(self.tv, self.tn, self.td, glo, h, dims)
            flag = K.classify_cells(self.tv, glo, h, dims, start, items)
            self._grid_cache[key] = (glo, h, dims, start, items, flag)
        return self._grid_cache[key]

    def kernel_data(self, r_max: float):
        glo, h, dims, start, items, flag = self._grid(2.0 * r_max)
        return (np.zeros((0, 8)), True, self.tv, self.tn, self.td, glo, float(h), dims,
                start, items, flag)

    def clearance(self, points):
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        lo, hi = self.bounds()
        glo, h, dims, start, items, flag = self._grid(max(float(np.max(hi - lo)) / 40, 1e-6))
        return _mesh_signed_distance(pts, self.tv, glo, h, dims, start, items, flag)


def _mesh_signed_distance(pts, tv, glo, h, dims, start, items, flag):
    big = float(np.max(dims) * h) * 2
    return K.mesh_signed_distance(np.ascontiguousarray(pts), tv, glo, h, dims, start, items,
                                  flag, big)


def make_shape(cfg: dict, base_dir: str | os.PathLike | None = None) -> Shape:
    """The shape of a resolved `specimen:` block (lengths in mm)."""
    shape = cfg.get("shape", "cylinder")
    if shape == "cylinder":
        return Cylinder(cfg.get("diameter", 10.0), cfg.get("length", 10.0), cfg.get("axis", "z"))
    if shape == "box":
        size = cfg.get("size")
        if size is None:
            raise ConfigError("specimen.size: a box needs size: [x, y, z] (mm)")
        return Box(size)
    if shape == "sphere":
        return Sphere(cfg.get("diameter", 10.0))
    if shape == "mesh":
        path = cfg.get("mesh")
        if not path:
            raise ConfigError("specimen.mesh: shape 'mesh' needs mesh: path/to/surface.stl")
        p = Path(path)
        if not p.is_absolute() and base_dir is not None and not p.exists():
            p = Path(base_dir) / p
        return Mesh(p)
    raise ConfigError(f"specimen.shape: unknown shape {shape!r}; use box, cylinder, sphere "
                      "or mesh")


def shape_from_meta(meta: dict) -> Shape | None:
    """Rebuild the (placed) shape recorded in a specimen's meta, if any."""
    g = meta.get("geometry")
    if not g:
        return None
    s = g.get("shape")
    if s == "box":
        return Box(g["size"], g.get("y0", 0.0))
    if s == "cylinder":
        return Cylinder(g["diameter"], g["length"], g.get("axis", "z"), g.get("y0", 0.0))
    if s == "sphere":
        return Sphere(g["diameter"], g.get("y0", 0.0))
    if s == "mesh" and g.get("mesh"):
        try:
            return Mesh(g["mesh"]).translated(g.get("y0", 0.0))
        except ConfigError:
            return None
    return None
