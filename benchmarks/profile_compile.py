"""Where a cold start's compile time goes: run one job with an empty kernel cache and
print each Numba kernel's compile time (exclusive of the kernels it calls), largest first.

    python benchmarks/profile_compile.py configs/demo.yaml [--top 40]

The cache is a fresh temporary folder, so the numbers are a first run's on this machine.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--top", type=int, default=40)
    ap.add_argument("--keep-cache", action="store_true",
                    help="use the current NUMBA_CACHE_DIR instead of an empty one")
    a = ap.parse_args()
    if not a.keep_cache:
        os.environ["SILCSIM_CACHE_DIR"] = tempfile.mkdtemp(prefix="silcsim-cold-")
        os.environ.pop("NUMBA_CACHE_DIR", None)
    t0 = time.perf_counter()
    from numba.core import event as ev

    import silcsim  # noqa: F401  (sets NUMBA_CACHE_DIR)
    from silcsim.config import load_config
    from silcsim.experiments import run_job

    t_import = time.perf_counter() - t0
    cfg = load_config(a.config)
    with ev.install_recorder("numba:compile") as rec:
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            run_job(cfg, os.path.join(tmp, "run"), progress=False)
        t_run = time.perf_counter() - t1
    from silcsim.experiments.precompile import compile_spans

    excl, count = {}, {}
    for d, _caller, own in compile_spans(rec.buffer):
        f = getattr(d, "py_func", None)
        n = f"{f.__module__.split('.')[-1]}.{f.__qualname__}" if f else "?"
        excl[n] = excl.get(n, 0.0) + own
        count[n] = count.get(n, 0) + 1
    total = sum(excl.values())
    print(f"import {t_import:.1f} s, run {t_run:.1f} s, compiling {total:.1f} s "
          f"in {sum(count.values())} compiles of {len(excl)} kernels", file=sys.stderr)
    for n, s in sorted(excl.items(), key=lambda kv: -kv[1])[:a.top]:
        print(f"{s:7.2f} s  x{count[n]}  {n}")
    # a kernel compiled more than once: the arguments its signatures differ in (a literal
    # or an unsigned index where a plain int64 would do costs a whole compile)
    seen = set()
    for _, e in rec.buffer:
        d = e.data.get("dispatcher")
        if d is None or id(d) in seen or len(getattr(d, "signatures", ())) < 2:
            continue
        seen.add(id(d))
        sigs = d.signatures
        diff = [f"arg {k}: {' | '.join(str(s[k]) for s in sigs)}"
                for k in range(len(sigs[0])) if len({str(s[k]) for s in sigs}) > 1]
        print(f"  {d.py_func.__qualname__} x{len(sigs)}: {'; '.join(diff)}", file=sys.stderr)


if __name__ == "__main__":
    main()
