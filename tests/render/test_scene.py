"""Scene-building helpers that need no render: camera placement, colours, textures."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from helpers import REPO

from pipeline.config import CameraConfig
from pipeline.render import camera, scene


def test_camera_origin_front_and_yaw_toward_subject_left():
    front = camera.camera_origin(CameraConfig(distance=1.0, target=(0.0, 0.0, 0.0)))
    np.testing.assert_allclose(front, [0.0, 0.0, 1.0], atol=1e-12)
    left = camera.camera_origin(CameraConfig(distance=1.0, yaw=90.0, target=(0.0, 0.0, 0.0)))
    np.testing.assert_allclose(left, [1.0, 0.0, 0.0], atol=1e-12)  # +X is the subject's left
    above = camera.camera_origin(CameraConfig(distance=2.0, pitch=30.0, target=(0.0, 0.1, 0.0)))
    np.testing.assert_allclose(above, [0.0, 0.1 + 1.0, 2.0 * np.cos(np.radians(30))], atol=1e-12)


def test_zone_colours_tint_only_influenced_vertices():
    influence = np.zeros((2, 4), np.float32)
    influence[0, 1] = 1.0
    influence[1, 2] = 0.5
    colours = scene.zone_colours(influence)
    np.testing.assert_allclose(colours[0], 0.6)
    np.testing.assert_allclose(colours[3], 0.6)
    np.testing.assert_allclose(colours[1], scene.ZONE_COLOURS[0])
    np.testing.assert_allclose(colours[2], 0.5 * 0.6 + 0.5 * scene.ZONE_COLOURS[1], atol=1e-6)


def test_wireframe_texture_draws_edges_in_uv_space():
    faces = np.array([[0, 1, 2]], np.uint32)
    uvs = np.float32([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9]])
    tex = scene.wireframe_texture(faces, uvs, size=64)
    assert tex.shape == (64, 64, 3)
    background = tex[5, 60, 0]
    # v = 0.1 is near the bottom row of the image (row 0 is v = 1).
    assert tex[int(0.9 * 64), 32, 0] < background
    assert tex[32, int(0.1 * 64), 0] < background
    assert tex[40, 20, 0] == pytest.approx(background)  # inside the triangle, off its edges


def test_wireframe_bitmap_is_dark_on_the_edges_where_mitsuba_samples_them():
    """Sampled as Mitsuba samples it, at the texcoords ``scene.mesh`` hands it, the
    wireframe base colour is dark halfway along an edge and clay grey at the point
    mirrored across v = 0.5 (a bitmap flipped upside down has it the other way round)."""
    import drjit as dr
    import mitsuba as mi

    from pipeline.face.records import MeshPart

    mi.set_variant("llvm_ad_rgb")
    faces = np.array([[0, 1, 2]], np.uint32)
    uvs = np.float32([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9]])  # an edge along v = 0.1
    part = MeshPart("skin", "skin", np.float32([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), faces, uvs)
    bsdf = scene.skin_bsdf(SimpleNamespace(skin=part), "wireframe")
    shape = scene.mesh(mi, part, bsdf)
    texcoords = np.array(mi.traverse(shape)["vertex_texcoords"]).reshape(-1, 2)
    on_edge = 0.5 * (texcoords[0] + texcoords[1])
    mirrored = np.array([on_edge[0], 1.0 - on_edge[1]])
    texture = mi.load_dict(bsdf["base_color"])

    def grey(uv) -> float:
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.uv = mi.Point2f(*map(float, uv))
        return float(np.array(texture.eval(si))[0].ravel()[0])

    assert grey(on_edge) < 0.5 * grey(mirrored)


def test_environment_map_is_brighter_above_and_has_key_lobe():
    env = scene.environment_map(64)
    assert env.shape == (32, 64, 3) and env.dtype == np.float32
    assert env[:16].mean() > 3 * env[16:].mean()
    row, col = np.unravel_index(np.argmax(env[..., 0]), env.shape[:2])
    assert row < 16  # above the horizon
    # The key lobe is toward the subject's right (-X): Mitsuba column u with
    # atan2(x, -z) / 2pi, so -X at elevation lies in the right half past the centre.
    assert 32 < col < 48


def test_light_sampling_weights_follow_power():
    lights = scene.LIGHTING["three-point"]
    key = next(light for light in lights if light.name == "key")
    fill = next(light for light in lights if light.name == "fill")
    assert key.power > fill.power > 0


def test_cornea_only_rendered_when_paths_are_long_enough(tmp_path):
    from dataclasses import replace

    from helpers import make_toy_asset, write_config

    from pipeline import config
    from pipeline.face import rig

    cfg = config.load(write_config(tmp_path, asset=str(make_toy_asset(tmp_path / "a")), root="o"))
    built = rig.build(cfg)
    cornea = replace(built.parts[0], name="cornea_left", role="cornea")
    with_cornea = replace(built, parts=built.parts + (cornea,))
    short = scene.rendered_parts(with_cornea, replace(cfg.render, max_depth=3))
    long = scene.rendered_parts(with_cornea, replace(cfg.render, max_depth=scene.CORNEA_MIN_DEPTH))
    assert "cornea_left" not in {p.name for p in short}
    assert "cornea_left" in {p.name for p in long}


def test_part_materials_by_role(tmp_path):
    from dataclasses import replace

    from helpers import make_toy_asset, write_config

    from pipeline import config
    from pipeline.face import rig

    cfg = config.load(write_config(tmp_path, asset=str(make_toy_asset(tmp_path / "a")), root="o"))
    built = rig.build(cfg)
    part = built.parts[0]
    lashes = scene.part_bsdf(replace(part, name="lashes_left", role="lashes"), built)
    assert lashes["type"] == "twosided"  # thin strands are seen from both sides
    teeth = replace(part, name="teeth_upper", role="teeth")
    assert scene.part_bsdf(teeth, built)["base_color"]["type"] == "rgb"
    textured = replace(built, textures={**built.textures, "teeth_albedo": tmp_path / "t.png"})
    assert scene.part_bsdf(teeth, textured)["base_color"]["filename"] == str(tmp_path / "t.png")
    # Without UVs a part cannot use its texture.
    bare = replace(teeth, uvs=None)
    assert scene.part_bsdf(bare, textured)["base_color"]["type"] == "rgb"
    mouth = scene.part_bsdf(replace(part, name="mouth_cavity", role="mouth"), built)
    assert min(mouth["base_color"]["value"]) >= 0.05  # dark red, not black
    assert scene.part_bsdf(teeth, built, mode="clay") is scene.CLAY


@pytest.mark.parametrize("lighting", ["three-point", "studio", "environment"])
def test_lighting_presets_keep_the_real_heads_skin_off_white_in_the_display_image(head, lighting):
    """Under every preset the display image keeps the lit skin's shading: at most 2 % of
    the frontal head's pixels reach 254 in red (the channel skin reflects most; a plain
    sRGB clip put 30 % there under three-point and 44 % under studio), and the face is
    not underexposed (median red at least 128)."""
    from pipeline import config
    from pipeline.outputs import writers
    from pipeline.render import render

    settings = {"resolution": (96, 96), "spp": 16, "lighting": lighting, "denoise": False}
    cfg = config.load(REPO / "configs" / "happiness.yaml", settings)
    renderer = render.Renderer(head, cfg.camera, cfg.render, render.select_variant("llvm"))
    frame = renderer.frame(head.skin.positions)
    head = frame.rgba[..., 3] > 0.99
    red = writers.display_from_linear(frame.rgba[..., :3])[..., 0][head]
    assert red.size > 0.3 * 96 * 96
    assert (red >= 254).mean() <= 0.02, f"{lighting}: {(red >= 254).mean():.1%} at white"
    assert np.median(red) >= 128, f"{lighting}: median red {np.median(red)}"
