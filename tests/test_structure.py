"""The package structure: imports flow one way, down the layers (no cycles anywhere)."""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent / "silcsim"

#: each part of silcsim, and the parts it may import (module-level or inside functions):
#: the data flow config -> specimen -> experiment -> engine -> series -> analysis ->
#: rows -> aggregate -> figures, with the bottom layer (errors, layout, relations) below all
ALLOWED = {
    "errors": set(),
    "layout": {"errors"},
    "relations": {"errors", "layout"},
    "config": {"errors", "layout", "relations"},
    "engine": {"errors", "layout"},
    "analysis": {"errors"},
    "specimen": {"errors", "layout", "config", "engine"},
    "experiments": {"errors", "layout", "relations", "config", "specimen", "engine",
                    "analysis"},
    "campaign": {"errors", "layout", "config", "experiments"},
    "calibration": {"errors", "layout", "relations", "config", "experiments", "campaign",
                    "analysis"},
    "report": {"errors", "layout", "relations", "config", "analysis", "calibration",
               "campaign"},
    "cli": {"errors", "layout", "relations", "config", "specimen", "engine", "analysis",
            "experiments", "campaign", "calibration", "report"},
}


def _part(path: Path) -> str:
    rel = path.relative_to(ROOT)
    return rel.parts[0].removesuffix(".py") if len(rel.parts) > 1 or rel.name != "__init__.py" \
        else "__init__"


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    pkg = path.relative_to(ROOT.parent).with_suffix("").parts
    if path.name == "__init__.py":
        pkg = pkg[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - node.level + (path.name == "__init__.py")]
                mod = list(base) + (node.module.split(".") if node.module else [])
                names = [mod + [a.name] for a in node.names] if not node.module else [mod]
            else:
                names = [node.module.split(".")] if node.module else []
        elif isinstance(node, ast.Import):
            names = [a.name.split(".") for a in node.names]
        else:
            continue
        for n in names:
            if n and n[0] == "silcsim" and len(n) > 1:
                yield n[1], node.lineno


def graph():
    g: dict[str, set] = {}
    where: dict[tuple, str] = {}
    for p in ROOT.rglob("*.py"):
        a = _part(p)
        if a == "__init__":
            continue
        for b, line in _imports(p):
            if b != a and b in ALLOWED:        # (silcsim.__version__ is not a part)
                g.setdefault(a, set()).add(b)
                where.setdefault((a, b), f"{p.relative_to(ROOT.parent)}:{line}")
    return g, where


def test_every_part_is_listed():
    parts = {_part(p) for p in ROOT.rglob("*.py")} - {"__init__", "__main__"}
    assert parts <= set(ALLOWED), f"add to ALLOWED: {sorted(parts - set(ALLOWED))}"


def test_imports_go_down_the_layers_only():
    g, where = graph()
    bad = [f"{a} -> {b} ({where[(a, b)]})" for a, bs in g.items() for b in bs
           if b not in ALLOWED.get(a, set())]
    assert not bad, "imports against the data flow:\n" + "\n".join(sorted(bad))


def test_no_import_cycles():
    g, where = graph()
    seen, stack, cycles = set(), [], []

    def visit(n):
        if n in stack:
            cycles.append(stack[stack.index(n):] + [n])
            return
        if n in seen:
            return
        seen.add(n)
        stack.append(n)
        for m in sorted(g.get(n, ())):
            visit(m)
        stack.pop()

    for n in sorted(g):
        visit(n)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_simulation_fields_are_declared():
    """A decomposed run takes over the serial Simulation through Simulation.FIELDS
    (engine.mpi.ParallelSimulation): an attribute not listed there would be lost."""
    import numpy as np

    from silcsim.engine import Ball, Rod, Simulation

    x = np.array([[0.0, 0.5, 0.0], [1.0, 0.5, 0.0]])
    sim = Simulation(x, np.array([0.5, 0.5]), density=2.7e-3, bonds=np.array([[0, 1]]),
                     dt=1e-5, rod=Rod(stiffness=1e3, bond_distance=0.1),
                     ball=Ball(radius=1.0, centre=(0.0, 3.0, 0.0), stiffness=1e3))
    assert set(vars(sim)) == set(Simulation.FIELDS) | set(Simulation.WORK_ARRAYS)
    twin = Simulation.__new__(Simulation)
    twin.adopt(sim)
    for name in Simulation.FIELDS:
        assert getattr(twin, name) is getattr(sim, name)
