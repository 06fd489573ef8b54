"""Zone selection (seed 1.6) and the zone rules' displacement bases (seed ch. 3, eq. 1.12)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import make_toy_asset, write_config

from pipeline import config
from pipeline.config import ZoneConfig
from pipeline.errors import AssetError
from pipeline.face import rig
from pipeline.motion.channels import GAZE_CHANNELS, HEAD_CHANNELS


def grid(n: int = 21) -> np.ndarray:
    """(n*n, 3) points on the plane z = 0.1 spanning x, y in [-0.1, 0.1]."""
    x, y = np.meshgrid(np.linspace(-0.1, 0.1, n), np.linspace(-0.1, 0.1, n))
    return np.stack([x.ravel(), y.ravel(), np.full(n * n, 0.1)], -1).astype(np.float32)


def test_rectangle_selects_inside_bounds_and_depth():
    p = np.float32([[0.0, 0.0, 0.1], [0.0, 0.0, -0.1], [0.2, 0.0, 0.1], [0.01, 0.02, 0.1]])
    zone = ZoneConfig("r", "rectangle", x=(-0.05, 0.05), up=(-0.05, 0.05), depth=(0.0, 0.2))
    np.testing.assert_array_equal(rig.select_rectangle(p, zone), [True, False, False, True])


def test_triangle_selection_is_the_line_side_test():
    p = grid()
    corners = ((0.0013, 0.0031), (0.0827, 0.0213), (0.0771, -0.0609))
    zone = ZoneConfig("t", "triangle", points=corners, depth=(0.0, 0.2))
    inside = rig.select_triangle(p, zone)
    # Same set by barycentric coordinates, an independent inside test.
    a, b, c = (np.array(v) for v in corners)
    m = np.column_stack([b - a, c - a])
    lam = np.linalg.solve(m, (p[:, :2] - a).T).T
    expected = (lam >= -1e-9).all(1) & (lam.sum(1) <= 1 + 1e-9)
    np.testing.assert_array_equal(inside, expected)
    # Either winding of the corners selects the same vertices.
    flipped = ZoneConfig(
        "t", "triangle", points=(corners[0], corners[2], corners[1]), depth=(0.0, 0.2)
    )
    np.testing.assert_array_equal(rig.select_triangle(p, flipped), inside)


def test_rectangle_rule_reproduces_seed_example():
    # Seed ch. 3: the vertex rises by (up_root - up) Cf and moves 0.1 of that "into the
    # depth". Root at up 0.05, vertex at up 0.03, Cf 0.5: up rises 0.01 m and the
    # vertex goes 1 mm into the head (-z here), back over the forehead.
    p = np.float32([[0.0, 0.05, 0.10], [0.0, 0.03, 0.10], [0.5, 0.0, 0.0]])
    mask = np.array([True, True, False])
    basis = rig.rectangle_basis(p, mask)
    moved = p + 0.5 * basis
    np.testing.assert_allclose(moved[1], [0.0, 0.04, 0.099], atol=1e-7)
    np.testing.assert_array_equal(moved[0], p[0])  # the root itself does not move
    np.testing.assert_array_equal(basis[2], 0.0)


def test_triangle_rule_is_eq_1_12():
    # A = (0, 0), B = (0.1, 0.05), C = (0.1, -0.05): S = (0.1, 0), |CS| = 0.05.
    corners = np.array([[0.0, 0.0], [0.1, 0.05], [0.1, -0.05]])
    p = np.float32([[0.0, 0.0, 0.1], [0.05, 0.0, 0.1], [0.06, 0.02, 0.12]])
    basis = rig.triangle_basis(p, np.ones(3, bool), corners)
    np.testing.assert_array_equal(basis[0], 0.0)  # the root vertex stays
    # On the axis AS, Cf1 = Cf: V' = V + Cf (V - A).
    np.testing.assert_allclose(basis[1], [0.05, 0.0, 0.0], atol=1e-7)
    # 0.02 from AS: Cf1 = Cf (0.05 - 0.02) / 0.05 = 0.6 Cf, all three components.
    np.testing.assert_allclose(basis[2], 0.6 * np.float32([0.06, 0.02, 0.02]), atol=1e-7)


def test_rig_build_on_toy_asset(tmp_path):
    cfg = config.load(
        write_config(tmp_path, asset=str(make_toy_asset(tmp_path / "a")), root=str(tmp_path))
    )
    built = rig.build(cfg)
    assert built.channel_names[:2] == ("brow", "corner")
    assert built.channel_names[-12:] == HEAD_CHANNELS + GAZE_CHANNELS
    assert built.zone_masks.shape == (2, built.n_vertices)
    assert built.zone_basis.shape == (2, built.n_vertices, 3)
    assert built.zone_masks.sum(1).min() > 10
    assert not built.zone_basis.flags.writeable
    # The basis is zero outside each zone.
    assert np.all(built.zone_basis[~built.zone_masks] == 0)


def test_rig_unknown_group_names_the_zone(tmp_path):
    asset = make_toy_asset(tmp_path / "a")
    text = (
        f"job: g\nhead: {{asset: {asset}}}\nzones:\n  z: {{shape: rectangle, group: nope}}\n"
        "expression: {keyframes: [{time: 0, channels: {z: 0.5}}]}\n"
    )
    cfg = config.load(write_config(tmp_path, text))
    with pytest.raises(AssetError, match=r"job.yaml:4:.*zones.z: unknown vertex group 'nope'"):
        rig.build(cfg)


def test_rig_group_zone_uses_asset_group(tmp_path):
    asset = make_toy_asset(tmp_path / "a")
    text = (
        f"job: g\nhead: {{asset: {asset}}}\nzones:\n  z: {{shape: rectangle, group: front}}\n"
        "expression: {keyframes: [{time: 0, channels: {z: 0.5}}]}\n"
    )
    built = rig.build(config.load(write_config(tmp_path, text)))
    front = rig.load_groups(asset)["front"]
    np.testing.assert_array_equal(np.flatnonzero(built.zone_masks[0]), front)


def elevation_sweeps(the_rig: rig.Rig, side: int) -> tuple[np.ndarray, np.ndarray]:
    """Points about one eye on lines of constant x and distance, elevation -80..80 deg in
    0.25 deg steps: ``(X, R, E, 3)`` positions and the ``(E,)`` elevations."""
    centre = the_rig.eyelids.centres[side]
    corners = [the_rig.landmarks["ibug68"][i] for i in rig.IBUG_CANTHI[side]]
    cx = the_rig.skin.positions[corners, 0].astype(np.float64)
    x = np.linspace(cx.min(), cx.max(), 25)
    rho = np.array([0.013, 0.016, 0.020, 0.025, 0.029])
    e = np.radians(np.arange(-80.0, 80.0, 0.25))
    points = np.zeros((len(x), len(rho), len(e), 3))
    points[..., 0] = x[:, None, None]
    points[..., 1] = centre[1] + rho[None, :, None] * np.sin(e)
    points[..., 2] = centre[2] + rho[None, :, None] * np.cos(e)
    return points, np.degrees(e)


def rising_upper_weights(the_rig, side, points, spans_deg):
    """``rig.build_eyelids``' rising upper-lid weight at arbitrary ``(..., 3)`` points, and
    the upper margin's elevation there."""
    p = the_rig.skin.positions.astype(np.float64)
    ibug = the_rig.landmarks["ibug68"]
    corners = p[[ibug[i] for i in rig.IBUG_CANTHI[side]]]
    up, low = (p[[ibug[i] for i in ids]] for ids in rig.IBUG_LIDS[side])
    centre = the_rig.eyelids.centres[side]
    flat = points.reshape(-1, 3)
    w = rig.rising_lid_weights(flat, centre, corners, up, low, spans_deg)[0]
    margin = rig.margin_elevation(flat, np.concatenate([corners, up]), centre)
    return w.reshape(points.shape[:-1]), margin.reshape(points.shape[:-1])


@pytest.mark.parametrize("side", [0, 1])
def test_rising_upper_lid_folds_nothing_above_its_margin(head, side):
    """AU 5 turns the skin about the eye's x axis by ``raise_upper * w``: at every x and
    distance from the eye centre, the turned elevation must grow with the rest one above
    the margin, where the lid compresses the skin (``rig.lid_fields``). With 20 deg spans
    the same construction folds there, and the painted groups did (fold angle 100 deg)."""
    lids = head.eyelids
    angle = np.degrees(lids.raise_upper[side])
    points, e = elevation_sweeps(head, side)
    w, margin = rising_upper_weights(head, side, points, rig.LID_RAISE_SPANS_DEG)
    skin = e >= margin  # above the margin; below it lies the open fissure
    slope = np.diff(e + angle * w, axis=-1) / np.diff(e)
    assert slope[skin[..., 1:]].min() > 0.5
    w, margin = rising_upper_weights(head, side, points, (20.0, 20.0))
    slope = np.diff(e + angle * w, axis=-1) / np.diff(e)
    assert slope[(e >= margin)[..., 1:]].min() < 0.0
    # The lid's middle turns whole; the corners and what lies beyond the socket stay.
    weights = lids.upper_raise_weights[side]
    assert weights.max() == pytest.approx(1.0, abs=1e-3)
    ibug = head.landmarks["ibug68"]
    assert weights[[ibug[i] for i in rig.IBUG_CANTHI[side]]].max() == 0.0
    far = np.linalg.norm(head.skin.positions - lids.centres[side], axis=1) > rig.LID_RADII[1]
    assert weights[far].max() == 0.0


@pytest.mark.parametrize("side", [0, 1])
def test_closing_lid_meets_along_the_fissure_and_leaves_the_corners(head, side):
    """At AU 43 each margin turns by its angle times ``closing_lid_weights``: at the lid
    landmarks the turned margins meet; the weight falls with the fissure's height toward
    the lateral corner, is 0 a little past it and at the medial corner, and past the lid
    landmarks grows no steeper toward the corners than the fissure's height does."""
    lids = head.eyelids
    p = head.skin.positions.astype(np.float64)
    ibug = head.landmarks["ibug68"]
    corners = p[[ibug[i] for i in rig.IBUG_CANTHI[side]]]
    up, low = (p[[ibug[i] for i in ids]] for ids in rig.IBUG_LIDS[side])
    centre = lids.centres[side]
    medial, lateral = sorted(corners[:, 0], key=abs)
    x = np.linspace(medial - 0.006 * np.sign(lateral), lateral + 0.006 * np.sign(lateral), 241)
    line = np.stack([x, np.full_like(x, centre[1]), np.full_like(x, centre[2] + 0.012)], 1)
    w = rig.closing_lid_weights(line, centre, corners, up, low)
    e_up = rig.margin_elevation(line, np.concatenate([corners, up]), centre)
    e_low = rig.margin_elevation(line, np.concatenate([corners, low]), centre)
    closed_up = e_up - np.degrees(lids.close_upper[side]) * w
    closed_low = e_low + np.degrees(lids.close_lower[side]) * w
    at_landmarks = [np.argmin(np.abs(x - lid_x)) for lid_x in np.concatenate([up, low])[:, 0]]
    gap = (closed_up - closed_low)[at_landmarks]
    assert np.abs(gap).max() < 0.1 * (e_up - e_low)[at_landmarks].min()
    beyond = np.abs(x) > abs(lateral) + 0.003
    assert w[beyond].max() == 0.0
    assert w[np.abs(x) <= abs(medial)].max() == 0.0
    assert w.max() < 1.3
    # The upper margin's travel (mm) per mm of x: the whole-lid turn tapered over 18 % of
    # the fissure that this replaced moved 1.45 times as steeply and folded the canthus.
    travel = lids.close_upper[side] * np.linalg.norm(line - centre, axis=1) * 1000.0
    old = rig.canthus_taper(x, (float(corners[0, 0]), float(corners[1, 0])), 0.18)
    slope = [np.abs(np.diff(travel * f) / np.diff(x * 1000.0)).max() for f in (w, old)]
    assert slope[0] < 0.75 * slope[1]


def test_commissures_take_a_share_of_the_jaw_and_the_philtrum_none(head):
    """``commissure_jaw_weights`` on the real head: each mouth corner moves with a share of
    the jaw near ``COMMISSURE_JAW_SHARE`` whatever the asset gave it, the share fades to
    nothing on the midline and beyond ``COMMISSURE_RADIUS``, and a weight of 1 stays 1."""
    p = head.skin.positions.astype(np.float64)
    ibug = head.landmarks["ibug68"]
    points = rig.AssetPoints(p, head.landmarks, {}, None, None)
    for given in (0.0, 0.5, 1.0):
        w = rig.commissure_jaw_weights(np.full(len(p), given, np.float32), points)
        assert 0.0 <= w.min() and w.max() <= 1.0
        corners = w[[ibug[48], ibug[54]]]
        share = rig.COMMISSURE_JAW_SHARE
        assert corners.min() > given + (1.0 - given) * 0.6 * share - 1e-6
        assert corners.max() <= given + (1.0 - given) * share + 1e-6
        far = np.min([np.linalg.norm(p - p[ibug[i]], axis=1) for i in (48, 54)], 0) > 0.05
        assert np.abs(w[far] - given).max() < 1e-6
        assert np.abs(w[np.abs(p[:, 0]) < 1e-4] - given).max() < 1e-4
    # The rig's jaw weights are the asset's with the share: the corners follow the jaw.
    assert head.jaw.skin_weights[[ibug[48], ibug[54]]].min() > 0.25


def test_eyelids_without_lid_landmarks_use_the_lid_groups_and_the_configured_angles(tmp_path):
    """An asset without iBUG-68 points: the lid groups turn whole, closing and rising,
    by ``upper_angle``/``lower_angle``; without those angles the config is refused."""
    import json

    from face_helpers import face_config, make_face_asset

    asset = make_face_asset(tmp_path / "a")
    (asset / "landmarks.json").write_text(json.dumps({"named": {}}))
    lids = "{defaults: false, eyelids: {upper_angle: 30, lower_angle: 8}}"
    (tmp_path / "job.yaml").write_text(face_config(asset, tmp_path, lids))
    e = rig.build(config.load(tmp_path / "job.yaml")).eyelids
    groups = rig.load_group_weights(asset, e.upper_weights.shape[1])
    for side, tag in enumerate(("left", "right")):
        assert np.array_equal(e.upper_weights[side], groups[f"upper_lid_{tag}"])
        assert np.array_equal(e.upper_raise_weights[side], groups[f"upper_lid_{tag}"])
        assert np.array_equal(e.lower_raise_weights[side], groups[f"lower_lid_{tag}"])
    assert np.degrees(e.close_upper) == pytest.approx([30, 30])
    assert np.degrees(e.close_lower) == pytest.approx([8, 8])
    lids = "{defaults: false, eyelids: {closure: 1.0}}"
    (tmp_path / "job.yaml").write_text(face_config(asset, tmp_path, lids))
    with pytest.raises(AssetError, match="no iBUG-68 lid landmarks"):
        rig.build(config.load(tmp_path / "job.yaml"))
