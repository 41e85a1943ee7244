"""The live session (`sim/live.py`) and the pilot's hook of the engine (`Tick.override`, `Tick.stop`).

A live session steps the simulator's kernels one tick at a time: without inputs it is `simulate`, to the
bit; with the hook set between ticks the desired variables it owns follow it and a stop zeroes every
command.
"""

from __future__ import annotations

import numpy as np
import pytest

from clusterspace.io.missions import load_mission
from clusterspace.sim import simulate
from clusterspace.sim.live import LiveSession
from clusterspace.sim.run import TABLE_BLOCK
from clusterspace.status import STATUS_NAMES

pytestmark = pytest.mark.slow


def test_a_live_session_without_inputs_is_simulate_to_the_bit() -> None:
    """Across noise blocks and a table block: the same arrays and the same metrics."""
    mission = load_mission("escort")
    duration = (TABLE_BLOCK + 300) * mission.tracker.period
    expected = simulate(mission, seed=4, duration=duration)
    session = LiveSession(mission, 4, keep=True)
    for _ in range(expected.t.size):
        session.step()
    got = session.result()
    for name in ("t", "robots", "measured_robots", "target", "measured_target", "desired", "desired_velocity",
                 "target_estimate", "commands", "status", "condition", "stalled", "cluster"):
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), err_msg=name)
    assert got.metrics == expected.metrics


def test_overridden_variables_follow_the_pilot_and_the_others_the_mission() -> None:
    """On an escort, the pilot owns θc and p: the cluster turns and stretches to them while the mission keeps
    the centroid on the target and q and β at its shape."""
    mission = load_mission("escort")
    session = LiveSession(mission)
    d = session.definition
    owned = np.zeros(d.size, dtype=bool)
    owned[[d.index("thetac"), d.index("p")]] = True
    values = np.zeros(d.size)
    values[d.index("thetac")], values[d.index("p")] = 0.5, 2.6
    for _ in range(300):
        session.override(owned, values, np.zeros(d.size))
        tick = session.step()
    assert tick["desired"][d.index("thetac")] == 0.5
    assert tick["desired"][d.index("p")] == 2.6
    assert tick["desired"][d.index("q")] == 2.0          # the mission's
    C = tick["cluster"]
    assert C[d.index("thetac")] == pytest.approx(0.5, abs=0.05)
    assert C[d.index("p")] == pytest.approx(2.6, abs=0.1)
    assert C[d.index("q")] == pytest.approx(2.0, abs=0.1)
    np.testing.assert_allclose(C[:2], tick["target"], atol=0.15)

    session.override(np.zeros(d.size, dtype=bool), values, np.zeros(d.size))   # back to the mission
    tick = session.step()
    assert tick["desired"][d.index("thetac")] == 0.0
    assert tick["desired"][d.index("p")] == 2.0


def test_a_stop_request_zeroes_every_command_and_holds_the_robots() -> None:
    session = LiveSession(load_mission("move"))
    for _ in range(100):
        tick = session.step()
    assert np.abs(tick["commands"]).max() > 0.05            # moving
    session.stop(True)
    assert session.stopping
    ticks = [session.step() for _ in range(40)]
    assert all(STATUS_NAMES[t["status"]] == "stopped" for t in ticks)
    assert all(np.all(t["commands"] == 0.0) for t in ticks)
    robots = np.array([t["robots"] for t in ticks[20:]]).reshape(20, -1, 3)
    assert np.ptp(robots[:, :, :2], axis=0).max() < 0.02     # at rest once decelerated
    session.stop(False)
    tick = [session.step() for _ in range(5)][-1]
    assert STATUS_NAMES[tick["status"]] != "stopped"
    assert np.abs(tick["commands"]).max() > 0.0


def test_result_needs_a_kept_session() -> None:
    with pytest.raises(ValueError, match="keep=True"):
        LiveSession(load_mission("move")).result()
