"""The Specimen: particle and bond arrays plus what was measured while building it."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# bond material ids (index into the experiment's material table)
BOND_STRONG = 0
BOND_WEAK = 1
BOND_INTERFACE = 2
# particle tag of the rod band (ESyS convention: tag 2 = tagged near the rod plane)
TAG_ROD = 2


@dataclass
class Specimen:
    """A bonded sphere packing, in internal units (mm).

    positions (N,3), radii (N,), tags (N,) ESyS particle tags, ids (N,) original ids,
    bonds (M,2) indices into the particle arrays, bond_tags (M,) ESyS bond tags,
    bond_material (M,) material ids (BOND_STRONG/WEAK/INTERFACE), phase (N,) 0 strong /
    1 weak, grain (N,) grain id or -1.  meta holds scalars (shape, rmin, rmax, damage ...).
    """

    positions: np.ndarray
    radii: np.ndarray
    tags: np.ndarray | None = None
    ids: np.ndarray | None = None
    bonds: np.ndarray | None = None
    bond_tags: np.ndarray | None = None
    bond_material: np.ndarray | None = None
    phase: np.ndarray | None = None
    grain: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64).reshape(-1, 3)
        self.radii = np.ascontiguousarray(self.radii, dtype=np.float64).ravel()
        n = len(self.radii)
        if len(self.positions) != n:
            raise ValueError("positions and radii differ in length")
        if self.tags is None:
            self.tags = np.ones(n, dtype=np.int32)
        self.tags = np.ascontiguousarray(self.tags, dtype=np.int32)
        if self.ids is None:
            self.ids = np.arange(n, dtype=np.int64)
        self.ids = np.ascontiguousarray(self.ids, dtype=np.int64)
        if self.bonds is None:
            self.bonds = np.zeros((0, 2), dtype=np.int64)
        self.bonds = np.ascontiguousarray(self.bonds, dtype=np.int64).reshape(-1, 2)
        m = len(self.bonds)
        if self.bond_tags is None:
            self.bond_tags = np.ones(m, dtype=np.int32)
        self.bond_tags = np.ascontiguousarray(self.bond_tags, dtype=np.int32)
        if self.bond_material is None:
            self.bond_material = np.zeros(m, dtype=np.int32)
        self.bond_material = np.ascontiguousarray(self.bond_material, dtype=np.int32)
        if self.phase is None:
            self.phase = np.zeros(n, dtype=np.int8)
        self.phase = np.ascontiguousarray(self.phase, dtype=np.int8)
        if self.grain is None:
            self.grain = np.full(n, -1, dtype=np.int32)
        self.grain = np.ascontiguousarray(self.grain, dtype=np.int32)

    @property
    def n_particles(self) -> int:
        return len(self.radii)

    @property
    def n_bonds(self) -> int:
        return len(self.bonds)

    @property
    def r_min(self) -> float:
        return float(self.radii.min())

    @property
    def r_max(self) -> float:
        return float(self.radii.max())

    def volume(self) -> float:
        """Total sphere volume (mm^3)."""
        return float(4.0 / 3.0 * np.pi * np.sum(self.radii**3))

    def copy(self) -> "Specimen":
        return Specimen(
            self.positions.copy(), self.radii.copy(), self.tags.copy(), self.ids.copy(),
            self.bonds.copy(), self.bond_tags.copy(), self.bond_material.copy(),
            self.phase.copy(), self.grain.copy(), dict(self.meta),
        )
