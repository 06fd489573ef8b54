"""Parts bound to the skin (``pipeline.face.attach``): the math on a toy triangle, the asset's
lashes at rest and on a closing lid."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import REPO

from pipeline import config
from pipeline.assets import lashes, npz
from pipeline.errors import AssetError
from pipeline.face import attach, rig
from pipeline.jobs import runner
from pipeline.motion import facs


def toy_binding(offsets: np.ndarray, bary=(0.2, 0.3, 0.5)) -> attach.SkinBinding:
    n = len(offsets)
    return attach.SkinBinding(
        "toy",
        np.tile(np.array([[0, 1, 2]], np.int64), (n, 1)),
        np.tile(np.float32(bary), (n, 1)),
        offsets.astype(np.float32),
    )


TRI = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def test_pose_is_root_plus_offset_in_the_triangle_frame():
    binding = toy_binding(np.array([[0.0, 0.0, 0.5], [0.1, 0.2, 0.0]]))
    got = attach.pose(binding, TRI[None].astype(np.float32))[0]
    root = 0.2 * TRI[0] + 0.3 * TRI[1] + 0.5 * TRI[2]
    # This triangle's frame is the identity: e1 = +x, n = +z, e2 = +y.
    np.testing.assert_allclose(got, root + np.array([[0, 0, 0.5], [0.1, 0.2, 0]]), atol=1e-6)


def test_pose_turns_and_shifts_with_the_triangle():
    binding = toy_binding(np.array([[0.0, 0.0, 0.5]]))
    angle = np.radians(30.0)
    turn = np.array(
        [[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]]
    )
    moved = TRI @ turn.T + np.array([0.0, 0.0, 2.0])
    got = attach.pose(binding, np.stack([TRI, moved]).astype(np.float32))
    root = 0.2 * moved[0] + 0.3 * moved[1] + 0.5 * moved[2]
    np.testing.assert_allclose(got[1, 0], root + turn @ np.array([0.0, 0.0, 0.5]), atol=1e-6)
    # The frame is the asset build's (one definition of it on each side).
    np.testing.assert_allclose(
        attach.frames(*moved[:, None]), lashes.triangle_frames(*moved[:, None]), atol=1e-12
    )


def test_load_rejects_bindings_that_do_not_fit(tmp_path):
    good = {
        "p.skin_vertices": np.zeros((4, 3), np.uint32),
        "p.bary": np.zeros((4, 3), np.float32),
        "p.offset": np.zeros((4, 3), np.float32),
    }
    npz.save_npz(tmp_path / attach.FILE, good)
    assert attach.load(tmp_path, {"p": 4}, 10)[0].name == "p"
    with pytest.raises(AssetError, match="unknown part 'p'"):
        attach.load(tmp_path, {}, 10)
    with pytest.raises(AssetError, match=r"\(5, 3\)"):
        attach.load(tmp_path, {"p": 5}, 10)
    npz.save_npz(tmp_path / attach.FILE, {**good, "p.skin_vertices": np.full((4, 3), 10)})
    with pytest.raises(AssetError, match="out of range"):
        attach.load(tmp_path, {"p": 4}, 10)
    assert attach.load(tmp_path / "none", {}, 10) == ()


@pytest.fixture(scope="module")
def head():
    cfg = config.load(REPO / "configs" / "happiness.yaml")
    return rig.build(cfg)


def test_lashes_rest_on_the_lids_and_follow_a_closing_lid(head):
    names = {b.name for b in head.bindings}
    assert names == {"lashes_left", "lashes_right"}
    parts = {p.name: p for p in head.parts}
    zero = np.zeros((1, len(head.channel_names)), np.float32)
    rest = runner.pose_frames(head, zero)
    for name in names:
        np.testing.assert_allclose(rest.parts[name][0], parts[name].positions, atol=3e-6)
    close = facs.channel_factors({facs.parse_au("L43"): 1.0}, head.channel_names)[None]
    posed = runner.pose_frames(head, close.astype(np.float32))
    drop = (posed.parts["lashes_left"][0] - parts["lashes_left"].positions)[:, 1]
    still = posed.parts["lashes_right"][0] - parts["lashes_right"].positions
    # The left upper lashes come down with the lid; the right eye's stay put.
    assert np.percentile(drop, 10) < -0.003
    assert np.abs(still).max() < 1e-5
