"""silcsim's packer beside GenGeo's InsertGenerator3D on the same shapes and nominal radii:
the statistics of silcsim.specimen.statistics, mean and SD over seeds, per packer.

    python benchmarks/compare_gengeo.py --shapes box,cylinder,sphere --resolutions 0.128,0.096 \\
        --seeds 4 [--json]

GenGeo runs under /usr/bin/python3 (Debian python3-gengeo) through
silcsim/specimen/gengeo_pack.py with its own bonds (generateBonds, tolerance 1e-5: what an
ESyS user gets), two packings at a time, seeds 1..N; silcsim packs with seeds 1..N
(specimen.packer as configured, `--set` for other options).
The specimens are 10 mm: a cube, a cylinder 10 mm x 10 mm, a sphere; Rmax = resolution x
10 mm, Rmin = Rmax / 4.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GENGEO_PYTHON = "/usr/bin/python3"
SIZE = 10.0


def gengeo_available() -> bool:
    try:
        return subprocess.run([GENGEO_PYTHON, "-c", "import gengeo"], capture_output=True,
                              timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def gengeo_packings(shape: str, r_max: float, n: int, folder: Path) -> list:
    """n GenGeo packings (seeds 1..n) with GenGeo's bonds, as silcsim Specimens."""
    from silcsim.specimen.geo import read_geo

    dims = {"box": (SIZE, SIZE, SIZE), "cylinder": (SIZE, SIZE, 0.0),
            "sphere": (SIZE, 0.0, 0.0)}[shape]

    def one(seed):
        out = folder / f"gengeo-{shape}-{r_max:g}-{seed}.geo"
        subprocess.run([GENGEO_PYTHON, str(ROOT / "silcsim" / "specimen" / "gengeo_pack.py"),
                        shape, *map(str, dims), str(r_max / 4), str(r_max), "10000", str(out),
                        str(seed), "bonds"], check=True, capture_output=True)
        return read_geo(out)

    with ThreadPoolExecutor(2) as pool:
        return list(pool.map(one, range(1, n + 1)))


def silcsim_packings(shape: str, r_max: float, n: int, overrides=()) -> list:
    """n silcsim packings (seeds 1..n) of the same shape and nominal radii."""
    from silcsim.config import load_config
    from silcsim.specimen import build_specimen

    geometry = {"box": [f"specimen.size=[{SIZE}, {SIZE}, {SIZE}]"],
                "cylinder": [f"specimen.diameter={SIZE}", f"specimen.length={SIZE}",
                             "specimen.axis=z"],
                "sphere": [f"specimen.diameter={SIZE}"]}[shape]
    out = []
    for seed in range(1, n + 1):
        cfg = load_config(ROOT / "configs" / "demo.yaml",
                          [f"specimen.shape={shape}", *geometry, f"specimen.r_max={r_max}",
                           f"specimen.r_min={r_max / 4}", f"specimen.seed={seed}",
                           *overrides])
        out.append(build_specimen(cfg["specimen"], ROOT / "configs"))
    return out


def summarise(specs, shape: str, r_max: float) -> dict:
    """Per statistic (mean, SD) over the packings."""
    from silcsim.specimen.statistics import packing_statistics

    rows = [packing_statistics(s, shape, SIZE, r_max) for s in specs]
    return {k: (statistics.fmean(r[k] for r in rows),
                statistics.stdev(r[k] for r in rows) if len(rows) > 1 else 0.0)
            for k in rows[0]}


def compare(shape: str, resolution: float, seeds: int, folder: Path, overrides=()) -> dict:
    r_max = resolution * SIZE
    return {"shape": shape, "resolution": resolution,
            "gengeo": summarise(gengeo_packings(shape, r_max, seeds, folder), shape, r_max),
            "silcsim": summarise(silcsim_packings(shape, r_max, seeds, overrides), shape,
                                 r_max)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", default="box,cylinder,sphere")
    ap.add_argument("--resolutions", default="0.128,0.096")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    help="a config override for silcsim's packings, e.g. "
                    "specimen.insert_fails=20000")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if not gengeo_available():
        raise SystemExit(f"compare_gengeo: {GENGEO_PYTHON} cannot import gengeo "
                         "(apt-get install -y python3-gengeo)")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for shape in a.shapes.split(","):
            for res in (float(x) for x in a.resolutions.split(",")):
                c = compare(shape, res, a.seeds, Path(tmp), a.overrides)
                results.append(c)
                print(f"\n{shape}, Rmax/L {res:g} ({a.seeds} seeds): GenGeo | silcsim | "
                      "silcsim / GenGeo", file=sys.stderr)
                for k, (g, gs) in c["gengeo"].items():
                    s, ss = c["silcsim"][k]
                    ratio = s / g if g else float("nan")
                    print(f"  {k:26s} {g:10.4g} ± {gs:<9.3g} | {s:10.4g} ± {ss:<9.3g} | "
                          f"{ratio:.3f}", file=sys.stderr)
    if a.json:
        print(json.dumps(results))


if __name__ == "__main__":
    main()
