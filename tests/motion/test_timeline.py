"""Keyframe curves: exact at keys, bounded by neighbours, seed eq. 1.3."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.motion import timeline
from pipeline.motion.records import Keyframe, Pose


def keys(values, curve, times=None):
    times = times or [float(i) for i in range(len(values))]
    pairs = zip(times, values, strict=True)
    return [Keyframe(t, Pose(channels={"c": v}), None, curve) for t, v in pairs]


@pytest.mark.parametrize("curve", ["linear", "quadratic", "smoothstep", "cubic", "step"])
def test_curve_hits_keys_and_stays_between_neighbours(curve):
    values = [0.0, 0.8, 0.3, 1.0, 0.0]
    fps = 10.0
    out = timeline.factors(keys(values, curve), ["c"], 41, fps)[:, 0]
    np.testing.assert_allclose(out[::10], values, atol=1e-7)
    for k in range(4):
        seg = out[k * 10 : (k + 1) * 10 + 1]
        lo, hi = min(values[k], values[k + 1]), max(values[k], values[k + 1])
        assert seg.min() >= lo - 1e-7 and seg.max() <= hi + 1e-7


def test_quadratic_matches_seed_eq_1_3():
    a, b = 0.2, 0.9
    out = timeline.factors(keys([a, b], "quadratic"), ["c"], 11, 10.0)[:, 0]
    f = np.arange(11) / 10.0
    np.testing.assert_allclose(out, (1 - f**2) * a + f**2 * b, atol=1e-6)


def test_linear_matches_seed_eq_1_1():
    out = timeline.factors(keys([1.0, 0.0], "linear"), ["c"], 5, 4.0)[:, 0]
    np.testing.assert_allclose(out, [1.0, 0.75, 0.5, 0.25, 0.0], atol=1e-7)


def test_step_holds_until_next_key():
    out = timeline.factors(keys([0.2, 0.7], "step"), ["c"], 5, 4.0)[:, 0]
    np.testing.assert_allclose(out, [0.2, 0.2, 0.2, 0.2, 0.7], atol=1e-7)


def test_values_hold_outside_keys_and_missing_channels_are_zero():
    k = keys([0.5, 0.5], "linear", times=[1.0, 2.0])
    out = timeline.factors(k, ["c", "other"], 16, 4.0)
    np.testing.assert_allclose(out[:, 0], 0.5, atol=1e-7)
    np.testing.assert_array_equal(out[:, 1], 0.0)


def test_frame_times_are_index_over_fps():
    np.testing.assert_allclose(timeline.frame_times(4, 8.0), [0.0, 0.125, 0.25, 0.375])


def test_envelope_onset_apex_offset_shape():
    times = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0])
    out = timeline.envelope(times, onset=1.0, apex_start=2.0, apex_end=3.0, offset=4.0, peak=0.8)
    np.testing.assert_allclose(out, [0, 0, 0, 0.4, 0.8, 0.8, 0.8, 0.4, 0], atol=1e-12)
    smooth = timeline.envelope(times, 1.0, 2.0, 3.0, 4.0, 0.8, "smoothstep")
    np.testing.assert_allclose(smooth[[3, 7]], [0.4, 0.4], atol=1e-12)  # symmetric midpoints
    assert smooth.max() == pytest.approx(0.8) and smooth.min() == 0.0
