"""The one experiment driver (silcsim.experiments.driver): triggers, chunking, order."""
import pytest

from silcsim.experiments.driver import Operation, StopRule, Trigger, drive


class FakeSim:
    """Only what the driver touches: a step counter and run(n)."""

    def __init__(self):
        self.step, self.chunks = 0, []

    def run(self, n):
        assert n > 0
        self.chunks.append((self.step, self.step + n))
        self.step += n


class Log(Operation):
    def __init__(self, name, trigger, log):
        self.name, self.trigger, self.log = name, trigger, log

    def __call__(self, sim):
        self.log.append((sim.step, self.name))


def test_trigger_period_steps_and_after():
    t = Trigger(period=50, steps=(75,), after=100)
    assert t.next_step(0) == 50 and t.next_step(50) == 75 and t.next_step(75) == 100
    assert not t.fires(50) and not t.fires(75) and t.fires(100) and not t.fires(120)
    assert Trigger(every_chunk=True).next_step(10) is None
    assert Trigger(every_chunk=True).fires(7)


def test_chunks_end_at_every_trigger_and_are_globally_aligned():
    sim = FakeSim()
    sim.step = 30                       # a resumed run: same boundaries as from 0
    log = []
    ops = [Log("a", Trigger(period=40), log), Log("b", Trigger(steps=(90,)), log),
           Log("c", Trigger(every_chunk=True), log)]
    assert drive(sim, 130, ops, chunk=100) is None
    ends = [e for _, e in sim.chunks]
    assert ends == [40, 80, 90, 100, 120, 130]
    # operations act in list order at each boundary where their trigger fires
    assert log[:3] == [(40, "a"), (40, "c"), (80, "a")]
    assert (90, "b") in log and (100, "c") in log and (130, "c") in log


def test_a_stop_rule_ends_the_run_with_its_reason_and_close_always_runs():
    sim = FakeSim()
    closed = []

    class Closing(Operation):
        trigger = Trigger(every_chunk=True)

        def close(self):
            closed.append(True)

    rule = StopRule(lambda s: s.step >= 300, "enough", Trigger(period=100))
    assert drive(sim, 1000, [Closing(), rule], chunk=50) == "enough"
    assert sim.step == 300 and closed == [True]

    class Boom(Operation):
        trigger = Trigger(period=10)

        def __call__(self, sim):
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        drive(FakeSim(), 100, [Closing(), Boom()])
    assert closed == [True, True]
