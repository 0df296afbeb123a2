"""The parallel first compile (experiments.precompile): the shipped kernel list resolves
to the package's kernels, and compiling from it in a pool leaves nothing for a run of
the demo to compile."""
from __future__ import annotations

import os
import pickle
import subprocess
import sys
import textwrap

import pytest

from silcsim.experiments import precompile


def test_manifest_is_for_the_installed_numba_or_ignored(tmp_path):
    doc = pickle.loads(precompile.MANIFEST.read_bytes())
    import numba

    if doc["numba"] != numba.__version__:
        assert precompile.load_manifest() is None       # another Numba: not used
        pytest.skip(f"kernels.pkl was written by Numba {doc['numba']}; remake it with "
                    "python -m silcsim.experiments.precompile --record")
    kernels = precompile.load_manifest()
    assert kernels and len(kernels) > 50
    for k in kernels:
        d = precompile._dispatcher(k["module"], k["qualname"])
        assert hasattr(d, "compile"), k["qualname"]
        assert k["sigs"] and all(len(s) == len(k["sigs"][0]) for s in k["sigs"])
        # callees are kernels too (listed, or inlined into their callers: not compiled alone)
        assert all(hasattr(precompile._dispatcher(*x), "py_func") for x in k["deps"])
    kinds = {x for k in kernels for x in k["kinds"]}
    assert {"silc-cylinder", "ucs-cylinder", "silc-box", "silc-sphere"} <= kinds
    # the engine's entry point and the packer are listed for the demo's kind
    demo = {k["qualname"] for k in kernels if "silc-cylinder" in k["kinds"]}
    assert {"advance", "pack_kernel", "bond_forces"} <= demo
    # a broken file is ignored, not an error
    bad = tmp_path / "kernels.pkl"
    bad.write_bytes(b"not a pickle")
    assert precompile.load_manifest(bad) is None


def test_ranks_start_the_longest_chain_first():
    ks = [{"module": "m", "qualname": q, "deps": d, "seconds": s} for q, d, s in (
        ("leaf", [], 5.0), ("mid", [("m", "leaf")], 1.0), ("top", [("m", "mid")], 2.0),
        ("alone", [], 4.0))]
    r = precompile._ranks(ks)
    assert r[("m", "top")] == 2.0 and r[("m", "mid")] == 3.0 and r[("m", "leaf")] == 8.0
    assert r[("m", "leaf")] > r[("m", "alone")]


def test_one_core_or_no_list_compiles_nothing():
    assert precompile.compile_all(workers=1) == 0
    assert precompile.compile_all(workers=2, kernels=[]) == 0


def test_pool_compile_leaves_nothing_for_the_demo(tmp_path):
    """From an empty cache: the pool compiles the demo kind's kernels, then the demo's
    warm-up run compiles no silcsim kernel of its own (it loads them all)."""
    if precompile.load_manifest() is None:
        pytest.skip("kernels.pkl is for another Numba")
    script = textwrap.dedent("""
        import sys
        from numba.core import event as ev
        from silcsim.config import load_config
        from silcsim.experiments import precompile, warmup
        n = precompile.compile_all(["silc-cylinder"], workers=2)
        with ev.install_recorder("numba:compile") as rec:
            warmup.warm_up(load_config("configs/demo.yaml"), parallel=False)
        own = sorted({e.data["dispatcher"].py_func.__qualname__ for _, e in rec.buffer
                      if e.is_start and getattr(e.data.get("dispatcher"), "py_func", None)
                      and e.data["dispatcher"].py_func.__module__.startswith("silcsim.")})
        print(n, own)
    """)
    env = dict(os.environ, SILCSIM_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("NUMBA_CACHE_DIR", None)
    root = precompile.MANIFEST.parents[2]
    out = subprocess.run([sys.executable, "-c", script], env=env, cwd=root,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    n, own = out.stdout.strip().splitlines()[-1].split(" ", 1)
    assert int(n) > 50
    assert own == "[]", f"compiled by the run, not in kernels.pkl (remake it): {own}"
