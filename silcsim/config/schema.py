"""The configuration schema: one table from which the defaults, the validation and
docs/config.md are all derived.

Each row is a Field: its dotted key, its kind (a physical dimension from
silcsim.config.units.DIMENSIONS, or int / bool / str / enum / path), the default as
a user would write it (unit strings allowed), the allowed range or choices, and a one
line description.  `python -m silcsim.config --write docs/config.md` regenerates the
documentation.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from .units import DIMENSIONS, parse_quantity

__all__ = ["Field", "SCHEMA", "SECTIONS", "FIELDS", "DEFAULTS", "PATH_KEYS", "schema_markdown"]

_RANGE = re.compile(r"^\s*([\[(])\s*([-+.\deE]+)\s*,\s*([-+.\deE]+)\s*([\])])\s*$")
_BOUND = re.compile(r"^\s*(>=|>|<=|<)\s*([-+.\deE]+)\s*$")


@dataclass(frozen=True)
class Field:
    """One configuration key.

    kind: a dimension name (length, stress, ...), or "int", "bool", "str", "enum",
    "path".  default: as written in a config file (may carry a unit).  range: "> 0",
    ">= 1", "(0, 1)", "[0, 1]", "(0, 1]" ... (checked after unit conversion, so
    in internal units).  nullable: null is a valid value (meaning given in doc).
    items: for list-valued keys, the required length (0 = any length); repeat: a
    single value is repeated to that length (e.g. a cube's size)."""

    key: str
    kind: str
    default: Any
    doc: str
    range: str = ""
    choices: tuple = ()
    nullable: bool = False
    is_list: bool = False
    items: int = 0
    repeat: bool = False
    bounds: tuple = field(default=(None, False, None, False), compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "bounds", _parse_range(self.range))

    @property
    def is_quantity(self) -> bool:
        return self.kind in DIMENSIONS

    @property
    def section(self) -> str:
        return self.key.rpartition(".")[0]

    @property
    def name(self) -> str:
        return self.key.rpartition(".")[2]


def _parse_range(spec: str):
    """'(0, 1]' -> (lo, lo_open, hi, hi_open); '> 0' -> (0, True, None, False)."""
    if not spec:
        return (None, False, None, False)
    m = _RANGE.match(spec)
    if m:
        lb, lo, hi, rb = m.groups()
        return (float(lo), lb == "(", float(hi), rb == ")")
    m = _BOUND.match(spec)
    if m:
        op, v = m.groups()
        v = float(v)
        return {">": (v, True, None, False), ">=": (v, False, None, False),
                "<": (None, False, v, True), "<=": (None, False, v, False)}[op]
    raise ValueError(f"bad range spec {spec!r}")


F = Field

SECTIONS: dict[str, str] = {
    "": "Top-level keys.",
    "specimen": "The rock specimen: its shape and size, or an ESyS-Particle geometry file, "
                "and how it is packed with bonded spheres.",
    "specimen.cracks": "Pre-existing planar square micro-cracks (thesis section 7.1); every "
                       "bond crossing a crack is removed before the test.",
    "specimen.phases": "Two mineral phases (thesis section 7.2): grains grown from random seed "
                       "particles; whole grains join the weak (valuable) phase until its "
                       "volume share reaches the grade.",
    "material": "Bond (beam) parameters of the specimen, also used for the frictional "
                "contacts between unbonded spheres.",
    "material.macro": "Macroscopic targets instead of beam parameters (thesis Eqs 6.1-6.2): "
                      "a measured Young's modulus and UCS are turned into "
                      "material.youngs_modulus (Yb = Y (1 + K2 nu_b) / K1) and "
                      "material.cohesion (Cb = UCS (K6 + tanAngle) / K5) when the "
                      "configuration is loaded, with material.poisson_ratio as nu_b, "
                      "material.tan_angle as tanAngle and the K values of "
                      "material.calibration. Both the targets and the beam values are kept "
                      "in the resolved configuration (and so in the results). A target and "
                      "its beam value may not both be given unless they agree; to drop a "
                      "base file's beam value write `material.youngs_modulus: null` "
                      "(or `material.cohesion: null`).",
    "rod": "The instrumented rod: the plane y = 0 the specimen rests on; its force is the "
           "measured signal.",
    "ball": "The impactor (steel ball), centred above the specimen on x = z = 0.",
    "run": "Time stepping and when to stop.",
    "analysis": "Post-processing of the rod-force signal.",
    "output": "What is written besides the summary table.",
    "platens": "Virtual UCS / direct-tension tests only (experiment: ucs or tension): "
               "the two loading platens.",
    "anvil": "Drop-weight and target-impact tests only (experiment: drop_weight or "
             "target_impact): the rigid plate y = 0 the specimen lies on, or is thrown "
             "against; it meets every sphere (and the weight) with a frictional contact.",
    "target": "Target-impact test only (experiment: target_impact): how the specimen is "
              "thrown at the anvil plate.",
}

SCHEMA: tuple[Field, ...] = (
    # ---- top level
    F("experiment", "enum", "silc", "which virtual test to run: the impact test (silc), a "
      "calibration test (uniaxial compression / direct tension between platens), a "
      "drop-weight test (the ball as a free weight onto the specimen on an anvil) or a "
      "target-impact test (the specimen thrown at the anvil plate); docs/breakage.md",
      choices=("silc", "ucs", "tension", "drop_weight", "target_impact")),
    F("name", "str", None, "free label copied into the results (null: none)", nullable=True),
    # ---- specimen
    F("specimen.shape", "enum", "cylinder", "specimen geometry (mesh: a closed STL/OBJ "
      "surface); ignored when from_geo is given",
      choices=("box", "cylinder", "sphere", "mesh")),
    F("specimen.diameter", "length", "10 mm", "diameter of a cylinder or sphere", range="> 0"),
    F("specimen.length", "length", "10 mm", "length of a cylinder along its axis", range="> 0"),
    F("specimen.axis", "enum", "z", "cylinder axis; SILC cylinders lie on their side (x or z)",
      choices=("x", "y", "z")),
    F("specimen.size", "length", None, "box edge lengths [x, y, z]; one value gives a cube; "
      "required for shape: box", range="> 0", nullable=True, is_list=True, items=3,
      repeat=True),
    F("specimen.mesh", "path", None, "closed triangulated surface (STL/OBJ), required for "
      "shape: mesh; relative to the config file", nullable=True),
    F("specimen.from_geo", "path", None, "use this ESyS-Particle .geo specimen exactly as the "
      "file places it (its spheres and bonds) instead of packing; relative to the config "
      "file. To reproduce an ESyS run also give specimen.r_min and r_max: the generator's "
      "nominal radii, from which ESyS derives dt, the neighbour skin and the rod band "
      "(without them silcsim uses the packing's extreme radii, and post-fracture figures "
      "move by several per cent)", nullable=True),
    F("specimen.geo_bond_tags", "int", [1, 2, 3], "the bond tags of a from_geo file that "
      "are the strong, weak and interface bonds (the three bond materials: material, and "
      "the weak phase's material.* x phases.weak_factor for the other two). ESyS writes tag "
      "1 for its bonds, silcsim tags 1/2/3 for a two-phase specimen's families; a file with "
      "a bond tag not listed here is refused", is_list=True, items=3),
    F("specimen.resolution", "dimensionless", 0.032, "model resolution Rmax / L (L: the "
      "specimen's length or diameter); smaller is finer", range="(0, 1)"),
    F("specimen.radius_ratio", "dimensionless", 4, "Rmax / Rmin of the packing", range=">= 1"),
    F("specimen.r_max", "length", None, "explicit largest sphere radius, overriding "
      "resolution (null: resolution x L)", range="> 0", nullable=True),
    F("specimen.r_min", "length", None, "explicit smallest sphere radius (null: "
      "r_max / radius_ratio)", range="> 0", nullable=True),
    F("specimen.seed", "int", 0, "random seed of the packing (and of cracks and phases "
      "unless they have their own)", range=">= 0"),
    F("specimen.bond_tolerance", "length", "1e-5 mm", "spheres closer than this gap are "
      "bonded", range=">= 0"),
    F("specimen.rod_tag_distance", "dimensionless", 2.5, "spheres whose surface lies within "
      "this many Rmax of the rod get the rod tag (ESyS tag 2)", range="> 0"),
    F("specimen.max_spheres", "int", 2_000_000, "refuse a specimen that would pack more "
      "spheres than this (~2 kB each in a run): a guard against a resolution typo",
      range=">= 10"),
    F("specimen.packer", "enum", "silcsim", "who packs the spheres: silcsim (its own "
      "insertion packer) or gengeo (GenGeo's InsertGenerator3D, the thesis's packer, for a "
      "box, cylinder or sphere; needs python3-gengeo: docs/reproduction.md, 'Packings')",
      choices=("silcsim", "gengeo")),
    F("specimen.insert_fails", "int", 10000, "packing: consecutive failed insertions after "
      "which the packer stops (more: denser, slower)", range=">= 1"),
    F("specimen.cracks.count", "int", 0, "number of cracks", range=">= 0"),
    F("specimen.cracks.side_min", "length", "1.0 mm", "smallest crack side", range="> 0"),
    F("specimen.cracks.side_max", "length", "1.8 mm", "largest crack side (sides are uniform "
      "between the two)", range="> 0"),
    F("specimen.cracks.seed", "int", None, "seed of the crack placement (null: derived from "
      "specimen.seed)", range=">= 0", nullable=True),
    F("specimen.phases.grade", "dimensionless", 0.0, "volume fraction of the weak phase "
      "(0 = homogeneous); '25 %' is accepted", range="[0, 1]"),
    F("specimen.phases.grains", "int", 300, "number of grains (seed particles)", range=">= 1"),
    F("specimen.phases.weak_factor", "dimensionless", 0.5, "the weak phase's Young's modulus "
      "and cohesion as a multiple of the strong phase's (bonds inside the weak phase and "
      "across the boundary)", range="> 0"),
    F("specimen.phases.seed", "int", None, "seed of the grain layout (null: derived from "
      "specimen.seed)", range=">= 0", nullable=True),
    # ---- material
    F("material.youngs_modulus", "stress", "3.35 GPa", "beam Young's modulus Yb", range="> 0"),
    F("material.poisson_ratio", "dimensionless", 0.25, "beam Poisson's ratio nu_b "
      "(G = Yb / (2 (1 + nu_b)); the calibration sweep goes up to 0.9)", range="(-1, 1)"),
    F("material.cohesion", "stress", "37.2 MPa", "beam cohesive strength Cb", range="> 0"),
    F("material.tan_angle", "dimensionless", 1.0, "tangent of the beam's internal friction "
      "angle (Mohr-Coulomb)", range="> 0"),
    F("material.friction", "dimensionless", 0.6, "(static) friction coefficient of "
      "unbonded contacts", range=">= 0"),
    F("material.friction_dynamic", "dimensionless", None, "sliding friction coefficient "
      "(null: same as friction)", range=">= 0", nullable=True),
    F("material.density", "density", "1.6e-3 g/mm^3", "particle density", range="> 0"),
    F("material.calibration", "path", None, "calibration file (YAML, from `silcsim "
      "calibrate fit`) whose K values turn material.macro into beam parameters (null: the "
      "thesis's Table 3.3 values); relative to the config file", nullable=True),
    F("material.macro.youngs_modulus", "stress", None, "measured macroscopic Young's modulus "
      "Y; sets material.youngs_modulus by Eq. 6.1 (null: not used)", range="> 0",
      nullable=True),
    F("material.macro.ucs", "stress", None, "measured unconfined compressive strength; sets "
      "material.cohesion by Eq. 6.2 (null: not used)", range="> 0", nullable=True),
    F("gravity", "acceleration", "9.81 m/s^2", "magnitude of gravity; it acts along -y",
      range=">= 0"),
    # ---- rod
    F("rod.stiffness_factor", "dimensionless", 0.1, "rod spring k = factor x Yb x pi x r "
      "per sphere", range="> 0"),
    F("rod.bond_distance", "dimensionless", 2.5, "spheres whose centre lies within this "
      "many Rmax of the rod are glued to it", range=">= 0"),
    F("rod.contact", "bool", True, "the other spheres meet the rod through a repulsive "
      "contact of the same stiffness (ESyS had none: false)"),
    F("rod.esys_rebond", "bool", False, "ESyS behaviour: re-pick the glued set among tagged "
      "spheres at every neighbour-list rebuild (docs/model.md §5); for comparisons with ESyS"),
    # ---- ball
    F("ball.mode", "enum", "kinematic", "kinematic: moved at constant speed (as in the "
      "thesis); dynamic: a free rigid ball of the given mass under gravity and contact forces",
      choices=("kinematic", "dynamic")),
    F("ball.radius", "length", "25.4 mm", "ball radius (a flat weight: the radius of its "
      "face)", range="> 0"),
    F("ball.shape", "enum", "sphere", "drop-weight test: the weight is a sphere (the ball) "
      "or flat, a flat-faced cylinder as in the JK drop-weight tester (its face a disc of "
      "ball.radius; its mass ball.mass); the SILC test's ball is a sphere",
      choices=("sphere", "flat")),
    F("ball.mass", "mass", "535.25 g", "ball mass (dynamic mode)", range="> 0"),
    F("ball.drop_height", "length", "100 mm", "drop height h; impact speed sqrt(2 g h)",
      range=">= 0"),
    F("ball.speed", "velocity", None, "explicit impact speed, overriding drop_height "
      "(null: sqrt(2 g h))", range="> 0", nullable=True),
    F("ball.specific_energy", "specific_energy", None, "drop-weight test: the weight's "
      "energy at impact per unit specimen mass (the JK test's Ecs, e.g. 1 kWh/t); sets the "
      "impact speed from the specimen's mass, overriding drop_height and speed (null: "
      "from them)", range="> 0", nullable=True),
    F("ball.gap", "length", "0.2 mm", "initial gap between the ball and the top of the "
      "specimen", range=">= 0"),
    F("ball.stiffness_factor", "dimensionless", 4.0, "ball contact k = factor x Yb x pi x r "
      "per sphere", range="> 0"),
    F("ball.impacts", "int", 1, "repeated impacts (dynamic ball): strike the same specimen "
      "this many times, carrying its broken bonds and positions from one impact to the "
      "next; the run stops at the first impact that breaks it (analysis."
      "broken_mass_fraction)", range=">= 1"),
    F("ball.settle_time", "time", "0.1 ms", "repeated impacts: after the ball has left, the "
      "specimen comes to rest for this long (kinetic damping: all sphere velocities are "
      "zeroed every 50 steps) before the next impact", range=">= 0"),
    F("ball.ramp_steps", "int", 1000, "kinematic mode: steps over which the speed ramps up "
      "linearly from 0", range=">= 0"),
    # ---- run
    F("run.dt_factor", "dimensionless", 0.2, "time step dt = factor x sqrt((4/3) pi rho "
      "Rmin^3 / (pi Yb Rmax))", range="(0, 1]"),
    F("run.dt", "time", None, "explicit time step, overriding dt_factor (null: from "
      "dt_factor)", range="> 0", nullable=True),
    F("run.stop", "enum", "adaptive", "fixed: run for duration after first contact; "
      "adaptive: stop once the fracture is over (the load has collapsed and bonds no "
      "longer break at the rate of the fracture), duration being the cap",
      choices=("adaptive", "fixed")),
    F("run.duration", "time", None, "simulated time after first contact (fixed: "
      "required), or its cap (adaptive; null: the SILC test runs until the ball has "
      "travelled through the specimen's height at impact speed, the UCS/tension tests "
      "until the platens have closed by 10 % of the specimen length)", range="> 0",
      nullable=True),
    F("run.duration_factor", "dimensionless", 5.0, "drop-weight / target-impact: the run's "
      "cap when run.duration is null, in units of the time the weight (or the specimen) "
      "needs to travel the specimen's height at impact speed", range="> 0"),
    F("run.stop_force_fraction", "dimensionless", 0.2, "adaptive stop: the filtered rod "
      "force has fallen, and stays, below this fraction of its peak (UCS/tension: the "
      "stress) ...",
      range="(0, 1)"),
    F("run.stop_rate_fraction", "dimensionless", 0.05, "... and the bonds broken in the "
      "last stop_rate_window are at most this fraction of the most broken in any such "
      "window of the test (the fracture's own rate: independent of the sphere count)",
      range="(0, 1)"),
    F("run.stop_rate_window", "time", "0.04 ms", "width of the window over which the "
      "breaking rate is counted; both conditions must hold over one whole window",
      range="> 0"),
    F("run.stop_quiet_time", "time", "0.02 ms", "a dynamic ball has left the specimen "
      "when it has not touched it for this long (rebound; repeated impacts)",
      range=">= 0"),
    F("run.stop_quiet_energy", "dimensionless", 0.01, "drop-weight adaptive stop: the "
      "weight has come to rest when its kinetic energy is below this fraction of the input "
      "(or it has rebounded clear of the specimen), and bonds no longer break "
      "(stop_rate_fraction over stop_rate_window)", range="(0, 1)"),
    F("run.record_every", "int", 1, "steps between recorded time-series samples",
      range=">= 1"),
    F("run.threads", "int", 0, "worker threads (0: all cores)", range=">= 0"),
    F("run.checkpoint_minutes", "dimensionless", 10.0, "wall-clock minutes between restart "
      "checkpoints (0: none); a run also checkpoints and stops on SIGTERM/SIGUSR1 (exit 75: "
      "run again to resume)", range=">= 0"),
    F("run.checkpoint_every", "int", 0, "steps between restart checkpoints (0: none)",
      range=">= 0"),
    F("run.skin_factor", "dimensionless", 0.2, "Verlet skin of the neighbour search = "
      "factor x Rmin", range="> 0"),
    F("run.contact_after_break", "enum", "immediate", "when a broken bond's pair starts to "
      "interact by friction: immediate, or rebuild = at the next neighbour-list rebuild (as "
      "ESyS-Particle, for comparisons with it)", choices=("immediate", "rebuild")),
    F("run.max_steps", "int", None, "hard cap on integration steps after the free-flight "
      "skip (null: none)", range=">= 1", nullable=True),
    F("run.decomposition_axis", "enum", "x", "MPI runs only (mpiexec / srun with more than "
      "one rank): the axes along which space is cut into one box per rank; one letter "
      "gives slabs, two or three a grid; the results do not depend on it (docs/mpi.md)",
      choices=("x", "y", "z", "xy", "xz", "yz", "xyz")),
    # ---- analysis
    F("analysis.filter_cutoff", "frequency", "100 kHz", "cut-off of the zero-phase "
      "Butterworth low-pass applied to the rod force", range="> 0"),
    F("analysis.filter_order", "int", 4, "order of that filter", range=">= 1"),
    F("analysis.stiffness_range", "dimensionless", [0.1, 0.5], "stiffness fit window "
      "[from, to] on the rising branch, as fractions of the peak force", range="[0, 1]",
      is_list=True, items=2),
    F("analysis.major_fragment_fraction", "dimensionless", 0.1, "a fragment is major when "
      "its mass is at least this fraction of the specimen's", range="(0, 1]"),
    F("analysis.broken_mass_fraction", "dimensionless", 0.9, "repeated impacts: the "
      "specimen counts as broken when its largest fragment holds less than this fraction "
      "of its mass", range="(0, 1)"),
    # ---- output
    F("output.vtk_times", "time", [], "times after first contact at which to write VTK "
      "snapshots (empty: none)", range=">= 0", is_list=True),
    F("output.snapshot_times", "time", [], "times after first contact at which to store a "
      "snapshot for the report's 3D pictures (snapshots/*.npz: positions, von Mises stress "
      "of Eq. 4.6 per sphere, broken bonds; empty: none)", range=">= 0", is_list=True),
    F("output.timeseries", "bool", True, "write timeseries.parquet"),
    # ---- platens (calibration)
    F("anvil.stiffness_factor", "dimensionless", 0.5, "normal contact k = factor x Yb x pi "
      "x r per sphere (0.5: the spheres' own contact law against a sphere of the same "
      "radius); the weight meets the plate with factor x Yb x pi x ball.radius",
      range="> 0"),
    F("anvil.friction", "dimensionless", None, "static friction coefficient of the plate's "
      "contacts (null: material.friction)", range=">= 0", nullable=True),
    F("anvil.friction_dynamic", "dimensionless", None, "sliding friction coefficient "
      "(null: anvil.friction)", range=">= 0", nullable=True),
    F("target.speed", "velocity", "20 m/s", "speed of the specimen towards the plate",
      range="> 0"),
    F("target.spin", "frequency", "0 1/ms", "angular velocity of the specimen about z, in "
      "rad per unit time (a rotor's spin: 1000 1/s = 1000 rad/s)", range=">= 0"),
    F("target.gap", "length", "0.05 mm", "gap between the specimen and the plate at the "
      "start (the flight before is not simulated)", range=">= 0"),
    F("platens.speed", "velocity", "0.25 m/s", "relative speed of the two platens", range="> 0"),
    F("platens.ramp_steps", "int", 10000, "steps over which the platens accelerate to that "
      "speed", range=">= 0"),
    F("platens.bond_distance", "length", "1.5 mm", "spheres within this distance of an end "
      "are glued to its platen", range=">= 0"),
)

FIELDS: dict[str, Field] = {f.key: f for f in SCHEMA}
PATH_KEYS: tuple[str, ...] = tuple(f.key for f in SCHEMA if f.kind == "path")


def _check_schema():
    for f in SCHEMA:
        assert f.section in SECTIONS, f.key
        assert f.kind in DIMENSIONS or f.kind in ("int", "bool", "str", "enum", "path"), f.key
        assert not f.choices or f.kind == "enum", f.key
        assert f.default is not None or f.nullable, f.key


_check_schema()


def _internal_default(f: Field):
    d = f.default
    if d is None:
        return None
    if f.is_quantity:
        if f.is_list:
            return [parse_quantity(x, f.kind, f.key) for x in d]
        return parse_quantity(d, f.kind, f.key)
    if f.kind == "int":
        return [int(x) for x in d] if f.is_list else int(d)
    return d


def _build_defaults() -> dict:
    out: dict = {}
    for f in SCHEMA:
        node = out
        for part in f.key.split(".")[:-1]:
            node = node.setdefault(part, {})
        node[f.name] = _internal_default(f)
    return out


DEFAULTS: dict = _build_defaults()


# ---------------------------------------------------------------- documentation

def _md_default(f: Field) -> str:
    d = f.default
    if d is None:
        return "null"
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, list):
        return "[" + ", ".join(str(x) for x in d) + "]"
    text = str(d)
    if f.is_quantity and isinstance(d, str):
        internal = _internal_default(f)
        unit = DIMENSIONS[f.kind][1].split(" ")[0]
        if text.split(" ", 1)[-1].strip() != unit:
            text += f" (= {internal:g} {unit})"
    return text


def _md_type(f: Field) -> str:
    if f.is_quantity:
        t = "number" if f.kind == "dimensionless" else f"{f.kind} [{DIMENSIONS[f.kind][1]}]"
    elif f.kind == "enum":
        t = " \\| ".join(f"`{c}`" for c in f.choices)
    else:
        t = {"int": "integer", "bool": "true/false", "str": "text", "path": "file path"}[f.kind]
    if f.is_list:
        t = (f"list of {f.items} x " if f.items else "list of ") + t
    if f.nullable:
        t += " or null"
    return t


def schema_markdown() -> str:
    """docs/config.md, generated from SCHEMA (a test checks the file is up to date)."""
    lines = [
        "# silcsim configuration reference",
        "",
        "<!-- generated by `python -m silcsim.config --write docs/config.md`"
        " from silcsim/config/schema.py; do not edit by hand -->",
        "",
        "A configuration is one YAML file describing one virtual test. Every key is optional:",
        "missing keys take the defaults below (the values of the reference thesis's case study).",
        "Presets live in `configs/`:",
        "",
        "| preset | what |",
        "|---|---|",
        "| `silc-cylinder-10mm.yaml` | thesis case study: 10 mm cylinder on its side, "
        "Rmax/L 0.032, Yb 3.35 GPa, Cb 37.2 MPa, 25.4 mm ball from 100 mm |",
        "| `appendix-cube.yaml` | the thesis's Appendix II cube illustration (10 mm cube, "
        "Rmin 0.04 / Rmax 0.16 mm, 90 GPa, 200 MPa, 10 mm ball from 250 mm) |",
        "| `barbosa-vertical-cylinder.yaml`, `barbosa-horizontal-cylinder.yaml`, "
        "`barbosa-sphere.yaml` | the 3D-printed sandstone specimens of thesis Tables 6.1-6.3 "
        "(one size each; the files list the others) |",
        "| `esys-reference.yaml` | the parameters of the ESyS-Particle reference run "
        "(Rmax/L 0.064, ESyS rod behaviour, fixed 0.35 ms) |",
        "| `demo.yaml` | a coarse 10 mm cylinder that runs in seconds |",
        "",
        "## General rules",
        "",
        "- **Units.** Plain numbers are in silcsim's internal units: length mm, time ms, force N,",
        "  mass g, stress MPa (N/mm^2), density g/mm^3, velocity m/s (= mm/ms), acceleration",
        "  mm/ms^2, frequency kHz (= 1/ms), energy mJ (= N mm). A string with a unit is",
        "  converted: `3.35 GPa`, `3.35GPa`, `100 mm`, `0.25 m/s`, `1600 kg/m^3`, `9.81 m/s^2`,",
        "  `100 kHz`. Units combine with `*`, a space, `/` and powers `^n`; SI prefixes n u m c",
        "  d k M G apply. A unit of the wrong kind (`youngs_modulus: 10 mm`) is an error.",
        "  Dimensionless numbers accept a percentage (`grade: 25 %`).",
        "- **null** means \"not set\" where the table allows it; the description says what is",
        "  used instead.",
        "- **base.** `base: other.yaml` at the top level loads that file first (relative to this",
        "  one) and lays this file's keys over it, section by section; bases may chain.",
        "- **Paths** (`specimen.mesh`, `specimen.from_geo`, `material.calibration`, `base`) are",
        "  relative to the file that names them; on the command line, relative to the working",
        "  directory.",
        "- **Overrides.** `--set key.path=value` sets any key; the value is read as YAML",
        "  (`--set specimen.resolution=0.064`, `--set 'ball.drop_height=50 mm'`,",
        "  `--set specimen.cracks.count=90`, `--set 'analysis.stiffness_range=[0.2, 0.6]'`).",
        "- **Errors.** Unknown keys (with a suggestion), wrong types, wrong units, values out of",
        "  range and missing required combinations stop before anything runs, with one line",
        "  naming the key.",
        "",
        "Rules that involve more than one key:",
        "",
        "- `specimen.shape: box` needs `specimen.size`; `shape: mesh` needs `specimen.mesh`",
        "  (neither is needed with `specimen.from_geo`).",
        "- `specimen.r_min` may not exceed `specimen.r_max`;",
        "  `specimen.cracks.side_min` may not exceed `side_max`;",
        "  `analysis.stiffness_range` must be increasing.",
        "- A kinematic ball needs a non-zero impact speed: `ball.drop_height > 0` with",
        "  `gravity > 0`, or `ball.speed`.",
        "",
    ]
    for section, text in SECTIONS.items():
        fields = [f for f in SCHEMA if f.section == section]
        title = section or "top level"
        lines += [f"## {title}", "", text, "",
                  "| key | type [internal unit] | default | allowed | description |",
                  "|---|---|---|---|---|"]
        if not section:
            lines.append("| `base` | file path | (none) | existing file | another config "
                         "file to start from; this file's keys are laid over it |")
        for f in fields:
            allowed = f.range.replace(" ", "") if f.range else ""
            if f.kind == "path":
                allowed = "existing file"
            lines.append(f"| `{f.key}` | {_md_type(f)} | {_md_default(f)} | {allowed} | "
                         f"{f.doc.replace('|', '/')} |")
        lines.append("")
    lines += ["## Units accepted", "",
              "| dimension | internal unit | e.g. | other units |", "|---|---|---|---|"]
    for name, (_dims, internal, example, units) in DIMENSIONS.items():
        lines.append(f"| {name} | {internal} | `{example}` | {', '.join(units)} |")
    lines.append("")
    return "\n".join(lines)
