"""Strand hair on the real head: growth, posing, penetration, segmentation and sampling."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.config.person import BASE, BEARD_STYLES, SCALP_STYLES, Grooming
from pipeline.face import hair, identity
from pipeline.jobs import frame
from pipeline.render import segmentation

SPARSE = 0.05
"""Strand-count factor of the test grooms: the shapes, at a twentieth of the strands."""


@pytest.fixture(scope="module")
def groomed(head):
    """The demo head with a long wavy groom, strand brows and a full beard (sparse)."""
    look = Grooming(hair="long_wavy", seed=2, density=SPARSE, brows="strands", beard="full_beard")
    return hair.groomed(head, dataclasses.replace(look, beard_density=SPARSE), BASE)


def factors(the_rig, **channels: float) -> np.ndarray:
    """``(1, K)`` factors with the named channels (prefix match) at the given values."""
    out = np.zeros((1, len(the_rig.channel_names)), np.float32)
    for prefix, value in channels.items():
        for k, name in enumerate(the_rig.channel_names):
            if name.startswith(prefix):
                out[0, k] = value
    return out


def test_styles_and_beards_are_the_configs_names():
    assert tuple(hair.STYLES) == SCALP_STYLES
    assert tuple(hair.BEARDS) == BEARD_STYLES


def test_a_groom_is_deterministic_by_seed(head):
    a = hair.scalp(head, "curly_short", 4, 1.0, SPARSE)
    b = hair.scalp(head, "curly_short", 4, 1.0, SPARSE)
    c = hair.scalp(head, "curly_short", 5, 1.0, SPARSE)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], c[0])


def test_styles_grow_their_lengths_from_the_scalp(head):
    lengths = {}
    for style in ("buzz", "crew_cut", "bob", "long_straight", "afro"):
        strands, radii, _, _ = hair.scalp(head, style, 0, 1.0, SPARSE)
        assert strands.shape[1] == hair.STYLES[style].points
        assert np.all(radii > 0) and np.all(np.diff(radii, axis=1) <= 0)  # tapered
        lengths[style] = float(np.median(hair._strand_length(strands)[:, -1]))
        # Roots on the scalp (down to the nape behind), never on the face.
        roots = strands[:, 0]
        assert not np.any((roots[:, 2] > 0.03) & (roots[:, 1] < 0.04)), style
        assert np.median(roots[:, 1]) > 0.04
    assert lengths["buzz"] < lengths["crew_cut"] < lengths["bob"] < lengths["long_straight"]
    # A bob ends at the jaw, long hair far below it; afro coils stand off the head.
    bob = hair.scalp(head, "bob", 0, 1.0, SPARSE)[0]
    assert bob[:, :, 1].min() > hair.STYLES["bob"].cut_y - 0.01
    long_hair = hair.scalp(head, "long_straight", 0, 1.0, SPARSE)[0]
    assert long_hair[:, -1, 1].min() < -0.25
    assert lengths["afro"] > 0.04


def test_length_and_density_scale_a_style(head):
    short, _, _, _ = hair.scalp(head, "side_part", 1, 0.5, SPARSE)
    full, _, _, _ = hair.scalp(head, "side_part", 1, 1.0, 2 * SPARSE)
    assert len(full) == 2 * len(short)
    assert np.median(hair._strand_length(short)[:, -1]) < 0.6 * np.median(
        hair._strand_length(full)[:, -1]
    )


def test_rest_pose_gives_the_stored_points_exactly(groomed):
    skin = groomed.skin.positions[None]
    for groom in groomed.grooms:
        posed = hair.pose(groom, skin, groomed.skin.faces)[0].reshape(groom.points.shape)
        assert np.array_equal(posed, groom.points), groom.name


def test_no_strand_inside_the_skin_at_extreme_expressions_and_poses(groomed):
    cases = {
        "rest": factors(groomed),
        "jaw open, smile, brows up": factors(
            groomed, jaw_open=1.0, zygomatic_major=1.0, frontalis=1.0
        ),
        "head turned and tilted": factors(groomed, head_turn_left=1.0, head_tilt_right=1.0),
        "head down, mouth stretched": factors(
            groomed, head_down=1.0, risorius=1.0, depressor_labii=1.0, jaw_open=1.0
        ),
    }
    for label, f in cases.items():
        posed = frame.pose_frames(groomed, f)
        for groom in groomed.grooms:
            measured = hair.penetration(
                groom, posed.parts[groom.name][0], posed.skin[0], groomed.skin.faces
            )
            # A few beard points graze the skin where it folds (the lips' corners, under
            # the chin at a fully open jaw), by less than a millimetre.
            assert measured["max_depth_mm"] < 1.0, (label, groom.name, measured)
            assert measured["inside"] <= 0.01 * measured["points"], (label, groom.name)


def test_scalp_hair_turns_with_the_skull(groomed):
    posed = frame.pose_frames(groomed, factors(groomed, head_turn_left=1.0))
    scalp = next(g for g in groomed.grooms if g.kind == "scalp")
    rest = scalp.points.reshape(-1, 3).astype(np.float64)
    moved = posed.parts[scalp.name][0].astype(np.float64)
    rotations, shifts = hair.rigid_fit(scalp.anchor_rest, posed.skin[:, scalp.anchors])
    expected = rest @ rotations[0].T + shifts[0]
    beyond_root = np.repeat(scalp.follow[None] == 0, len(scalp.points), 0).ravel()
    assert np.abs(moved - expected)[beyond_root].max() < 1e-5
    assert np.linalg.norm(moved - rest, axis=1).max() > 0.01  # it did turn


def test_brow_strands_ride_a_raised_brow(groomed):
    posed = frame.pose_frames(groomed, factors(groomed, frontalis=1.0))
    brows = next(g for g in groomed.grooms if g.kind == "brows")
    n, k = brows.shape
    rest_roots = brows.points[:, 1]
    moved_roots = posed.parts[brows.name][0].reshape(n, k, 3)[:, 1]
    assert np.median(moved_roots[:, 1] - rest_roots[:, 1]) > 0.001  # up with the skin
    assert set(np.unique(brows.sides)) == {-1, 1}


def test_grey_hairs_split_into_their_own_groom(head):
    greying = dataclasses.replace(BASE, hair_grey=0.5)
    grooms = hair.grooms(head, Grooming(hair="crew_cut", density=SPARSE), greying)
    names = {g.name: g for g in grooms}
    assert set(names) == {"hair", "hair_grey"}
    share = names["hair_grey"].shape[0] / sum(g.shape[0] for g in grooms)
    assert 0.4 < share < 0.6
    assert names["hair_grey"].eumelanin < 0.1 < names["hair"].eumelanin


def test_a_bare_groom_leaves_the_rig_alone(head):
    assert hair.groomed(head, Grooming(), BASE) is head


def test_hair_darkens_only_the_painted_scalp(head, groomed):
    base = identity.linear_image(head.textures["skin_albedo"])
    shaded = groomed.images["skin_albedo"]
    ratio = shaded.mean(axis=2) / np.maximum(base.mean(axis=2), 1e-6)
    assert ratio.min() == pytest.approx(hair.SCALP_SHADE, abs=0.05)
    assert np.mean(ratio > 0.999) > 0.5  # most of the skin is untouched


def test_strand_hits_are_classified_by_groom(groomed):
    strands = segmentation.strand_shapes(groomed, {})
    by_name = {s.name: s for s in strands}
    beard = by_name["beard"]
    # A hit on segment 0 of strand 3 of the beard: the chord's middle, on the surface.
    n, k = beard.posed.shape[:2]
    mid = 0.5 * (beard.posed[3, 1] + beard.posed[3, 2]).astype(np.float64)
    prim = np.array([3 * (k - 3)])
    on, which = segmentation._strand_hits(mid[None], prim, beard)
    assert on[0] and which[0] == 3
    far = mid + np.array([0.0, 0.0, 0.01])
    assert not segmentation._strand_hits(far[None], prim, beard)[0][0]
    hits = np.zeros((1, 1, 2, 5), np.float32)
    hits[0, 0, 0] = [prim[0], *mid, 0.5]
    ids = segmentation.classify(hits, [], segmentation.eye_classes(groomed), strands)
    assert ids[0, 0, 0] == segmentation.CLASS_IDS["beard"] and ids[0, 0, 1] == 0
