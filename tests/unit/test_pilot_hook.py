"""The pilot's hook of the controller: ``ClusterController.override`` and ``stop`` (``Tick.override``,
``Tick.stop``, the ``override`` and ``stopped`` stages of ``control.step``)."""

from __future__ import annotations

import numpy as np
import pytest

import clusterspace as cs
from clusterspace.io.missions import load_mission
from clusterspace.status import STATUS_NAMES


@pytest.fixture
def controller() -> cs.ClusterController:
    return cs.ClusterController(load_mission("escort"))


def _step(c: cs.ClusterController, t: float) -> np.ndarray:
    return c.step(t, np.array(c.mission.initial_poses, dtype=float), np.zeros(2))


def test_owned_variables_take_the_pilots_values_and_rates(controller: cs.ClusterController) -> None:
    _step(controller, 0.0)
    profile, rates = controller.desired.copy(), controller.desired_velocity.copy()
    owned = np.zeros(9, dtype=bool)
    owned[[0, 8]] = True
    values, velocity = np.arange(9.0) + 10, np.arange(9.0) / 10
    controller.override(owned, values, velocity)
    _step(controller, 0.1)
    expected = np.where(owned, values, profile)
    np.testing.assert_array_equal(controller.desired, expected)
    np.testing.assert_array_equal(controller.desired_velocity, np.where(owned, velocity, rates))
    controller.override(np.zeros(9, dtype=bool), values, velocity)
    _step(controller, 0.2)
    np.testing.assert_array_equal(controller.desired, profile)


def test_a_stop_zeroes_the_commands_and_pauses_the_pid(controller: cs.ClusterController) -> None:
    assert np.abs(_step(controller, 0.0)).max() > 0
    controller.stop(True)
    integral = controller._state.integral.copy()
    for k in range(1, 6):
        assert np.all(_step(controller, 0.1 * k) == 0.0)
        assert STATUS_NAMES[controller.status] == "stopped"
    np.testing.assert_array_equal(controller._state.integral, integral)
    controller.stop(False)
    assert not controller.stopping
    assert np.abs(_step(controller, 0.6)).max() > 0
    assert STATUS_NAMES[controller.status] != "stopped"


@pytest.mark.parametrize(("owned", "values", "match"), [
    (np.zeros(8, dtype=bool), np.zeros(9), "owned must have shape"),
    (np.ones(9, dtype=bool), np.zeros(3), r"^override: desired must have shape \(3n,\) = \(9,\) ordered "
                                          r"\(xc, yc, thetac, phi1, phi2, phi3, p, q, beta\), got \(3,\)$"),
    (np.ones(9, dtype=bool), np.full(9, np.nan), "must be finite"),
])
def test_a_bad_override_is_refused(controller: cs.ClusterController, owned: np.ndarray, values: np.ndarray,
                                   match: str) -> None:
    with pytest.raises(ValueError, match=match):
        controller.override(owned, values, np.zeros(9))
    # ... and changes nothing.
    assert not controller._tick.override.any()
