"""Muscle bases (pipeline.face.muscles) and the mechanisms' config and rig build."""

from __future__ import annotations

import numpy as np
import pytest
from face_helpers import face_config, make_face_asset
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline import config
from pipeline.config import mechanisms
from pipeline.errors import AssetError, ConfigError
from pipeline.face import muscles, rig
from pipeline.motion import channels

A = np.array([0.0, 0.0, 0.0])
I = np.array([0.0, -0.05, 0.0])  # noqa: E741 - the seed's name for the insertion
BETA = np.radians(30.0)
R_S, R_E = 0.03, 0.07


def line(start: np.ndarray, end: np.ndarray, step: float = 1e-7) -> np.ndarray:
    """Points every ``step`` metres: a smooth displacement (slope ~1) changes by ~1e-7
    between neighbours, so any change above 1e-6 is a jump."""
    n = int(np.linalg.norm(end - start) / step) + 2
    t = np.linspace(0.0, 1.0, n)[:, None]
    return start + t * (end - start)


def max_step(points: np.ndarray, basis_fn) -> float:
    """Largest change of the displacement between neighbouring samples on a line."""
    d = basis_fn(points)
    return float(np.abs(np.diff(d, axis=0)).max())


@pytest.mark.parametrize("smooth", [False, True])
def test_linear_falloff_is_1_on_axis_inside_s_and_0_outside(smooth):
    on_axis = np.array([[0.0, -0.01, 0.0], [0.0, -0.029, 0.0]])
    np.testing.assert_allclose(muscles.linear_falloff(on_axis, A, I, BETA, R_S, R_E, smooth), 1.0)
    outside = np.array([[0.0, -0.08, 0.0], [0.04, -0.04, 0.0], [0.0, 0.02, 0.0]])
    np.testing.assert_array_equal(
        muscles.linear_falloff(outside, A, I, BETA, R_S, R_E, smooth), 0.0
    )


def test_linear_falloff_matches_eqs_1_9_to_1_11_raw():
    # A vertex at 40 mm, 10 degrees off the axis: delta_A by (1.9), delta_R by (1.10).
    alpha = np.radians(10.0)
    v = 0.04 * np.array([[np.sin(alpha), -np.cos(alpha), 0.0]])
    delta_a = (np.cos(alpha) - np.cos(BETA)) / (1 - np.cos(BETA))
    delta_r = np.cos((0.04 - R_S) / (R_E - R_S) * np.pi / 2)
    got = muscles.linear_falloff(v, A, I, BETA, R_S, R_E, smooth=False)
    np.testing.assert_allclose(got, [delta_a * delta_r], rtol=1e-12)


@pytest.mark.parametrize("smooth", [False, True])
def test_linear_basis_moves_insertion_by_pull_toward_attachment(smooth):
    basis = muscles.linear_basis(I[None], A, I, BETA, R_S, R_E, pull=0.004, smooth=smooth)[0]
    assert np.linalg.norm(basis) == pytest.approx(0.004, rel=1e-5)
    np.testing.assert_allclose(
        basis / np.linalg.norm(basis), (A - I) / np.linalg.norm(A - I), atol=1e-6
    )


@pytest.mark.parametrize("smooth", [False, True])
@pytest.mark.parametrize(
    "start, end",
    [
        ([0.0, -0.04, 0.0], [0.05, -0.04, 0.0]),  # across the cone's edge (beta)
        ([0.0, -0.01, 0.0], [0.0, -0.05, 0.0]),  # across arc S on the axis
        ([0.005, -0.05, 0.0], [0.005, -0.09, 0.0]),  # across arc E
        ([0.0, 0.01, 0.0], [0.0, -0.01, 0.0]),  # through the attachment A
        ([0.03, -0.02, 0.0], [-0.03, -0.08, 0.0]),  # diagonally through everything
    ],
)
def test_linear_basis_is_continuous_across_every_boundary(smooth, start, end):
    points = line(np.array(start), np.array(end))

    def basis(p):
        return muscles.linear_basis(p, A, I, BETA, R_S, R_E, 0.006, smooth=smooth).astype(
            np.float64
        )

    assert max_step(points, basis) < 1e-6


@pytest.mark.parametrize("smooth", [False, True])
def test_sphincter_is_continuous_across_its_rim(smooth):
    centre = np.array([0.0, -0.05, 0.1])
    points = line(np.array([-0.05, -0.05, 0.1]), np.array([0.05, -0.03, 0.1]))

    def basis(p):
        return muscles.sphincter_basis(p, centre, (0.03, 0.02), (0.3, 0.2), 0.004, smooth=smooth)

    assert max_step(points, basis) < 1e-6
    rim = centre + np.array([[0.0301, 0.0, 0.0], [0.0, 0.0201, 0.0]])
    np.testing.assert_array_equal(
        muscles.sphincter_basis(rim, centre, (0.03, 0.02), (0.3, 0.2), 0.004), 0
    )


def test_depth_restriction_fades_smoothly():
    z = np.linspace(0.0, 0.1, 100001)
    w = muscles.depth_restriction(z, 0.05, smooth=True)
    assert w[0] == 0 and w[-1] == 1 and np.abs(np.diff(w)).max() < 1e-3
    assert np.all(np.diff(w) >= 0)


@settings(max_examples=40, deadline=None)
@given(
    point=st.tuples(*[st.floats(-0.08, 0.08)] * 3),
    cf=st.lists(st.floats(0.0, 1.0), min_size=2, max_size=6),
    smooth=st.booleans(),
)
def test_linear_muscle_moves_monotonically_toward_attachment(point, cf, smooth):
    p = np.array([point])
    basis = muscles.linear_basis(p, A, I, BETA, R_S, R_E, 0.008, smooth=smooth)[0].astype(
        np.float64
    )
    distances = [np.linalg.norm(p[0] + c * basis - A) for c in sorted(cf)]
    assert np.all(np.diff(distances) <= 1e-12)


@settings(max_examples=40, deadline=None)
@given(point=st.tuples(st.floats(-0.04, 0.04), st.floats(-0.03, 0.03)), c=st.floats(0.0, 1.0))
def test_sphincter_never_moves_a_vertex_away_from_its_centre(point, c):
    centre = np.array([0.0, 0.0, 0.1])
    p = np.array([[point[0], point[1], 0.1]])
    basis = muscles.sphincter_basis(p, centre, (0.03, 0.02), (0.3, 0.2), 0.0)[0]
    before = np.linalg.norm(p[0, :2] - centre[:2])
    assert np.linalg.norm(p[0, :2] + c * basis[:2] - centre[:2]) <= before + 1e-12


def test_linear_basis_refuses_an_overshooting_pull():
    with pytest.raises(ValueError, match="strength"):
        muscles.linear_basis(I[None], A, I, BETA, R_S, R_E, pull=0.06)


# --------------------------------------------------------------------------- config


def test_default_channels_are_the_parsed_default_set(tmp_path):
    asset = make_face_asset(tmp_path / "a")
    (tmp_path / "job.yaml").write_text(face_config(asset, tmp_path))
    cfg = config.load(tmp_path / "job.yaml")
    pose_channels = channels.HEAD_CHANNELS + channels.GAZE_CHANNELS
    assert mechanisms.channel_names(cfg.mechanisms) == channels.DEFAULT_CHANNELS + pose_channels
    assert len(set(channels.DEFAULT_CHANNELS)) == len(channels.DEFAULT_CHANNELS)
    classic = [f"{m}_{s}" for m in channels.PAIRED_MUSCLES[:9] for s in ("left", "right")]
    assert set(classic) <= set(channels.DEFAULT_CHANNELS) and len(classic) == 18


def test_ibug_mirror_table_is_an_involution():
    mirror = mechanisms.IBUG_MIRROR
    assert len(mirror) == 68
    assert all(mirror[mirror[i]] == i for i in range(68))
    assert mirror[54] == 48 and mirror[45] == 36 and mirror[8] == 8


def test_slide_along_smoothed_normals_keeps_a_ridge_from_shearing():
    # A sheet with a sharp ridge across it (the brow's relief on the brow ridge), pulled
    # 9 mm up along it: sliding along each vertex's own normal sends the ridge's two faces
    # apart in depth; along normals averaged over 12 mm the sheet moves nearly as one.
    ys = np.linspace(-0.03, 0.03, 121)
    xs = np.linspace(-0.01, 0.01, 5)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    height = 0.003 * np.exp(-0.5 * (gy / 0.0015) ** 2)
    p = np.stack([gx.ravel(), gy.ravel(), height.ravel()], axis=1)
    slope = np.gradient(height, ys, axis=1).ravel()
    own = np.stack([np.zeros_like(slope), -slope, np.ones_like(slope)], axis=1)
    own /= np.linalg.norm(own, axis=1, keepdims=True)
    pull = np.tile([0.0, 0.009, 0.0], (len(p), 1))
    support = np.abs(p[:, 1]) < 0.02
    averaged = muscles.smoothed_normals(p, own, support, 0.012)
    np.testing.assert_allclose(np.linalg.norm(averaged, axis=1), 1.0, atol=1e-9)
    np.testing.assert_array_equal(averaged[~support], own[~support])
    depth_spread = [np.ptp(muscles.slide(pull, n)[support, 2]) for n in (own, averaged)]
    assert depth_spread[0] > 0.006 and depth_spread[1] < 0.25 * depth_spread[0]


def test_slide_smoothing_is_a_muscle_key_with_a_range(tmp_path):
    asset = make_face_asset(tmp_path / "a")
    text = face_config(
        asset, tmp_path, "{defaults: true, muscles: {frontalis_outer_left: {slide_smoothing: 0}}}"
    )
    (tmp_path / "job.yaml").write_text(text)
    by_name = {m.name: m for m in config.load(tmp_path / "job.yaml").mechanisms.muscles}
    assert by_name["frontalis_outer_left"].slide_smoothing == 0.0
    assert by_name["frontalis_outer_right"].slide_smoothing == mechanisms.FOREHEAD_SLIDE_SIGMA
    assert by_name["frontalis_major_right"].slide_smoothing == 0.0
    assert by_name["zygomatic_major_left"].slide_smoothing == 0.0
    mech = "{defaults: true, muscles: {frontalis_major_left: {slide_smoothing: 0.5}}}"
    bad = face_config(asset, tmp_path, mech)
    (tmp_path / "bad.yaml").write_text(bad)
    with pytest.raises(ConfigError, match="slide_smoothing: 0.5 is out of range"):
        config.load(tmp_path / "bad.yaml")


def test_mechanism_overrides_and_drops(tmp_path):
    asset = make_face_asset(tmp_path / "a")
    text = face_config(
        asset,
        tmp_path,
        "{defaults: true, muscles: {zygomatic_major_left: {pull: 0.02}, "
        "risorius_right: false}, eyelids: false}",
    )
    (tmp_path / "job.yaml").write_text(text)
    mech = config.load(tmp_path / "job.yaml").mechanisms
    by_name = {m.name: m for m in mech.muscles}
    assert by_name["zygomatic_major_left"].pull == 0.02
    assert by_name["zygomatic_major_right"].pull == 0.017
    assert "risorius_right" not in by_name and mech.eyelids is None
    n_pose = len(channels.HEAD_CHANNELS + channels.GAZE_CHANNELS)
    assert mechanisms.channel_names(mech)[-1 - n_pose] == "jaw_open"


def test_mechanism_errors_have_positions(tmp_path):
    asset = make_face_asset(tmp_path / "a")
    bad = (
        "\n  muscles:\n    m1: {type: linear, attachment: ibug:99, insertion: [0, 0, 0.1], angl: 3}"
        "\n    m2: {type: sphincter}\n  jaw: {max_angle: 90}"
    )
    (tmp_path / "job.yaml").write_text(face_config(asset, tmp_path, bad))
    with pytest.raises(ConfigError) as info:
        config.load(tmp_path / "job.yaml")
    text = "\n".join(info.value.problems)
    assert "job.yaml:5:" in text and "mechanisms.muscles.m1.attachment: 'ibug:99'" in text
    assert "unknown key 'angl' (did you mean 'angle'?)" in text
    assert "mechanisms.muscles.m2: a sphincter needs 'centre'" in text
    assert "mechanisms.jaw.max_angle: 90 is out of range" in text


def test_rig_unknown_group_in_muscle_names_the_muscle(tmp_path):
    asset = make_face_asset(tmp_path / "a")
    mech = (
        "\n  muscles:\n    m: {type: linear, attachment: ibug:27, insertion: ibug:30, group: nope}"
    )
    (tmp_path / "job.yaml").write_text(face_config(asset, tmp_path, mech))
    with pytest.raises(
        AssetError, match=r"job.yaml:\d+:\d+: mechanisms.muscles.m: unknown vertex group 'nope'"
    ):
        rig.build(config.load(tmp_path / "job.yaml"))


def test_wide_gaussians_pool_their_points_and_keep_the_exact_mean():
    """From ``POOLED_SIGMA_MIN`` on, ``smooth_fields`` averages pooled cells; on a 2 mm
    grid of a curved sheet its result stays within 1 % of the field's range of the exact
    Gaussian mean (``gaussian_neighbours``), and far from equal to the unsmoothed field."""
    x, y = np.meshgrid(np.arange(-0.06, 0.06, 0.002), np.arange(-0.05, 0.05, 0.002))
    p = np.stack([x.ravel(), y.ravel(), 0.1 - 4.0 * x.ravel() ** 2], axis=1)
    field = np.zeros((1, len(p), 3))
    field[0, :, 1] = np.exp(-((p[:, 0] / 0.015) ** 2)) * (np.abs(p[:, 1]) < 0.02)
    sigma = muscles.POOLED_SIGMA_MIN * 1.25
    pooled = muscles.smooth_fields(p, field, sigma)[0, :, 1]
    g = muscles.gaussian_neighbours(p, sigma)
    exact = (g @ field[0, :, 1]) / np.asarray(g.sum(axis=1)).ravel()
    assert np.abs(pooled - exact).max() < 0.01
    assert np.abs(pooled - field[0, :, 1]).max() > 0.2
