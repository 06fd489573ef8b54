"""Dr.Jit deformation against its numpy twin, and the seed's invariants."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import REPO, rng
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline import config
from pipeline.deform import deform
from pipeline.face import rig
from pipeline.motion import facs, timeline


@pytest.fixture(scope="module")
def happiness(head):
    return config.load(REPO / "configs" / "happiness.yaml"), head


def random_case(n_vertices=3000, n_zones=4, n_frames=7, seed=0):
    r = rng(seed)
    rest = r.normal(scale=0.1, size=(n_vertices, 3)).astype(np.float32)
    masks = r.random((n_zones, n_vertices)) < 0.4
    basis = (r.normal(scale=0.01, size=(n_zones, n_vertices, 3)) * masks[..., None]).astype(
        np.float32
    )
    factors = r.random((n_frames, n_zones)).astype(np.float32)
    return rest, masks, basis, factors


def test_zones_drjit_equals_reference_random():
    rest, masks, basis, factors = random_case()
    factors[2, 1] = 0.0
    np.testing.assert_allclose(
        deform.zones(rest, masks, basis, factors),
        deform.zones_reference(rest, masks, basis, factors),
        atol=1e-6,
    )


def test_zones_drjit_equals_reference_on_head_asset(happiness):
    cfg, built = happiness
    factors = rng(1).random((6, len(built.channel_names))).astype(np.float32)
    factors[0] = 0.0
    args = (built.skin.positions, built.zone_weights, built.zone_basis)
    got = deform.zones(*args, factors)
    want = deform.zones_reference(*args, factors)
    assert np.abs(got - want).max() <= 1e-5
    # The timeline's own factors too (neutral -> apex -> neutral).
    seq = timeline.factors(cfg.keyframes, built.channel_names, cfg.n_frames, cfg.fps)
    assert np.abs(deform.zones(*args, seq) - deform.zones_reference(*args, seq)).max() <= 1e-5


def test_zero_factors_leave_the_rest_pose(happiness):
    _, built = happiness
    zero = np.zeros((2, len(built.channel_names)), np.float32)
    posed = deform.zones(built.skin.positions, built.zone_weights, built.zone_basis, zero)
    np.testing.assert_array_equal(posed[0], built.skin.positions)
    np.testing.assert_array_equal(posed[1], built.skin.positions)


def test_vertex_outside_every_zone_never_moves(happiness):
    _, built = happiness
    outside = ~built.zone_masks.any(0)
    assert outside.sum() > 0.5 * built.n_vertices
    factors = rng(2).random((5, len(built.channel_names))).astype(np.float32)
    posed = deform.zones(built.skin.positions, built.zone_weights, built.zone_basis, factors)
    np.testing.assert_array_equal(
        posed[:, outside], np.broadcast_to(built.skin.positions[outside], posed[:, outside].shape)
    )


def test_apex_moves_zone_vertices(happiness):
    _, built = happiness
    ones = np.full((1, len(built.channel_names)), 0.5, np.float32)
    posed = deform.zones(built.skin.positions, built.zone_weights, built.zone_basis, ones)[0]
    moved = np.linalg.norm(posed - built.skin.positions, axis=1)
    for z in range(built.n_zones):
        assert moved[built.zone_masks[z]].max() > 1e-3, built.channel_names[z]


def test_multi_zone_vertex_is_cf_weighted_mean():
    # Seed eq. 3.1 by hand on one vertex in two zones.
    rest = np.float32([[0.0, 0.0, 0.0]])
    masks = np.array([[True], [True]])
    basis = np.float32([[[1.0, 0.0, 0.0]], [[0.0, 2.0, 0.0]]])
    factors = np.float32([[0.2, 0.6]])
    v1, v2 = 0.2 * basis[0, 0], 0.6 * basis[1, 0]
    expected = (v1 * 0.2 + v2 * 0.6) / 0.8
    np.testing.assert_allclose(deform.zones(rest, masks, basis, factors)[0, 0], expected, atol=1e-7)
    np.testing.assert_allclose(
        deform.zones_reference(rest, masks, basis, factors)[0, 0], expected, atol=1e-7
    )


def test_frames_are_independent_of_order():
    rest, masks, basis, factors = random_case(seed=3)
    forward = deform.zones(rest, masks, basis, factors)
    backward = deform.zones(rest, masks, basis, factors[::-1])
    np.testing.assert_array_equal(forward, backward[::-1])


# --------------------------------------------------------------------------- mechanisms
# The toy face (tests/face_helpers.py): mirror-symmetric, with the default mechanisms.


@pytest.fixture(scope="module")
def face(tmp_path_factory):
    from face_helpers import face_config, make_face_asset

    folder = tmp_path_factory.mktemp("face")
    asset = make_face_asset(folder / "a")
    (folder / "job.yaml").write_text(face_config(asset, folder))
    return rig.build(config.load(folder / "job.yaml"))


@pytest.fixture(params=["toy face", "head asset"])
def any_face(request, face, happiness):
    """The symmetric toy face and the real head with the default mechanisms."""
    return face if request.param == "toy face" else happiness[1]


def channel(built, name, value=1.0, n_frames=1):
    factors = np.zeros((n_frames, len(built.channel_names)), np.float32)
    factors[:, built.channel_names.index(name)] = value
    return factors


def test_apply_equals_reference_for_random_factors(face):
    factors = rng(5).random((5, len(face.channel_names))).astype(np.float32)
    factors[1] = 0.0
    got, want = deform.apply(face, factors), deform.apply_reference(face, factors)
    assert np.abs(got.skin - want.skin).max() <= 1e-5
    assert set(got.parts) == {"teeth_lower"}
    assert np.abs(got.parts["teeth_lower"] - want.parts["teeth_lower"]).max() <= 1e-5


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**16), n_frames=st.integers(1, 4), density=st.floats(0.0, 1.0))
def test_apply_equals_reference_property(face, seed, n_frames, density):
    r = rng(seed)
    factors = r.random((n_frames, len(face.channel_names))) * (
        r.random((n_frames, 1)) < density + 0.2
    )
    got = deform.apply(face, factors.astype(np.float32))
    want = deform.apply_reference(face, factors.astype(np.float32))
    assert np.abs(got.skin - want.skin).max() <= 1e-5


def test_every_mechanism_at_zero_is_the_identity(face):
    zero = np.zeros((3, len(face.channel_names)), np.float32)
    for poses in (deform.apply(face, zero), deform.apply_reference(face, zero)):
        np.testing.assert_array_equal(
            poses.skin, np.broadcast_to(face.skin.positions, poses.skin.shape)
        )
        teeth = next(p for p in face.parts if p.name == "teeth_lower")
        np.testing.assert_array_equal(poses.parts["teeth_lower"][0], teeth.positions)


@pytest.mark.parametrize(
    "name",
    [
        "zygomatic_major_left",
        "frontalis_major_right",
        "orbicularis_oris",
        "jaw_open",
        "eyelid_close_left",
        "eyelid_raise_right",
    ],
)
def test_each_channel_alone_moves_its_region_visibly(face, name):
    moved = np.linalg.norm(
        deform.apply(face, channel(face, name)).skin[0] - face.skin.positions, axis=1
    )
    assert moved.max() > 0.002, f"{name} moves at most {moved.max() * 1e3:.2f} mm at Cf = 1"
    assert (moved > 1e-7).mean() < 0.2, (
        f"{name} moves {100 * (moved > 1e-7).mean():.0f}% of the head"
    )


def mirror_index(positions):
    from scipy.spatial import cKDTree

    distance, index = cKDTree(positions.astype(np.float64)).query(positions * [-1.0, 1.0, 1.0])
    assert distance.max() < 1e-6, "the toy face must be mirror-symmetric"
    return index


@pytest.mark.parametrize(
    "base",
    [
        "zygomatic_major",
        "frontalis_inner",
        "levator_labii",
        "risorius",
        "corrugator",
        "orbicularis_oculi_orbital",
        "orbicularis_oculi",
        "eyelid_close",
        "eyelid_raise",
    ],
)
def test_paired_mechanisms_are_mirror_images(face, base):
    mirror = mirror_index(face.skin.positions)
    rest = face.skin.positions.astype(np.float64)
    left = deform.apply_reference(face, channel(face, f"{base}_left", 0.8)).skin[0] - rest
    right = deform.apply_reference(face, channel(face, f"{base}_right", 0.8)).skin[0] - rest
    assert np.abs(left).max() > 5e-4
    np.testing.assert_allclose(right[mirror] * [-1.0, 1.0, 1.0], left, atol=2e-6)


def test_jaw_rotates_lower_teeth_rigidly(face):
    teeth = next(p for p in face.parts if p.name == "teeth_lower").positions.astype(np.float64)
    posed = deform.apply(face, channel(face, "jaw_open", 1.0)).parts["teeth_lower"][0]
    pair = np.linalg.norm(teeth[:, None] - teeth[None], axis=2)
    posed_pair = np.linalg.norm(posed[:, None].astype(np.float64) - posed[None], axis=2)
    assert np.abs(pair - posed_pair).max() < 1e-6
    assert posed[:, 1].mean() < teeth[:, 1].mean() - 0.01  # the teeth go down with the chin


def lip_order_violations(built, skin):
    """Pairs (lower-lip vertex, upper-lip vertex within 1.5 mm of it in x and in depth, as
    posed) with the lower above. Depth counts: at the commissure, which follows the jaw
    part-way, the pocket's upper face 10 mm behind the corner drops below the corner's
    outer point, without either lip crossing the other."""
    groups = rig.load_group_weights(built_asset(built), built.n_vertices)
    upper = np.flatnonzero(groups["lip_upper"] > 0.5)
    lower = np.flatnonzero(groups["lip_lower"] > 0.5)
    rest = built.skin.positions
    near = (np.abs(rest[lower, None, 0] - rest[None, upper, 0]) < 0.0015) & (
        np.abs(skin[lower, None, 2] - skin[None, upper, 2]) < 0.0015
    )
    above = skin[lower, None, 1] > skin[None, upper, 1]
    return int((near & above).sum())


def built_asset(built):
    return built.textures["skin_albedo"].parent


@pytest.mark.parametrize("cf", [0.25, 0.5, 0.75, 1.0])
def test_lips_do_not_cross_when_the_jaw_opens(any_face, cf):
    posed = deform.apply(any_face, channel(any_face, "jaw_open", cf)).skin[0]
    assert lip_order_violations(any_face, posed) <= lip_order_violations(
        any_face, any_face.skin.positions
    )
    lower = rig.load_group_weights(built_asset(any_face), any_face.n_vertices)["lip_lower"] > 0.5
    assert posed[lower, 1].mean() < any_face.skin.positions[lower, 1].mean() - 0.005 * cf


@pytest.mark.parametrize("side", [0, 1])
def test_eyelids_never_pass_through_the_eyeball(any_face, side):
    lids = any_face.eyelids
    tag = ("left", "right")[side]
    lid = (lids.upper_weights[side] > 0) | (lids.lower_weights[side] > 0)
    rest_distance = np.linalg.norm(any_face.skin.positions[lid] - lids.centres[side], axis=1)
    assert rest_distance.min() >= lids.radii[side]
    for cf in np.linspace(0.0, 1.0, 6):
        factors = channel(any_face, f"eyelid_close_{tag}", cf)
        # Squeezing muscles push the lids toward the eye at the same time.
        for name in (f"orbicularis_oculi_{tag}", f"orbicularis_oculi_palpebral_{tag}"):
            factors[0, any_face.channel_names.index(name)] = 1.0
        posed = deform.apply(any_face, factors).skin[0]
        distance = np.linalg.norm(posed[lid] - lids.centres[side], axis=1)
        assert distance.min() >= lids.radii[side] - 1e-6


def test_eyeball_clearance_eases_pushed_skin_into_the_gap(face):
    """Skin pushed past its clearance ``c`` goes to ``c - h + h exp((n - c) / h)`` along
    its ray (``h = c - radius``): untouched outside ``c``, never inside the eyeball, and
    with no kink at ``c``, where a projection onto the sphere bent the skin (AU 6)."""
    lids = face.eyelids
    rest = face.skin.positions.astype(np.float64)
    cap = lids.clearance[0].max()
    ids = np.flatnonzero(lids.clearance[0] == cap)[:400]
    assert len(ids) == 400 and cap > lids.radii[0]
    direction = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    distance = np.linspace(lids.radii[0] - 0.003, cap + 0.001, len(ids))
    points = rest.copy()
    points[ids] = lids.centres[0] + distance[:, None] * direction
    zero = np.zeros((1, len(face.channel_names)))
    eased = deform.eyelids_reference(points[None], lids, zero)[0, ids]
    out = np.linalg.norm(eased - lids.centres[0], axis=1)
    rays = (eased - lids.centres[0]) / out[:, None]
    np.testing.assert_allclose(rays, np.broadcast_to(direction, rays.shape), atol=1e-9)
    outside = distance >= cap
    np.testing.assert_allclose(out[outside], distance[outside], atol=1e-9)
    assert out.min() > lids.radii[0]
    slope = np.diff(out) / np.diff(distance)
    assert np.all(slope > 0.0) and np.all(slope <= 1.0 + 1e-6)
    # Just inside c the slope is still ~1 (a projection onto the sphere steps it to 0):
    # the ease joins the untouched skin without a kink.
    below = np.flatnonzero(distance < cap)[-1]
    assert slope[below - 1] > 0.95


def test_eyelid_closure_brings_the_margins_together(any_face):
    lids = any_face.eyelids
    upper = lids.upper_weights[0] > 0.5
    lower = lids.lower_weights[0] > 0.5
    assert upper.sum() >= 2 and lower.sum() >= 2
    posed = deform.apply(any_face, channel(any_face, "eyelid_close_left", 1.0)).skin[0]
    gap_before = any_face.skin.positions[upper, 1].min() - any_face.skin.positions[lower, 1].max()
    gap_after = posed[upper, 1].min() - posed[lower, 1].max()
    assert gap_after < 0.25 * gap_before


def test_channel_weights_has_one_row_per_channel(any_face):
    weights = any_face.channel_weights()
    assert weights.shape == (len(any_face.channel_names), any_face.n_vertices)
    for name in any_face.channel_names:
        if name.startswith("eyelid_"):
            assert weights[any_face.channel_names.index(name)].max() > 0.5, name


def test_later_batches_compile_no_new_kernels(face):
    import drjit as dr

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        deform.apply(face, rng(7).random((2, len(face.channel_names))).astype(np.float32))
        dr.kernel_history()  # clears it
        deform.apply(face, rng(8).random((5, len(face.channel_names))).astype(np.float32))
        history = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert history, "the second batch launched no kernel at all"
    assert all(k["cache_hit"] for k in history), "a new factor batch compiled a new kernel"


def test_mechanism_frames_are_independent_of_order(face):
    factors = rng(9).random((4, len(face.channel_names))).astype(np.float32)
    forward = deform.apply(face, factors).skin
    backward = deform.apply(face, factors[::-1].copy()).skin
    np.testing.assert_array_equal(forward, backward[::-1])


def test_apply_rejects_factors_of_another_rig(face):
    with pytest.raises(ValueError, match="channels"):
        deform.apply(face, np.zeros((1, 3), np.float32))


@pytest.mark.parametrize("au, lip_rise_mm", [("10", 5.0), ("9", 2.0)])
def test_upper_lip_raisers_leave_the_skin_under_the_lower_lip(head, au, lip_rise_mm):
    # The levators' falloff reaches 24 mm past the upper lip; between the lower lip's group
    # and the chin's, the mentolabial sulcus rose 3.2 mm at AU 10 while the lower lip stayed.
    p = head.skin.positions.astype(np.float64)
    ibug = head.landmarks["ibug68"]
    factors = facs.channel_factors({facs.parse_au(au): 1.0}, head.channel_names)
    moved = deform.apply(head, factors[None]).skin[0] - p
    assert moved[ibug[51], 1] > lip_rise_mm / 1000
    sulcus = (np.abs(p[:, 0]) < 0.015) & (p[:, 1] < p[ibug[57], 1] - 0.004)
    sulcus &= (p[:, 1] > p[ibug[8], 1] + 0.02) & (p[:, 2] > p[ibug[8], 2])
    assert sulcus.sum() > 50
    assert np.linalg.norm(moved[sulcus], axis=1).max() < 0.0006
