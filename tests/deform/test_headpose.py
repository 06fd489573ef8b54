"""Head pose and gaze: rigid, signed as documented, identity at zero."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import make_toy_asset, write_config

from pipeline import config
from pipeline.deform import deform, headpose
from pipeline.face import rig


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    folder = tmp_path_factory.mktemp("toy")
    cfg = config.load(
        write_config(folder, asset=str(make_toy_asset(folder / "a")), root=str(folder))
    )
    return rig.build(cfg)


def factors_for(built, **values):
    f = np.zeros((1, len(built.channel_names)), np.float32)
    for name, value in values.items():
        f[0, built.channel_names.index(name)] = value
    return f


def posed(built, f):
    return headpose.apply(built, deform.apply(built, f), f)


def test_zero_pose_is_identity(toy):
    out = posed(toy, factors_for(toy))
    np.testing.assert_array_equal(out.skin[0], toy.skin.positions)
    assert out.parts == {}


def test_turn_left_moves_the_face_toward_subject_left(toy):
    nose = int(np.argmax(toy.skin.positions[:, 2]))
    out = posed(toy, factors_for(toy, head_turn_left=1.0))
    moved = out.skin[0, nose] - headpose.NECK_PIVOT
    rest = toy.skin.positions[nose] - headpose.NECK_PIVOT
    angle = np.degrees(np.arctan2(moved[0], moved[2]) - np.arctan2(rest[0], rest[2]))
    assert angle == pytest.approx(30.0, abs=1e-3)
    # Rigid: distances between vertices are kept, and the eye moves with the head.
    a, b = out.skin[0, 0], out.skin[0, 100]
    assert np.linalg.norm(a - b) == pytest.approx(
        np.linalg.norm(toy.skin.positions[0] - toy.skin.positions[100]), abs=1e-6
    )
    assert (
        "eye_left" in out.parts
        and out.parts["eye_left"][0].mean(0)[0] > toy.parts[0].positions.mean(0)[0]
    )


def test_head_up_raises_the_nose_and_tilt_left_moves_crown_left(toy):
    nose = int(np.argmax(toy.skin.positions[:, 2]))
    crown = int(np.argmax(toy.skin.positions[:, 1]))
    up = posed(toy, factors_for(toy, head_up=1.0)).skin[0]
    assert up[nose, 1] > toy.skin.positions[nose, 1] + 0.01
    tilt = posed(toy, factors_for(toy, head_tilt_left=1.0)).skin[0]
    assert tilt[crown, 0] > toy.skin.positions[crown, 0] + 0.01


def test_gaze_turns_only_the_eyes_about_their_centre(toy):
    out = posed(toy, factors_for(toy, eyes_left=1.0, eyes_up=0.5))
    np.testing.assert_array_equal(out.skin[0], toy.skin.positions)
    eye = out.parts["eye_left"][0]
    rest = toy.parts[0].positions
    centre = rest.mean(0)
    np.testing.assert_allclose(
        np.linalg.norm(eye - centre, axis=1), np.linalg.norm(rest - centre, axis=1), atol=1e-6
    )
    front_rest = rest[np.argmax(rest[:, 2])]
    front = eye[np.argmax(rest[:, 2])]
    assert front[0] > front_rest[0] and front[1] > front_rest[1]  # looks left (+X) and up
