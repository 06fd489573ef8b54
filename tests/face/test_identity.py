"""Identities: shape offsets on the fixed topology, pigment colours, config, rendering."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import REPO, write_config

from pipeline import config
from pipeline.assets.mesh import face_normals
from pipeline.config.person import Identity
from pipeline.errors import ConfigError
from pipeline.face import identity, rig

HAPPINESS = REPO / "configs" / "happiness.yaml"


def person(**fields) -> identity.IdentityParams:
    return dataclasses.replace(identity.BASE, **fields)


def test_identity_same_seed_gives_identical_vertices(head):
    assert identity.from_seed(7) == identity.from_seed(7)
    assert identity.from_seed(7) != identity.from_seed(8)
    first = identity.apply(head, identity.from_seed(7))
    second = identity.apply(head, identity.from_seed(7))
    assert np.array_equal(first.skin.positions, second.skin.positions)
    for a, b in zip(first.parts, second.parts, strict=True):
        assert np.array_equal(a.positions, b.positions), a.name
    assert np.array_equal(first.images["skin_albedo"], second.images["skin_albedo"])
    other = identity.apply(head, identity.from_seed(8))
    assert not np.array_equal(first.skin.positions, other.skin.positions)
    assert first.asset_hash == second.asset_hash != other.asset_hash != head.asset_hash


def test_identity_base_is_the_asset_head(head):
    assert identity.apply(head, identity.BASE) is head
    assert identity.resolve(config.load(HAPPINESS).identity) == identity.BASE
    skin, *_ = rig.load_asset(config.load(HAPPINESS).asset)
    assert np.array_equal(head.skin.positions, skin.positions)
    assert head.images == {} and head.colours == {}
    # The base colours reproduce the texture exactly: no texel changes.
    path = head.textures["skin_albedo"]
    assert np.array_equal(identity.skin_albedo(path, identity.BASE), identity.linear_image(path))


def test_identity_topology_and_bases_are_kept(head):
    built = identity.apply(head, identity.from_seed(3))
    assert np.array_equal(built.skin.faces, head.skin.faces)
    assert np.array_equal(built.skin.uvs, head.skin.uvs)
    assert built.landmarks == head.landmarks
    assert built.muscles.basis is head.muscles.basis
    assert built.zone_masks is head.zone_masks
    assert built.channel_names == head.channel_names


@pytest.mark.parametrize("field_name", identity.SHAPE_FIELDS)
def test_identity_fields_keep_the_skin_unfolded(head, field_name):
    """No triangle of normal size turns over (offsets along raw normals folded dozens)."""
    p0 = head.skin.positions.astype(np.float64)
    faces = head.skin.faces.astype(np.int64)
    area = 0.5 * np.linalg.norm(
        np.cross(p0[faces[:, 1]] - p0[faces[:, 0]], p0[faces[:, 2]] - p0[faces[:, 0]]), axis=1
    )
    normal_sized = area > 0.5e-6  # m^2; the median triangle is ~1.8 mm^2
    for value in (-1.0, 1.0) if field_name != "sag" else (1.0,):
        moved = identity.apply(head, person(**{field_name: value})).skin.positions
        turn = np.einsum(
            "ij,ij->i", face_normals(p0, faces), face_normals(moved.astype(np.float64), faces)
        )
        assert turn[normal_sized].min() > 0.5, f"{field_name}={value}"


def _landmark(built: rig.Rig, name: str) -> np.ndarray:
    return built.skin.positions[built.landmarks["named"][name]].astype(np.float64)


def _ibug(built: rig.Rig, i: int) -> np.ndarray:
    return built.skin.positions[built.landmarks["ibug68"][i]].astype(np.float64)


def test_identity_fields_move_their_features(head):
    def moved(**fields):
        return identity.apply(head, person(**fields))

    mm = 1e-3
    nose = moved(nose_length=1.0)
    assert _landmark(nose, "nose_tip")[2] - _landmark(head, "nose_tip")[2] > 3 * mm
    wide = moved(eye_spacing=1.0)
    spacing = np.ptp(wide.eyelids.centres[:, 0]) - np.ptp(head.eyelids.centres[:, 0])
    assert spacing == pytest.approx(6 * mm, abs=0.3 * mm)

    def wider(built, i, j):  # growth of the x distance of two iBUG points
        return abs(_ibug(built, i)[0] - _ibug(built, j)[0]) - abs(
            _ibug(head, i)[0] - _ibug(head, j)[0]
        )

    assert wider(moved(face_width=1.0), 2, 14) > 5 * mm
    assert wider(moved(jaw_width=1.0), 4, 12) > 4 * mm
    assert wider(moved(nose_width=1.0), 31, 35) > 3 * mm
    chin = moved(chin=1.0)
    assert _landmark(head, "menton")[1] - _landmark(chin, "menton")[1] > 2 * mm
    long = moved(face_length=1.0)
    assert _landmark(head, "menton")[1] - _landmark(long, "menton")[1] > 5 * mm
    lips = moved(lip_fullness=1.0)
    assert _landmark(lips, "lip_lower_centre")[2] - _landmark(head, "lip_lower_centre")[2] > mm
    old = moved(sag=1.0)
    assert (head.skin.positions[:, 1] - old.skin.positions[:, 1]).max() > 3 * mm
    brow = moved(brow_ridge=1.0)
    assert np.linalg.norm(_landmark(brow, "brow_mid_left") - _landmark(head, "brow_mid_left")) > mm
    cheek = moved(cheek_fat=1.0)
    assert np.linalg.norm(cheek.skin.positions - head.skin.positions, axis=1).max() > 2 * mm


def test_identity_moves_eyes_lids_and_lashes_together(head):
    built = identity.apply(head, person(eye_spacing=1.0, face_width=-1.0, brow_ridge=1.0))
    move = built.eyelids.centres - head.eyelids.centres
    for new, old in zip(built.parts, head.parts, strict=True):
        if new.role in ("eye", "cornea"):
            side = 0 if old.positions[:, 0].mean() > 0 else 1
            shift = np.broadcast_to(move[side].astype(np.float32), new.positions.shape)
            np.testing.assert_allclose(new.positions - old.positions, shift, atol=1e-7)
    # The skin around each eyeball keeps its distance from the centre (lids stay on it).
    for side in (0, 1):
        d_old = np.linalg.norm(head.skin.positions - head.eyelids.centres[side], axis=1)
        d_new = np.linalg.norm(built.skin.positions - built.eyelids.centres[side], axis=1)
        near = d_old < 0.015
        assert np.abs(d_new[near] - d_old[near]).max() < 1e-4
        assert np.all(built.eyelids.clearance[side] <= d_new - 1e-6 + 1e-7)
    # Lashes are re-posed on the moved skin through their bindings.
    lashes = {p.name: p for p in built.parts}["lashes_left"]
    binding = {b.name: b for b in built.bindings}["lashes_left"]
    from pipeline.face import attach

    np.testing.assert_allclose(
        lashes.positions, attach.pose(binding, built.skin.positions[None])[0], atol=1e-7
    )


def test_skin_model_spans_light_to_dark_skin():
    luminance = [
        float(np.dot(identity.skin_rgb(m, 0.02), [0.2126, 0.7152, 0.0722]))
        for m in (0.012, 0.05, 0.12, 0.25, 0.43)
    ]
    assert all(a > b for a, b in zip(luminance, luminance[1:], strict=False))
    assert luminance[0] > 0.45 and luminance[-1] < 0.08
    for m in (0.012, 0.1, 0.43):
        r, g, b = identity.skin_rgb(m, 0.03)
        assert r > g > b  # skin is warm at every pigmentation
    # More blood: redder (green falls faster than red).
    pale, flushed = identity.skin_rgb(0.03, 0.005), identity.skin_rgb(0.03, 0.08)
    assert flushed[0] / flushed[1] > pale[0] / pale[1]


def test_iris_and_hair_models_give_blue_to_brown_and_blond_to_black():
    blue, brown = identity.iris_rgb(0.0, 0.0), identity.iris_rgb(1.5, 0.3)
    assert blue[2] > blue[0] and brown[0] > brown[2]
    blond, black = identity.hair_rgb(0.25, 0.05), identity.hair_rgb(8.0, 0.0)
    assert blond.mean() > 0.2 and black.max() < 0.03
    red = identity.hair_rgb(0.5, 2.5)
    assert red[0] > 2 * red[1]
    grey = identity.hair_rgb(8.0, 0.0, grey=0.6)
    assert grey.min() > 10 * black.max() and np.ptp(grey) < 0.05  # salt and pepper: grey
    aged = [identity.from_seed(seed) for seed in range(200)]
    assert all(p.hair_grey == 0.0 for p in aged if p.age < 45.0)
    assert max(p.hair_grey for p in aged) > 0.5


def test_hair_fraction_finds_hair_not_lips():
    skin = np.array([0.66, 0.35, 0.24], np.float32)
    hair = np.array([0.034, 0.019, 0.013], np.float32)
    lips = np.array([0.43, 0.12, 0.11], np.float32)
    image = np.stack([skin, hair, lips, 0.5 * skin + 0.5 * hair])[None]
    fraction = identity.hair_fraction(image, skin)[0]
    assert fraction[0] == 0.0 and fraction[1] == 1.0 and fraction[2] == 0.0
    assert 0.3 < fraction[3] < 1.0


def test_identity_recolours_skin_eyes_and_lashes(head):
    dark = identity.apply(head, person(melanin=0.4, hair_eumelanin=8.0, iris_eumelanin=3.0))
    light = identity.apply(
        head, person(melanin=0.012, hair_eumelanin=0.25, iris_eumelanin=0.0, iris_pheomelanin=0.0)
    )
    base = identity.linear_image(head.textures["skin_albedo"])
    assert dark.images["skin_albedo"].mean() < 0.35 * base.mean()
    assert light.images["skin_albedo"].mean() > base.mean()
    assert sum(dark.colours["lashes"]) < sum(light.colours["lashes"])
    eye_dark, eye_light = dark.images["eye_albedo"], light.images["eye_albedo"]
    iris_rows = slice(16, 36)  # the lat-long texture's top rows: pupil, then the iris
    assert eye_light[iris_rows, :, 2].mean() > eye_light[iris_rows, :, 0].mean()
    assert eye_dark[iris_rows].mean() < eye_light[iris_rows].mean()
    sclera = slice(eye_dark.shape[0] // 2, None)
    np.testing.assert_array_equal(eye_dark[sclera], eye_light[sclera])


def test_from_seed_covers_the_ranges():
    people = [identity.from_seed(seed) for seed in range(300)]
    melanin = np.array([p.melanin for p in people])
    assert (melanin < 0.03).sum() > 20 and (melanin > 0.2).sum() > 20
    for name in identity.SHAPE_FIELDS:
        values = np.array([getattr(p, name) for p in people])
        assert values.std() > 0.2, name
    # Every sample is a valid IdentityParams (its __post_init__ checks the ranges).
    with pytest.raises(ValueError, match="identity.melanin"):
        person(melanin=0.9)


def test_config_identity_seed_and_explicit_fields(tmp_path):
    text = "job: a\nexpression: {keyframes: [{time: 0, pose: neutral}]}\n"
    cfg = config.load(write_config(tmp_path, text + "head: {identity: {seed: 7, melanin: 0.3}}\n"))
    assert cfg.identity == Identity(seed=7, fields=(("melanin", 0.3),))
    assert identity.resolve(cfg.identity) == dataclasses.replace(identity.from_seed(7), melanin=0.3)
    cfg = config.load(write_config(tmp_path, text + "head: {identity: {jaw_width: 0.5}}\n"))
    assert identity.resolve(cfg.identity) == person(jaw_width=0.5)


def test_config_identity_errors_have_positions(tmp_path):
    text = (
        "job: a\nexpression: {keyframes: [{time: 0, pose: neutral}]}\n"
        "head:\n  identity: {seed: -1, melanin: 2, jaw_wdth: 0.1}\n"
    )
    with pytest.raises(ConfigError) as info:
        config.load(write_config(tmp_path, text))
    message = "\n".join(info.value.problems)
    assert ":4:" in message and "head.identity.seed" in message
    assert "head.identity.melanin" in message and "out of range" in message
    assert "did you mean 'jaw_width'" in message


def test_identity_rig_renders_its_albedo(head):
    from pipeline.render import render, scene

    dark = identity.apply(head, person(melanin=0.4))
    assert "bitmap" in scene.skin_bsdf(dark)["bsdf"]["base_color"] or "bitmap" in str(
        scene.skin_bsdf(dark)
    )
    cfg = config.load(HAPPINESS, {"resolution": (40, 40), "spp": 4})
    variant = render.select_variant("auto")
    means = []
    for built in (head, dark):
        frame = render.Renderer(built, cfg.camera, cfg.render, variant).frame(built.skin.positions)
        centre = frame.rgba[12:28, 12:28, :3]
        means.append(float(centre.mean()))
    assert means[1] < 0.5 * means[0]


def test_rig_build_applies_the_config_identity(tmp_path, head):
    text = HAPPINESS.read_text().replace("extends: base.yaml", f"extends: {REPO}/configs/base.yaml")
    path = tmp_path / "job.yaml"
    path.write_text(text + "\nhead: {identity: {seed: 3}}\n")
    built = rig.build(config.load(path))
    expected = identity.apply(head, identity.from_seed(3))
    np.testing.assert_array_equal(built.skin.positions, expected.skin.positions)
    assert built.asset_hash == expected.asset_hash != head.asset_hash


def test_identity_needs_landmarks(tmp_path):
    from helpers import make_toy_asset

    from pipeline.errors import AssetError

    cfg = config.load(write_config(tmp_path, asset=str(make_toy_asset(tmp_path / "a")), root="o"))
    toy = rig.build(cfg)
    if len(toy.landmarks.get("ibug68", [])) >= 68:
        pytest.skip("the toy asset has iBUG-68 landmarks")
    with pytest.raises(AssetError, match="iBUG-68"):
        identity.apply(toy, identity.from_seed(1))
