"""The one experiment driver: an engine run to an end step with a list of operations on
triggers (HOOMD-blue's writers and updaters, OpenMM's reporters).

    reason = drive(sim, end_step, [Sampler(...), Snapshot(...), ProgressOp(bar),
                                   CheckpointOp(ckpt, end_step), StopRule(test, "reason")])

The run advances in chunks whose ends are the next step at which any trigger fires (a
trigger's period counts global steps, so a resumed run takes the same chunks). After each
chunk every operation whose trigger fires is called in list order; an operation that
returns a string stops the run with that stop reason. The order of the list is the order
of the run loop: record, snapshot, progress, checkpoint, stop rules (docs/architecture.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Trigger:
    """When an operation acts: at every multiple of `period` (global step index), at the
    listed `steps`, or after every chunk (`every_chunk`: wall-clock or signal driven
    operations, which do not cut chunks themselves); never before step `after`."""

    period: int = 0
    steps: tuple = ()
    every_chunk: bool = False
    after: int = 0

    def next_step(self, step: int) -> int | None:
        """The first step after `step` at which this trigger needs a chunk boundary."""
        cands = [s for s in self.steps if s > step]
        if self.period > 0:
            cands.append((step // self.period + 1) * self.period)
        return min(cands) if cands else None

    def fires(self, step: int) -> bool:
        if step < self.after:
            return False
        return (self.every_chunk or step in self.steps
                or (self.period > 0 and step % self.period == 0))


class Operation:
    """Base of the driver's operations: `start` once before the first chunk, `__call__`
    when the trigger fires (return a stop reason to end the run), `close` always at the
    end."""

    trigger = Trigger()

    def start(self, sim) -> None:
        pass

    def __call__(self, sim) -> str | None:
        return None

    def close(self) -> None:
        pass


class StopRule(Operation):
    """Ends the run with `reason` when `test(sim)` is true."""

    def __init__(self, test: Callable, reason: str, trigger: Trigger):
        self.test, self.reason, self.trigger = test, reason, trigger

    def __call__(self, sim):
        return self.reason if self.test(sim) else None


class ProgressOp(Operation):
    """The terminal progress line (experiments.common.Progress) after every chunk."""

    trigger = Trigger(every_chunk=True)

    def __init__(self, bar, close: bool = True):
        self.bar, self.sim, self.closes = bar, None, close

    def start(self, sim):
        self.sim = sim

    def __call__(self, sim):
        self.bar.update(sim, sim.n_broken)

    def close(self):
        if self.sim is not None:
            self.bar.update(self.sim, self.sim.n_broken, force=True)
        if self.closes:         # else the caller closes it (one bar over several drives)
            self.bar.close()


class CheckpointOp(Operation):
    """The restart checkpoint (experiments.common.Checkpointer): every `every` steps, on
    its wall-clock interval and on SIGTERM / SIGUSR1 (then the run stops with
    RunInterrupted)."""

    def __init__(self, ckpt, end_step: int, close: bool = True):
        self.ckpt, self.end, self.closes = ckpt, end_step, close
        self.trigger = Trigger(period=ckpt.every, every_chunk=True)

    def __call__(self, sim):
        self.ckpt.after_chunk(sim, self.end)

    def close(self):
        if self.closes:         # else the caller closes it (one checkpointer, many drives)
            self.ckpt.close()


def drive(sim, end_step: int, operations: list, chunk: int = 200) -> str | None:
    """Advance `sim` to `end_step` under `operations`, in chunks of at most `chunk` steps
    (aligned to multiples of it: the pace at which wall-clock checkpoints, signals and the
    progress line are looked at); returns the stop reason of the operation that ended the
    run, or None when it reached end_step."""
    for op in operations:
        op.start(sim)
    try:
        while sim.step < end_step:
            nxt = min(end_step, (sim.step // chunk + 1) * chunk)
            for op in operations:
                s = op.trigger.next_step(sim.step)
                if s is not None and s < nxt:
                    nxt = s
            sim.run(nxt - sim.step)
            for op in operations:
                if op.trigger.fires(sim.step):
                    reason = op(sim)
                    if reason:
                        return reason
        return None
    finally:
        for op in operations:
            op.close()
