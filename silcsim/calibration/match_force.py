"""Calibrating the beam cohesion to a measured fracture force (thesis section 8.3).

The thesis tuned Cb by hand until the simulated fracture force of a reference specimen
(a 7.3 mm cylinder) matched the measured 0.519 kN, giving Cb = 40 MPa. match_force does
this with a root finder whose function evaluations are whole repeat sets: at each trial
cohesion the same `repeats` specimens (seeds base+0 .. base+N-1, so that iterations
differ only in the cohesion) are run and their mean fracture_force_N is compared with the
target.

The fracture force grows roughly in proportion to the cohesion, so the first two trials
are Cb0 (the config's cohesion, or cohesion0) and Cb0 x target / F(Cb0); then secant
steps, kept within a factor of 4 of the last trial, and once the target is bracketed,
Illinois-modified regula falsi steps inside the bracket. It stops when the mean is within
tol x target of the target, or after max_iter repeat sets. The result is the cohesion
where the local straight line through the nearest two trials meets the target, with the
uncertainty SE(mean) / slope of the trial nearest the target.

Runs are cached by configuration hash under workdir/runs/<hash>/ (a run whose
summary.parquet exists is read back, not repeated), so an interrupted calibration
resumes where it stopped.
"""
from __future__ import annotations

import copy
import functools
import json
import math
import os
from pathlib import Path

import numpy as np

from ..errors import SilcsimError
from ..layout import SUMMARY

__all__ = ["match_force", "format_iterations"]

_GROWTH = 4.0       # largest factor between successive unbracketed trials


def _set(cfg: dict, key: str, value) -> None:
    node = cfg
    parts = key.split(".")
    for p in parts[:-1]:
        if not isinstance(node.get(p), dict):
            node[p] = {}
        node = node[p]
    node[parts[-1]] = value


def _trial_config(base: dict, cohesion: float, seed: int) -> dict:
    from ..config import resolve

    c = copy.deepcopy(base)
    _set(c, "material.cohesion", float(cohesion))
    mac = (c.get("material") or {}).get("macro")
    if isinstance(mac, dict) and mac.get("ucs") is not None:
        mac["ucs"] = None          # the cohesion is now set by the force, not by a UCS
    _set(c, "specimen.seed", int(seed))
    return resolve(c)


def _one_run(run, cfg: dict, out_dir: str) -> float:
    """One specimen: its fracture force (cached: a finished run folder is read back)."""
    out = Path(out_dir)
    summary = out / SUMMARY
    if summary.exists():
        import pandas as pd

        row = pd.read_parquet(summary).iloc[0].to_dict()
    else:
        out.mkdir(parents=True, exist_ok=True)
        row = run(cfg, out)
    f = row.get("fracture_force_N") if isinstance(row, dict) else None
    if f is None or not math.isfinite(float(f)):
        raise SilcsimError(f"match-force: the run in {out} gave no fracture_force_N "
                           f"(is it a silc experiment?)")
    return float(f)


def _pool(workers: int, threads: int | None):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from ..campaign.worker import init_worker

    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                               initializer=init_worker,
                               initargs=(threads, os.getpid(), False))


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def match_force(cfg, target_N: float, *, repeats: int = 5, tol: float = 0.02,
                max_iter: int = 8, run=None, workdir=None, workers: int = 1,
                threads: int | None = None, cohesion0: float | None = None,
                on_iteration=None) -> dict:
    """The cohesion (MPa) at which the mean fracture force of `repeats` specimens of `cfg`
    (a config mapping, raw or resolved; its specimen.seed is the first seed) matches
    target_N.

    run(cfg, out_dir) -> summary row (dict with fracture_force_N); default
    silcsim.experiments.run_job. workers > 1 runs the repeats of an iteration in a pool of
    spawned processes (run must then be picklable) with `threads` threads each (default
    cores / workers). on_iteration(record) is called after every repeat set.

    Returns {target_N, cohesion_MPa, cohesion_se_MPa, slope_N_per_MPa, converged,
    message, repeats, seeds, iterations: [{iteration, cohesion_MPa, mean_N, sd_N, se_N,
    forces_N}], workdir}; the same is written to workdir/match_force.json."""
    from ..config import config_hash, load_config, resolve

    target = float(target_N)
    if not math.isfinite(target) or target <= 0:
        raise SilcsimError(f"--target: the fracture force to match must be > 0, got "
                           f"{target_N!r} N")
    if not isinstance(repeats, int) or isinstance(repeats, bool) or repeats < 1:
        raise SilcsimError(f"--repeats: must be a whole number >= 1, got {repeats!r}")
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise SilcsimError(f"--tol: must be a fraction between 0 and 1, got {tol!r}")
    if not isinstance(max_iter, int) or max_iter < 2:
        raise SilcsimError(f"--max-iter: must be a whole number >= 2, got {max_iter!r}")
    if not isinstance(workers, int) or workers < 1:
        raise SilcsimError(f"--jobs: must be a whole number >= 1, got {workers!r}")
    base = load_config(cfg) if isinstance(cfg, (str, os.PathLike)) else resolve(cfg)
    if base.get("experiment", "silc") != "silc":
        raise SilcsimError(f"match-force: needs a silc experiment (the fracture force of a "
                           f"SILC test), the config gives experiment: {base['experiment']}")
    c0 = float(base["material"]["cohesion"] if cohesion0 is None else cohesion0)
    if not math.isfinite(c0) or c0 <= 0:
        raise SilcsimError(f"--cohesion0: must be > 0 MPa, got {cohesion0!r}")
    if run is None:
        from ..experiments import run_job

        run = functools.partial(run_job, progress=False)
    workdir = Path(workdir) if workdir is not None else Path("results") / (
        "match-force-" + config_hash(base))
    workdir.mkdir(parents=True, exist_ok=True)
    seed0 = int(base["specimen"]["seed"])
    seeds = [seed0 + i for i in range(repeats)]
    workers = min(workers, repeats)
    if workers > 1 and threads is None:
        threads = max(1, _cpu_count() // workers)
    iterations: list[dict] = []
    result: dict = {}
    pool = _pool(workers, threads) if workers > 1 else None

    def evaluate(c: float) -> dict:
        cfgs = [_trial_config(base, c, s) for s in seeds]
        dirs = [str(workdir / "runs" / config_hash(x)) for x in cfgs]
        try:
            if pool is None:
                forces = [_one_run(run, x, d) for x, d in zip(cfgs, dirs)]
            else:
                forces = list(pool.map(_one_run, [run] * len(cfgs), cfgs, dirs))
        except SilcsimError:
            raise
        except Exception as e:  # noqa: BLE001 - a failed run stops with one line
            raise SilcsimError(f"match-force: a run at cohesion {c:.4g} MPa failed: "
                               f"{e.__class__.__name__}: {' '.join(str(e).split())}") \
                from None
        f = np.asarray(forces, dtype=float)
        sd = float(np.std(f, ddof=1)) if len(f) > 1 else float("nan")
        rec = {"iteration": len(iterations) + 1, "cohesion_MPa": float(c),
               "mean_N": float(np.mean(f)), "sd_N": sd,
               "se_N": sd / math.sqrt(len(f)) if len(f) > 1 else float("nan"),
               "forces_N": [float(x) for x in f], "run_dirs": dirs}
        iterations.append(rec)
        _write(workdir, _report(target, repeats, seeds, iterations, None, workdir))
        if on_iteration is not None:
            on_iteration(rec)
        return rec

    def close(rec) -> bool:
        return abs(rec["mean_N"] - target) <= tol * target

    try:
        a = evaluate(c0)
        converged = close(a)
        message = ""
        side_lo = side_hi = 0           # Illinois counters
        cur = a
        while not converged and len(iterations) < max_iter:
            if cur["mean_N"] <= 0:
                raise SilcsimError(f"match-force: the mean fracture force at cohesion "
                                   f"{cur['cohesion_MPa']:.4g} MPa is {cur['mean_N']:.4g} N; "
                                   f"cannot scale it to the target")
            below = [r for r in iterations if r["mean_N"] < target]
            above = [r for r in iterations if r["mean_N"] > target]
            lo = max(below, key=lambda r: r["mean_N"]) if below else None
            hi = min(above, key=lambda r: r["mean_N"]) if above else None
            if lo is not None and hi is not None and lo["cohesion_MPa"] < hi["cohesion_MPa"]:
                # regula falsi inside the bracket, Illinois-weighted against a stuck end
                fl = (lo["mean_N"] - target) * (0.5 ** side_lo)
                fh = (hi["mean_N"] - target) * (0.5 ** side_hi)
                c_new = lo["cohesion_MPa"] - fl * (hi["cohesion_MPa"] - lo["cohesion_MPa"]) \
                    / (fh - fl)
                width = hi["cohesion_MPa"] - lo["cohesion_MPa"]
                c_new = min(max(c_new, lo["cohesion_MPa"] + 0.02 * width),
                            hi["cohesion_MPa"] - 0.02 * width)
            elif len(iterations) == 1:
                c_new = cur["cohesion_MPa"] * target / cur["mean_N"]      # F ~ Cb
            else:
                p, q = iterations[-2], iterations[-1]
                dc = q["cohesion_MPa"] - p["cohesion_MPa"]
                slope = (q["mean_N"] - p["mean_N"]) / dc if dc else 0.0
                if slope > 0:
                    c_new = q["cohesion_MPa"] + (target - q["mean_N"]) / slope
                else:              # noise hides the trend: scale in proportion
                    c_new = q["cohesion_MPa"] * target / q["mean_N"]
                cq = q["cohesion_MPa"]
                c_new = min(max(c_new, cq / _GROWTH), cq * _GROWTH)
            if any(abs(c_new - r["cohesion_MPa"]) <= 1e-9 * max(abs(c_new), 1.0)
                   for r in iterations):
                message = "the next trial repeats an earlier cohesion"
                break
            prev_lo, prev_hi = lo, hi
            cur = evaluate(c_new)
            converged = close(cur)
            if prev_lo is not None and prev_hi is not None:
                if cur["mean_N"] < target:
                    side_hi, side_lo = side_hi + 1, 0
                else:
                    side_lo, side_hi = side_lo + 1, 0
        result = _report(target, repeats, seeds, iterations, converged, workdir, message,
                         tol=tol, max_iter=max_iter)
        _write(workdir, result)
        return result
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _estimate(target: float, iterations: list[dict]):
    """(cohesion at the target, its SE, slope N/MPa) from the trial nearest the target and
    the local secant through it and its nearest neighbour in cohesion."""
    best = min(iterations, key=lambda r: abs(r["mean_N"] - target))
    others = [r for r in iterations if r is not best
              and r["cohesion_MPa"] != best["cohesion_MPa"]]
    slope = None
    if others:
        # prefer a neighbour on the other side of the target, then the nearest in force
        opp = [r for r in others if (r["mean_N"] - target) * (best["mean_N"] - target) < 0]
        pool = opp or others
        nb = min(pool, key=lambda r: abs(r["cohesion_MPa"] - best["cohesion_MPa"]))
        s = (best["mean_N"] - nb["mean_N"]) / (best["cohesion_MPa"] - nb["cohesion_MPa"])
        if s > 0:
            slope = s
    if slope is None:        # through the origin: F ~ Cb
        slope = best["mean_N"] / best["cohesion_MPa"] if best["mean_N"] > 0 else float("nan")
    c = best["cohesion_MPa"] + (target - best["mean_N"]) / slope
    se = best["se_N"] / slope if math.isfinite(best["se_N"]) else float("nan")
    return float(c), float(se), float(slope), best


def _report(target, repeats, seeds, iterations, converged, workdir, message="", *,
            tol=None, max_iter=None) -> dict:
    c = se = slope = float("nan")
    best = None
    if iterations:
        c, se, slope, best = _estimate(target, iterations)
    if converged is False and not message:
        message = f"not converged within {max_iter} repeat sets (tol {tol:g})"
    return {"target_N": target, "cohesion_MPa": c, "cohesion_se_MPa": se,
            "slope_N_per_MPa": slope, "converged": converged, "message": message,
            "best_iteration": best["iteration"] if best else None,
            "best_mean_N": best["mean_N"] if best else None,
            "repeats": repeats, "seeds": list(seeds), "tol": tol, "max_iter": max_iter,
            "iterations": [{k: v for k, v in r.items()} for r in iterations],
            "workdir": str(workdir)}


def _write(workdir: Path, result: dict) -> None:
    path = workdir / "match_force.json"
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(result, indent=1, default=float, allow_nan=True))
    os.replace(tmp, path)


def format_iterations(result: dict) -> str:
    """The iterations and the result as a text table."""
    lines = [f"{'iter':>4} {'cohesion [MPa]':>15} {'mean [N]':>11} {'SD [N]':>9} "
             f"{'SE [N]':>9} {'mean/target':>12}"]
    t = result["target_N"]
    for r in result["iterations"]:
        lines.append(f"{r['iteration']:>4} {r['cohesion_MPa']:>15.4f} {r['mean_N']:>11.2f} "
                     f"{r['sd_N']:>9.2f} {r['se_N']:>9.2f} {r['mean_N'] / t:>12.4f}")
    return "\n".join(lines)
