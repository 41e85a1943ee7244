"""The clock of every real-time loop (clusterspace.clock): ticks at their deadlines, and a stalled loop
skips the ticks it missed — never a burst — and says so, once and then throttled. Run on a fake monotonic
clock, so no test depends on how busy the machine is."""

from __future__ import annotations

import logging
import types

import pytest

from clusterspace import clock


class FakeTime:
    """A monotonic clock that moves only when the loop waits or works (``spend``)."""

    def __init__(self) -> None:
        self.now = 100.0

    def monotonic(self) -> float:
        return self.now

    def spend(self, seconds: float) -> None:
        self.now += seconds


class FakeStop:
    """A stop event whose wait moves the fake clock instead of sleeping."""

    def __init__(self, fake: FakeTime) -> None:
        self.fake = fake

    def is_set(self) -> bool:
        return False

    def wait(self, timeout: float) -> bool:
        self.fake.spend(timeout)
        return False


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> FakeTime:
    f = FakeTime()
    monkeypatch.setattr(clock, "time", types.SimpleNamespace(monotonic=f.monotonic))
    return f


def test_ticks_come_at_their_deadlines_for_the_duration(fake: FakeTime) -> None:
    got = list(clock.ticks(0.1, FakeStop(fake), duration=0.5))  # type: ignore[arg-type]
    assert [round(t.t, 9) for t in got] == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    assert [round(t.deadline - 100.0, 9) for t in got] == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    assert all(t.skipped == 0 for t in got)


def test_speed_runs_mission_time_faster_than_the_wall_clock(fake: FakeTime) -> None:
    got = list(clock.ticks(0.1, FakeStop(fake), duration=0.3, speed=4.0))  # type: ignore[arg-type]
    assert [round(t.t, 9) for t in got] == [0.0, 0.1, 0.2, 0.3]
    assert [round(t.deadline - 100.0, 9) for t in got] == [0.0, 0.025, 0.05, 0.075]


def test_a_stalled_loop_skips_what_it_missed_never_bursts_and_says_so(
        fake: FakeTime, caplog: pytest.LogCaptureFixture) -> None:
    got = []
    with caplog.at_level(logging.WARNING, "clusterspace.clock"):
        for tick in clock.ticks(0.1, FakeStop(fake), duration=2.0):  # type: ignore[arg-type]
            got.append(tick)
            if len(got) in (3, 6):
                fake.spend(0.35)   # the loop was busy for three and a half periods
    t = [round(x.t, 9) for x in got]
    # After tick 0.2 took 0.35 s the clock is at 0.55: tick 0.5 is due (yielded at once, 0.3 and 0.4
    # skipped), then 0.6 at its own deadline; likewise after tick 0.7 (0.8 and 0.9 skipped, 1.0 late).
    assert t[:8] == [0.0, 0.1, 0.2, 0.5, 0.6, 0.7, 1.0, 1.1]
    assert [x.skipped for x in got[:8]] == [0, 0, 0, 2, 0, 0, 2, 0]
    assert got[4].deadline - got[3].deadline == pytest.approx(0.1)   # the schedule kept, not shifted
    lines = [r.getMessage() for r in caplog.records]
    assert lines == ["the live loop stalled: skipped 2 ticks (0.20 s of mission time) after t = 0.20 s"]


def test_the_throttle_says_a_thing_once_then_how_often_it_happened(
        fake: FakeTime, caplog: pytest.LogCaptureFixture) -> None:
    throttle = clock.Throttle(logging.getLogger("clusterspace.clock"), interval=10.0)
    with caplog.at_level(logging.WARNING, "clusterspace.clock"):
        for k in range(50):                    # 50 a second for 5 s
            throttle.warn("a", f"bad message {k}")
            fake.spend(0.1)
        fake.spend(7.0)
        throttle.warn("a", "bad message again")
        throttle.warn("b", "another kind")
    assert [r.getMessage() for r in caplog.records] == [
        "bad message 0", "bad message again (49 more like it in the last 12 s)", "another kind"]
