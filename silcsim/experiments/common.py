"""Pieces shared by the experiments: specimen loading, materials, atomic Parquet output."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from ..engine import Material
from ..layout import (  # noqa: F401 - write_parquet re-exported
    CHECKPOINT,
    CHECKPOINT_META,
    write_json,
    write_parquet,
)
from ..specimen.model import BOND_INTERFACE, BOND_STRONG, BOND_WEAK, Specimen


def load_specimen(spec_cfg: dict) -> Specimen:
    """The specimen of a resolved config block: packed, or read from an ESyS .geo file."""
    if spec_cfg.get("from_geo"):
        from ..specimen.geo import read_geo

        s = read_geo(spec_cfg["from_geo"])
        s.meta.setdefault("shape", "geo")
        return s
    from ..specimen import build_specimen

    return build_specimen(spec_cfg)


def materials(cfg: dict) -> list[Material]:
    """Material table indexed by bond material id: strong, weak, interface (= weak)."""
    m = cfg["material"]
    wf = cfg["specimen"]["phases"]["weak_factor"]
    strong = Material(youngs_modulus=m["youngs_modulus"], poisson_ratio=m["poisson_ratio"],
                      cohesion=m["cohesion"], tan_angle=m["tan_angle"], friction=m["friction"],
                      friction_dynamic=m.get("friction_dynamic"))
    weak = Material(youngs_modulus=m["youngs_modulus"] * wf, poisson_ratio=m["poisson_ratio"],
                    cohesion=m["cohesion"] * wf, tan_angle=m["tan_angle"], friction=m["friction"],
                    friction_dynamic=m.get("friction_dynamic"))
    table = [None, None, None]
    table[BOND_STRONG], table[BOND_WEAK], table[BOND_INTERFACE] = strong, weak, weak
    return table


def start_from_checkpoint(sim, out: Path, chash: str) -> dict:
    """Load the run folder's checkpoint into `sim` (same configuration only); returns its
    metadata."""
    import json

    from ..errors import SilcsimError

    ck, meta_path = out / CHECKPOINT, out / CHECKPOINT_META
    if not ck.exists() or not meta_path.exists():
        raise SilcsimError(f"--resume: no checkpoint in {out} (runs checkpoint every "
                           f"run.checkpoint_minutes and on SIGTERM/SIGUSR1)")
    meta = json.loads(meta_path.read_text())
    if meta.get("config_hash") != chash:
        raise SilcsimError(f"--resume: the checkpoint in {out} was made with a different "
                           "configuration")
    sim.load_checkpoint(ck)
    return meta


def start_run(sim, cfg: dict, out: Path, chash: str, resume: bool, checkpoint_every,
              extra=None, restore=None) -> "Checkpointer":
    """The start every experiment shares: a fresh run writes its config.yaml; a resumed
    one loads the checkpoint (and, through `restore`, the experiment's own state saved
    beside it by `extra`) and keeps its checkpoint interval. Returns the Checkpointer."""
    from ..config import dump_yaml
    from ..layout import CONFIG

    if resume:
        meta = start_from_checkpoint(sim, out, chash)
        if restore is not None:
            restore()
        if checkpoint_every is None:
            checkpoint_every = meta.get("checkpoint_every")
    elif sim.is_root:
        (out / CONFIG).write_text(dump_yaml(cfg))
    run = cfg["run"]
    every = int(checkpoint_every if checkpoint_every is not None else
                run["checkpoint_every"] or 0)
    return Checkpointer(sim, out, chash, every, run["checkpoint_minutes"], extra=extra)


class Checkpointer:
    """When a run writes its restart checkpoint (checkpoint.npz + checkpoint.json):
    every run.checkpoint_every steps, every run.checkpoint_minutes of wall clock (the
    default: a time-limited cluster job loses at most that much), and at once when the
    process gets SIGTERM or SIGUSR1 (a SLURM time limit, preemption; the array script
    asks for SIGUSR1 before the limit) - then the run stops with RunInterrupted, the
    command exits 75, and running it again (or resubmitting) resumes bit-identically.

    Call `after_chunk(sim)` at every chunk boundary. Under MPI every rank calls it and the
    decision is collective (rank 0's clock, any rank's signal)."""

    SIGNALS = ("SIGTERM", "SIGUSR1")

    def __init__(self, sim, out: Path, chash: str, every_steps: int = 0,
                 every_minutes: float = 0.0, extra=None):
        import signal
        import threading

        self.out, self.chash = Path(out), chash
        self.every, self.minutes = int(every_steps or 0), float(every_minutes or 0.0)
        self.last = time.monotonic()
        self.got = None
        self.extra = extra           # writes the experiment's own state beside (root only)
        self.saved = 0
        self.seconds = 0.0           # time spent writing checkpoints
        self._old = {}
        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                sig = getattr(signal, name, None)
                if sig is not None:
                    self._old[sig] = signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, frame):
        self.got = signum

    def close(self):
        import signal

        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}

    def _decide(self, sim) -> tuple[bool, bool]:
        due = self.minutes > 0 and time.monotonic() - self.last >= 60.0 * self.minutes
        sig = self.got is not None
        comm = getattr(sim, "comm", None)
        if comm is not None:
            from mpi4py import MPI

            due = bool(comm.bcast(due, root=0))
            sig = bool(comm.allreduce(int(sig), op=MPI.MAX))
        return due, sig

    def save(self, sim) -> None:
        t0 = time.perf_counter()
        sim.save_checkpoint(self.out / CHECKPOINT)
        if sim.is_root and self.extra is not None:
            self.extra()
        if sim.is_root:         # written last: the checkpoint is whole
            write_json({"config_hash": self.chash, "step": sim.step,
                        "checkpoint_every": self.every, "checkpoint_minutes": self.minutes},
                       self.out / CHECKPOINT_META)
        self.saved += 1
        self.seconds += time.perf_counter() - t0
        self.last = time.monotonic()

    def after_chunk(self, sim, end_step: int) -> None:
        if sim.step >= end_step:
            return
        due, sig = self._decide(sim)
        if sig or due or (self.every and sim.step % self.every == 0):
            self.save(sim)
        if sig:
            from ..errors import RunInterrupted

            raise RunInterrupted(f"stopped by a signal at step {sim.step}; checkpoint "
                                 f"written to {self.out / CHECKPOINT}: run again (or "
                                 f"silcsim simulate --resume {self.out}) to continue")


class Progress:
    """A one-line progress display on a terminal; silent in batch."""

    def __init__(self, total_time_ms: float, enabled: bool | None = None):
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.total = total_time_ms
        self.t0 = time.perf_counter()
        self.last = 0.0

    def update(self, sim, broken: int, force: bool = False):
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < 0.5:
            return
        self.last = now
        frac = min(1.0, sim.time / self.total) if self.total > 0 else 0.0
        bar = "#" * int(30 * frac)
        rate = sim.step / max(now - self.t0, 1e-9)
        sys.stderr.write(f"\r[{bar:<30s}] step {sim.step:,} t={sim.time:.4f} ms "
                         f"broken {broken:,} {rate:,.0f} steps/s ")
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


def specimen_mass(spec: Specimen, density: float) -> float:
    return float(density * 4.0 / 3.0 * np.pi * np.sum(spec.radii**3))
