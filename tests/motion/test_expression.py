"""Expression stage: AU tracks interpolate per AU and map onto rig channels."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.motion import expression, facs
from pipeline.motion.records import Keyframe, Pose


def test_au_tracks_interpolate_and_map_through_the_facs_matrix():
    keys = [
        Keyframe(0.0, Pose(), "neutral", "linear"),
        Keyframe(1.0, Pose(aus={"AU12": 1.0}, emotion="happiness"), "smile", "linear"),
    ]
    channels = ("zygomatic_major_left", "zygomatic_major_right", "frontalis_inner_left")
    expr = expression.evaluate(keys, channels, 5, 4.0)
    assert expr.au_keys == ("AU12",)
    np.testing.assert_allclose(expr.au_values[:, 0], [0, 0.25, 0.5, 0.75, 1.0], atol=1e-7)
    weight = facs.au_channels(facs.parse_au("AU12"))["zygomatic_major_left"]
    np.testing.assert_allclose(
        expr.factors[:, 0], np.clip(weight * expr.au_values[:, 0], 0, 1), atol=1e-6
    )
    np.testing.assert_array_equal(expr.factors[:, 0], expr.factors[:, 1])
    np.testing.assert_array_equal(expr.factors[:, 2], 0.0)  # AU12 never moves the forehead
    assert expr.emotions == ("neutral", "neutral", "happiness", "happiness", "happiness")


def test_unilateral_au_drives_one_side_and_direct_channels_add():
    keys = [
        Keyframe(0.0, Pose(aus={"L12": 0.6}, channels={"zygomatic_major_right": 0.2}), None, "step")
    ]
    expr = expression.evaluate(keys, ("zygomatic_major_left", "zygomatic_major_right"), 2, 1.0)
    left = 0.6 * facs.au_channels(facs.parse_au("L12"))["zygomatic_major_left"]
    np.testing.assert_allclose(expr.factors[0], [left, 0.2], atol=1e-6)


def test_factors_are_clipped_to_unit_range():
    keys = [Keyframe(0.0, Pose(aus={"AU26": 1.0, "AU27": 1.0}), None, "linear")]
    expr = expression.evaluate(keys, ("jaw_open",), 1, 1.0)
    assert expr.factors[0, 0] == pytest.approx(1.0)


def test_envelopes_lay_over_keyframes():
    from pipeline.motion.records import Envelope

    keys = [Keyframe(0.0, Pose(aus={"AU12": 0.3}), None, "step")]
    env = (Envelope("AU12", 1.0, 2.0, 3.0, 4.0, 1.0), Envelope("AU1", 0.0, 0.0, 1.0, 2.0, 0.5))
    expr = expression.evaluate(keys, ("zygomatic_major_left", "frontalis_inner_left"), 5, 1.0, env)
    assert expr.au_keys == ("AU1", "AU12")
    np.testing.assert_allclose(expr.au_values[:, 1], [0.3, 0.3, 1.0, 1.0, 0.3], atol=1e-6)
    np.testing.assert_allclose(expr.au_values[:, 0], [0.5, 0.5, 0.0, 0.0, 0.0], atol=1e-6)
