"""The documentation names real code and carries no line numbers.

- every backticked dotted name starting with `silcsim.` in docs/model.md and
  docs/architecture.md resolves (the longest importable module prefix, then attributes);
- docs/model.md exists and names at least 25 distinct functions;
- no markdown file in docs/ (nor README.md) cites a source line (`file.py:123`);
- every link to a section of docs/model.md points at a heading that exists.
"""
from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
MODEL = DOCS / "model.md"
CHECKED = (MODEL, DOCS / "architecture.md")

# a backtick span that is exactly a dotted name under silcsim (optionally called: "()")
NAME = re.compile(r"`(silcsim(?:\.[A-Za-z_][A-Za-z0-9_]*)+)(?:\(\))?`")
# a source-line reference: stepper.py:312, silcsim/engine/bonds.py:37-40, `advance`:527,
# "at line 12", "lines 3-5"
LINE_REFS = (
    re.compile(r"\b[\w./-]+\.py:\d+"),
    re.compile(r"`:\d+"),
    re.compile(r"\b(?:at )?lines? \d+(?:\s*[-–]\s*\d+)?\b"),
)
# a link to a section of model.md: (model.md#anchor) or (docs/model.md#anchor) or (#anchor)
MODEL_LINK = re.compile(r"\]\((?:(?:\.{0,2}/)?(?:docs/)?model\.md)#([^)\s]+)\)")
SELF_LINK = re.compile(r"\]\(#([^)\s]+)\)")


def resolve(name: str):
    """The object a dotted name refers to: import its longest importable module prefix,
    then walk the rest as attributes. Raises LookupError when it does not resolve."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        module = ".".join(parts[:k])
        try:
            obj = importlib.import_module(module)
        except ModuleNotFoundError as e:
            # only "this prefix is not a module" moves on to a shorter prefix; a module
            # that exists but fails to import is an error of its own
            if e.name is not None and module.startswith(e.name) and (
                    e.name == module or module.startswith(e.name + ".")):
                continue
            raise
        for attr in parts[k:]:
            try:
                obj = getattr(obj, attr)
            except AttributeError:
                raise LookupError(f"{name}: {'.'.join(parts[:k])} has no {attr!r} "
                                  f"on the way") from None
        return obj
    raise LookupError(f"{name}: no importable module prefix")


def resolves(name: str) -> bool:
    try:
        resolve(name)
    except LookupError:
        return False
    return True


def names_in(path: Path) -> list[str]:
    return sorted(set(NAME.findall(path.read_text(encoding="utf-8"))))


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    out, seen = set(), {}
    in_code = False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            in_code = not in_code
        if in_code:
            continue
        m = re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            a = slug(m.group(1))
            n = seen.get(a, 0)
            seen[a] = n + 1
            out.add(a if n == 0 else f"{a}-{n}")
    return out


def markdown_files() -> list[Path]:
    return sorted(DOCS.glob("*.md")) + [ROOT / "README.md"]


# ---------------------------------------------------------------------------- resolver
def test_resolver_accepts_real_names_and_rejects_made_up_ones():
    assert resolves("silcsim.engine.bonds.bond_forces")
    assert resolves("silcsim.engine.simulation.Simulation.critical_time_step")
    assert resolves("silcsim.analysis.signals.stiffness")
    assert resolves("silcsim.engine")
    assert not resolves("silcsim.engine.bonds.no_such_function")
    assert not resolves("silcsim.no_such_module.function")
    assert not resolves("silcsim.engine.simulation.Simulation.no_such_method")


def test_name_pattern_takes_whole_backtick_spans_only():
    text = ("`silcsim.engine.bonds.bond_forces` and `silcsim.analysis.lowpass()`, not "
            "`silcsim run campaign.yaml` nor `x = silcsim.engine`")
    assert NAME.findall(text) == ["silcsim.engine.bonds.bond_forces",
                                  "silcsim.analysis.lowpass"]


def test_line_reference_patterns_catch_line_numbers():
    for bad in ("engine/stepper.py:312", "see bonds.py:37-40", "`advance`:527",
                "at line 12 of the file"):
        assert any(p.search(bad) for p in LINE_REFS), bad
    for fine in ("tests/test_engine_bonds.py", "python -m silcsim.config", "Eq. 4.4",
                 "0.106 ... 125 mm", "one line naming the key"):
        assert not any(p.search(fine) for p in LINE_REFS), fine


# ------------------------------------------------------------------------------ the docs
def test_model_md_exists_and_names_at_least_25_functions():
    assert MODEL.is_file(), "docs/model.md is missing"
    callables = {n for n in names_in(MODEL) if resolves(n) and callable(resolve(n))}
    assert len(callables) >= 25, f"docs/model.md names {len(callables)} functions"


@pytest.mark.parametrize("doc", CHECKED, ids=lambda p: p.name)
def test_every_silcsim_name_in_the_docs_resolves(doc):
    names = names_in(doc)
    assert names, f"{doc.name} names no silcsim function"
    bad = []
    for n in names:
        try:
            resolve(n)
        except LookupError as e:
            bad.append(str(e))
    assert not bad, f"{doc.name}: names that do not resolve:\n  " + "\n  ".join(bad)


def test_no_markdown_file_cites_source_line_numbers():
    hits = []
    for path in markdown_files():
        for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for p in LINE_REFS:
                for m in p.finditer(line):
                    hits.append(f"{path.relative_to(ROOT)}:{k}: {m.group(0)!r}")
    assert not hits, "line-number references (cite the function instead):\n  " + \
        "\n  ".join(hits)


def test_links_to_model_sections_point_at_headings():
    have = anchors(MODEL)
    bad = []
    for path in markdown_files():
        text = path.read_text(encoding="utf-8")
        wanted = MODEL_LINK.findall(text)
        if path == MODEL:
            wanted += SELF_LINK.findall(text)
        bad += [f"{path.relative_to(ROOT)}: #{a}" for a in wanted if a not in have]
    assert not bad, "links to missing sections of docs/model.md:\n  " + "\n  ".join(bad)
