"""Helpers shared by the test modules (import as `from helpers import ...`; pytest puts
this folder on sys.path)."""
import math
import sys

import numpy as np


def qaxis(axis, angle):
    """The unit quaternion of a rotation by `angle` about `axis`."""
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis)
    return np.r_[math.cos(angle / 2), math.sin(angle / 2) * axis]


def random_unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def perp_unit(u, rng):
    """A random unit vector perpendicular to the unit vector u."""
    v = rng.normal(size=3)
    v -= v.dot(u) * u
    return v / np.linalg.norm(v)


def fcc_cluster(n_cells=3, radius=0.5):
    """A face-centred-cubic block of touching spheres bonded to their 12 neighbours."""
    a = 2 * radius * math.sqrt(2)
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    x = np.array([(np.array([i, j, k]) + b) * a for i in range(n_cells)
                  for j in range(n_cells) for k in range(n_cells) for b in base])
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    i, j = np.nonzero(np.triu(np.abs(d - 2 * radius) < 1e-9, 1))
    return x, np.full(len(x), radius), np.c_[i, j]


def bond_kernel(x1, x2, q1, q2, D, c):
    """engine.bonds.brittle_beam_bond on plain arrays, with the bond constants row c."""
    from silcsim.engine.bonds import KB, KR, KS, KT, L0, LEVER1, LEVER2, brittle_beam_bond

    F, M1, M2, fn, fs, mt, mb = brittle_beam_bond(
        tuple(map(float, x1)), tuple(map(float, x2)), tuple(map(float, q1)),
        tuple(map(float, q2)), tuple(map(float, D)), c[KR], c[KS], c[KB], c[KT], c[L0],
        c[LEVER1], c[LEVER2])
    return np.array(F), np.array(M1), np.array(M2), fn, fs, mt, mb


def silcsim_cmd(*args):
    """The command line of `silcsim ARGS` in a fresh interpreter."""
    return [sys.executable, "-m", "silcsim.cli", *map(str, args)]


def cli(*args):
    """`silcsim ARGS` in this process (click's test runner)."""
    from click.testing import CliRunner

    from silcsim.cli import main

    return CliRunner().invoke(main, [str(a) for a in args])


def interrupt_run(run, cfg, out, when):
    """Run `run(cfg, out)` as a job that gets SIGUSR1 (a SLURM time limit) at the first
    chunk boundary where when(sim) holds: it must checkpoint and stop with
    RunInterrupted, leaving a checkpoint and no summary."""
    import signal

    import pytest

    import silcsim.experiments.common as common
    from silcsim.errors import RunInterrupted

    orig = common.Checkpointer.after_chunk
    fired = []

    def after_chunk(self, sim, end):
        if not fired and when(sim):
            fired.append(sim.step)
            self._on_signal(signal.SIGUSR1, None)
        return orig(self, sim, end)
    common.Checkpointer.after_chunk = after_chunk
    try:
        with pytest.raises(RunInterrupted):
            run(cfg, out)
    finally:
        common.Checkpointer.after_chunk = orig
    from pathlib import Path

    assert (Path(out) / "checkpoint.npz").exists() and not (Path(out) / "summary.parquet").exists()
    return fired[0]
