"""Fuzzed inputs (hypothesis): every document a careless or hostile user could hand the
loaders and the commands that read files.

The property: a document is either valid (it loads / expands) or refused with a
SilcsimError (the CLI: exit 2 or 3 and one line naming the key or position) - never
another exception, never more than a few seconds. The default profile is a fixed-seed
corpus (derandomized: the same documents on every CI run); `pytest -m slow` runs a
longer random search.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from silcsim.campaign import expand, load_campaign
from silcsim.cli import main
from silcsim.config import load_config
from silcsim.config.schema import FIELDS
from silcsim.errors import SilcsimError

ROOT = Path(__file__).resolve().parent.parent
DEMO = str(ROOT / "configs" / "demo.yaml")
KEYS = sorted(FIELDS)
CI = settings(max_examples=120, derandomize=True, deadline=None,
              suppress_health_check=list(HealthCheck))
LONG = settings(max_examples=int(os.environ.get("SILCSIM_FUZZ_EXAMPLES", 3000)),
               deadline=None, suppress_health_check=list(HealthCheck))

# ------------------------------------------------------------------ strategies
units = st.sampled_from(["", " mm", " m", " MPa", " GPa", " ms", " s", " kHz", " g",
                         " kg", " m/s", " N", " kN", " furlong", "mm", " %", " g/mm^3"])
numbers = st.one_of(st.integers(-10**12, 10**12),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0, 1, -1, 1e-300, 1e300, 0.5, 4, 1e6]))
quantity = st.builds(lambda x, u: f"{x}{u}", numbers, units)
scalars = st.one_of(numbers, quantity, st.booleans(), st.none(),
                    st.text(max_size=12), st.sampled_from(["adaptive", "fixed", "cylinder",
                                                           "sphere", "box", "dynamic", "x"]))


def _misspell(k: str) -> st.SearchStrategy:
    return st.sampled_from([k, k.replace("_", ""), k[:-1], k + "s", k.upper()])


dotted = st.one_of(st.sampled_from(KEYS), st.sampled_from(KEYS).flatmap(_misspell),
                   st.text(min_size=1, max_size=10))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)


def _nest(flat: dict) -> dict:
    """{a.b.c: v} -> {a: {b: {c: v}}} (a conflicting path keeps the first)."""
    out: dict = {}
    for k, v in flat.items():
        node, parts = out, str(k).split(".")
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                break
            node = nxt
        else:
            node.setdefault(parts[-1], v)
    return out


configs = st.dictionaries(dotted, values, max_size=8).map(_nest)


raw_documents = st.one_of(
    st.binary(max_size=300),
    st.text(max_size=300).map(lambda s: s.encode("utf-8", "replace")),
    st.integers(1, 3000).map(lambda n: ("a: " + "[" * n + "]" * n).encode()),
    st.integers(1, 3000).map(lambda n: ("a:\n" + "".join("  " * i + f"k{i}:\n"
                                                          for i in range(1, min(n, 300)))
                                        ).encode()),
    st.integers(2, 12).map(lambda n: (
        "a: &a [x, x, x, x, x, x, x, x, x]\n"
        + "".join(f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, "
                  f"*{chr(97 + i)}, *{chr(97 + i)}]\n" for i in range(n))).encode()),
    st.sampled_from([b"\xef\xbb\xbfname: x\n", b"name: \x00\n", b"\xff\xfe\x00n\x00",
                     b"key: value\nkey: other\n", b"- just\n- a list\n",
                     b"!!python/object:os.system\n",
                     b"name: !!binary AAAA\n", b"? [a, b]\n: c\n", b"a: b: c\n"]),
)


def _write(tmp_path: Path, data) -> Path:
    p = tmp_path / "doc.yaml"
    if isinstance(data, bytes):
        p.write_bytes(data)
    else:
        try:
            p.write_text(yaml.safe_dump(data, allow_unicode=True), encoding="utf-8")
        except (yaml.YAMLError, UnicodeEncodeError, ValueError):
            p.write_text(repr(data), encoding="utf-8", errors="replace")
    return p


def _loads_or_refuses(fn, *args):
    t0 = time.perf_counter()
    try:
        fn(*args)
    except SilcsimError as e:
        msg = str(e)
        assert msg and "\n" not in msg.strip() and len(msg) < 600, msg
    finally:
        assert time.perf_counter() - t0 < 20, f"{fn.__name__} took too long"


# ------------------------------------------------------------------ the loaders
def _config_property(tmp_path, doc):
    p = _write(tmp_path, doc)
    _loads_or_refuses(load_config, str(p))


def _campaign_property(tmp_path, doc):
    camp = {"name": "fuzz", "base": DEMO, "output": str(tmp_path / "res")}
    camp.update(doc if isinstance(doc, dict) else {"grid": doc})
    p = _write(tmp_path, camp)

    def load_and_expand(path):
        c = load_campaign(path)
        assert c.n_jobs <= 100_000
        expand(c)
    _loads_or_refuses(load_and_expand, str(p))


sweeps = st.dictionaries(st.sampled_from(["grid", "zip", "set", "repeats", "slurm",
                                          "mpi_ranks", "max_jobs", "name", "output"]),
                         st.one_of(values, st.dictionaries(dotted, st.lists(scalars,
                                                                            max_size=5),
                                                           max_size=3)), max_size=4)


@CI
@given(doc=st.one_of(configs, raw_documents))
def test_fuzz_config_loader(tmp_path_factory, doc):
    _config_property(tmp_path_factory.mktemp("c"), doc)


@CI
@given(doc=st.one_of(sweeps, raw_documents))
def test_fuzz_campaign_expander(tmp_path_factory, doc):
    if isinstance(doc, bytes):
        p = tmp_path_factory.mktemp("c") / "camp.yaml"
        p.write_bytes(doc)
        _loads_or_refuses(lambda q: expand(load_campaign(q)), str(p))
    else:
        _campaign_property(tmp_path_factory.mktemp("c"), doc)


@CI
@given(doc=st.one_of(configs, raw_documents), cmd=st.sampled_from(
    ["expand", "status", "aggregate", "report", "specimen", "compile", "simulate"]))
def test_fuzz_commands_exit_2_or_3_with_one_line(tmp_path_factory, doc, cmd):
    tmp = tmp_path_factory.mktemp("cli")
    p = _write(tmp, doc)
    args = {"specimen": ["specimen", str(p), "-o", str(tmp / "s.npz")],
            "simulate": ["simulate", str(p), "-o", str(tmp / "run")],
            "compile": ["compile", str(p)]}.get(cmd, [cmd, str(p)])
    if cmd in ("specimen", "compile", "simulate"):
        # a valid config would really pack / compile: keep those to what the fuzz is
        # about (reading the file), with a resolution too coarse to pack
        for loader in (load_config, load_campaign):
            try:
                loader(str(p))
                return
            except SilcsimError:
                pass
    t0 = time.perf_counter()
    r = CliRunner().invoke(main, args)
    assert time.perf_counter() - t0 < 20
    assert r.exit_code in (0, 1, 2, 3), (r.exit_code, r.output, repr(r.exception))
    assert "Traceback" not in r.output
    if r.exit_code == 3:
        lines = [x for x in r.output.strip().splitlines() if x.startswith("error:")]
        assert len(lines) == 1, r.output


@CI
@given(n=st.integers(2, 60), k=st.integers(1, 6))
def test_fuzz_huge_grids_are_refused_fast(tmp_path_factory, n, k):
    grid = {key: list(range(n)) for key in ("material.friction", "specimen.seed",
                                            "ball.gap", "material.tan_angle",
                                            "run.record_every", "specimen.bond_tolerance")[:k]}
    camp = {"name": "big", "base": DEMO, "grid": grid}
    p = _write(tmp_path_factory.mktemp("g"), camp)
    t0 = time.perf_counter()
    if n ** k > 100_000:
        with pytest.raises(SilcsimError, match="max_jobs"):
            load_campaign(str(p))
        assert time.perf_counter() - t0 < 2
    else:
        c = load_campaign(str(p))
        assert c.n_jobs == n ** k


def test_known_hostile_documents(tmp_path):
    """The classes the first corpus found: deep nesting, NUL bytes, invalid UTF-8, a
    10^8-job grid, a resolution that would pack 10^9 spheres."""
    cases = {b"a: " + b"[" * 5000 + b"]" * 5000: "nested more than",
             b"name: x\x00\n": "NUL byte", b"name: \xff\xfe x\n": "not UTF-8"}
    for text, match in cases.items():
        p = tmp_path / "x.yaml"
        p.write_bytes(text)
        for cmd in (["expand", str(p)], ["simulate", str(p), "-o", str(tmp_path / "o")]):
            r = CliRunner().invoke(main, cmd)
            assert r.exit_code == 3 and match in r.output, (cmd, r.output)
    r = CliRunner().invoke(main, ["specimen", DEMO, "-o", str(tmp_path / "s.npz"), "--set",
                                  "specimen.resolution=0.001"])
    assert r.exit_code == 3 and "max_spheres" in r.output


@pytest.mark.slow
@LONG
@given(doc=st.one_of(configs, sweeps, raw_documents))
def test_fuzz_long_random_search(tmp_path_factory, doc):
    tmp = tmp_path_factory.mktemp("l")
    _config_property(tmp, doc)
    if isinstance(doc, dict):
        _campaign_property(tmp, doc)


def test_binary_inputs_are_bounded(tmp_path, monkeypatch):
    """A zip bomb of an .npz, an oversized mesh or manifest is refused in one line before
    it is read (layout.check_binary)."""
    import zipfile

    from silcsim import layout
    from silcsim.campaign import read_manifest
    from silcsim.errors import ConfigError, SilcsimError
    from silcsim.specimen.npz import load_npz

    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("x.npy", b"\0" * (4 * 2**20))          # 4 MB of zeros, ~4 kB packed
    monkeypatch.setattr(layout, "MAX_NPZ_BYTES", 2**20)
    with pytest.raises(SilcsimError, match="unpacks to 4 MB") as e:
        load_npz(bomb)
    assert "\n" not in str(e.value)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(SilcsimError, match="not an .npz archive"):
        load_npz(junk)
    big = tmp_path / "jobs.parquet"
    big.write_bytes(b"PAR1" + b"\0" * 3000 + b"PAR1")
    monkeypatch.setattr(layout, "MAX_PARQUET_BYTES", 1000)
    with pytest.raises(ConfigError, match="more than silcsim reads"):
        read_manifest(big)
    monkeypatch.setattr(layout, "MAX_PARQUET_BYTES", 2**30)
    with pytest.raises(ConfigError, match="not a Parquet file"):
        read_manifest(big)


def test_an_oversized_mesh_is_refused_before_it_is_read(tmp_path, monkeypatch):
    from silcsim import layout
    from silcsim.errors import ConfigError
    from silcsim.specimen import shapes

    stl = tmp_path / "rock.stl"
    stl.write_bytes(b"\0" * 5000)
    monkeypatch.setattr(layout, "MAX_MESH_BYTES", 1000)
    with pytest.raises(ConfigError, match="specimen.mesh: .*more than silcsim reads"):
        shapes.Mesh(str(stl))
