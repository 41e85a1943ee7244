"""The tracker: latency (the truth ring read one latency late), noise and dropouts, per-episode noise
blocks, and TrackerParams."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

from clusterspace.angles import wrap
from clusterspace.parameters import ParameterError
from clusterspace.sensing.tracker import NOISE_BLOCK, TrackerParams, delayed, draw_noise, history_lag, measure
from helpers import assert_close

Array = NDArray[np.float64]
PHYSICS_DT = 0.01


class Ring:
    """The truth ring as the world keeps it: ``whole + 2`` samples, filled with the first one."""

    def __init__(self, first: Array, latency: float) -> None:
        self.whole, self.frac = history_lag(latency, PHYSICS_DT)
        self.history = np.repeat(np.asarray(first, dtype=np.float64)[None], self.whole + 2, axis=0)
        self.newest = 0

    def push(self, poses: Array) -> None:
        self.newest = (self.newest + 1) % self.history.shape[0]
        self.history[self.newest] = poses

    def delayed(self) -> Array:
        out = np.empty(self.history.shape[1:])
        delayed(self.history, self.newest, self.whole, self.frac, out)
        return out


@given(st.floats(0.0, 2.0), st.sampled_from([0.01, 0.001, 0.02, 1 / 300]))
def test_history_lag_splits_the_latency_into_whole_steps_and_a_fraction(latency: float, dt: float) -> None:
    whole, frac = history_lag(latency, dt)
    assert isinstance(whole, int)
    assert whole >= 0
    assert 0.0 <= frac < 1.0
    assert (whole + frac) * dt == pytest.approx(latency, abs=1e-9)


def test_history_lag_of_an_exact_multiple_has_no_fraction() -> None:
    # 0.3 / 0.01 = 29.999999999999996 in floating point: still 30 whole steps.
    assert history_lag(0.3, 0.01) == (30, 0.0)
    assert history_lag(0.0, 0.01) == (0, 0.0)
    whole, frac = history_lag(0.035, 0.01)
    assert whole == 3
    assert frac == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("latency", [0.0, 0.01, 0.03, 0.1, 0.3, 0.005, 0.035, 0.0123, 0.257])
def test_delayed_returns_the_pose_one_latency_before_the_newest_sample(latency: float) -> None:
    # Four bodies, each moving x = v t, y = -2 v t from rest at t = 0 (at rest before).
    speeds = np.array([1.0, 0.5, -0.25, 2.0])

    def truth(t: float) -> Array:
        tt = max(t, 0.0)
        return np.stack([speeds * tt, -2 * speeds * tt, np.full_like(speeds, 0.3)], axis=-1)

    ring = Ring(truth(0.0), latency)
    assert_close(ring.delayed(), truth(0.0), atol=1e-15)
    for k in range(1, 60):
        ring.push(truth(k * PHYSICS_DT))
        # Before t = latency the delayed pose is the initial one (x(t < 0) = x(0)).
        assert_close(ring.delayed(), truth(k * PHYSICS_DT - latency), atol=1e-12)


def test_delayed_interpolates_yaw_along_the_short_arc_across_pi() -> None:
    # Yaw θ(t) = π − 0.05 + 2 t (wrapped): crosses +π at t = 0.025.
    def truth(t: float) -> Array:
        return np.array([[0.0, 0.0, float(wrap(math.pi - 0.05 + 2.0 * max(t, 0.0)))]])

    latency = 0.035
    ring = Ring(truth(0.0), latency)
    for k in range(1, 12):
        ring.push(truth(k * PHYSICS_DT))
        out = ring.delayed()
        assert_close(out[0, 2], math.pi - 0.05 + 2.0 * max(k * PHYSICS_DT - latency, 0.0), atol=1e-12,
                     angular=True)
        assert -math.pi <= out[0, 2] < math.pi


# -- measure ---------------------------------------------------------------------------------------

def test_measure_scales_the_normals_by_the_sigmas_and_loses_bodies_below_the_dropout() -> None:
    poses = np.array([[1.0, 2.0, 0.5], [-1.0, 0.0, 3.1], [0.0, 0.0, 0.0]])
    normals = np.array([[1.0, -2.0, 0.5], [0.3, 0.1, 2.0], [5.0, 5.0, 5.0]])
    uniforms = np.array([0.9, 0.25, 0.1])
    measure(poses, normals, uniforms, 0.05, 0.02, 0.2)
    assert_close(poses[:2], [[1.05, 1.9, 0.51], [-0.985, 0.005, 3.14]], atol=1e-15)
    assert np.isnan(poses[2]).all()                                  # 0.1 < dropout 0.2: lost


def test_measure_without_noise_or_dropout_is_the_truth() -> None:
    truth = np.array([[1.0, 2.0, 0.5], [-1.0, 0.0, -3.1]])
    poses = truth.copy()
    measure(poses, np.ones((2, 3)), np.zeros(2), 0.0, 0.0, 0.0)   # uniform 0 is not below dropout 0
    np.testing.assert_array_equal(poses, truth)


# -- draw_noise ------------------------------------------------------------------------------------

def draw(seeds: list[int], bodies: int, blocks: int) -> tuple[Array, Array]:
    """``blocks`` blocks of noise for episodes seeded ``seeds``: ``(B, blocks·NOISE_BLOCK, m, 3)`` normals and
    ``(B, blocks·NOISE_BLOCK, m)`` uniforms."""
    generators = [np.random.default_rng(s) for s in seeds]
    normals = np.empty((len(seeds), NOISE_BLOCK, bodies, 3))
    uniforms = np.empty((len(seeds), NOISE_BLOCK, bodies))
    all_n, all_u = [], []
    for _ in range(blocks):
        draw_noise(generators, normals, uniforms)
        all_n.append(normals.copy())
        all_u.append(uniforms.copy())
    return np.concatenate(all_n, axis=1), np.concatenate(all_u, axis=1)


@pytest.mark.parametrize("batch", [3, 20])        # 20 episodes: drawn on several threads
def test_an_episodes_noise_does_not_depend_on_the_rest_of_the_batch(batch: int) -> None:
    seeds = [5, *range(100, 100 + batch - 1)]
    alone_n, alone_u = draw([5], 4, 2)
    batch_n, batch_u = draw(seeds, 4, 2)
    assert batch_n.shape == (batch, 2 * NOISE_BLOCK, 4, 3)
    assert batch_u.shape == (batch, 2 * NOISE_BLOCK, 4)
    np.testing.assert_array_equal(batch_n[0], alone_n[0])
    np.testing.assert_array_equal(batch_u[0], alone_u[0])
    assert not np.array_equal(batch_n[0], batch_n[1])               # and the episodes do differ


def test_a_generator_fills_the_normals_then_the_uniforms_in_that_order() -> None:
    normals, uniforms = draw([9], 2, 1)
    reference = np.random.default_rng(9)
    np.testing.assert_array_equal(normals[0], reference.standard_normal((NOISE_BLOCK, 2, 3)))
    np.testing.assert_array_equal(uniforms[0], reference.random((NOISE_BLOCK, 2)))


def test_noise_spread_and_dropout_rate_match_the_configuration() -> None:
    params = TrackerParams(position_noise=0.07, heading_noise=0.015, dropout=0.2)
    normals, uniforms = draw(list(range(4)), 5, 8)                   # 4·2048 ticks of 5 bodies
    poses = np.zeros((5, 3))
    samples, lost = [], []
    for b in range(4):
        for k in range(normals.shape[1]):
            poses[:] = 0.0
            measure(poses, normals[b, k], uniforms[b, k], params.position_noise, params.heading_noise,
                    params.dropout)
            lost.append(np.isnan(poses[:, 0]))
            samples.append(poses.copy())
    values = np.concatenate(samples)
    kept = values[~np.isnan(values[:, 0])]                           # ~32 000 per component
    assert_close(kept.std(axis=0), [0.07, 0.07, 0.015], atol=0.0, rtol=0.03)
    assert_close(kept.mean(axis=0) / np.array([0.07, 0.07, 0.015]), [0.0, 0.0, 0.0], atol=0.03)
    assert np.mean(lost) == pytest.approx(0.2, rel=0.05)


# -- TrackerParams ---------------------------------------------------------------------------------

@pytest.mark.parametrize(("field", "value"), [
    ("rate", 0.0), ("rate", math.nan), ("position_noise", -0.1), ("heading_noise", math.inf),
    ("latency", -0.01), ("dropout", -0.1), ("dropout", math.nan), ("stale_timeout", 0.0)])
def test_tracker_params_reject_bad_values(field: str, value: float) -> None:
    with pytest.raises(ParameterError, match=f"^{field}: expected ") as info:
        TrackerParams(**{field: value})
    assert info.value.field == field


def test_tracker_period_is_the_inverse_rate() -> None:
    assert TrackerParams(rate=20.0).period == 0.05
    assert TrackerParams().period == 0.1
