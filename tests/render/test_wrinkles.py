"""Expression wrinkles: the baked layers, the AU -> layer weights, the in-place blend, renders."""

from __future__ import annotations

import dataclasses
import json

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest
from helpers import HEAD_ASSET, REPO

from pipeline import config
from pipeline.assets import bake, uv
from pipeline.assets import wrinkles as bake_wrinkles
from pipeline.face import rig
from pipeline.render import camera, render, wrinkles

pytestmark = pytest.mark.skipif(
    not (HEAD_ASSET / bake_wrinkles.FILE).is_file(), reason="the head asset has no wrinkle maps"
)
LEFT = 0.0015  # bake_wrinkles.MIDLINE: texels within this of x = 0 belong to both sides


@pytest.fixture(scope="module")
def maps() -> wrinkles.WrinkleMaps:
    return wrinkles.load_maps(HEAD_ASSET / bake_wrinkles.FILE)


@pytest.fixture(scope="module")
def base(maps) -> np.ndarray:
    textures = {"skin_normal": HEAD_ASSET / "skin_normal.png"}
    return wrinkles.base_texture(textures, "textured", maps.size)


@pytest.fixture(scope="module")
def texel_points(maps) -> np.ndarray:
    """Rest-pose head-space point under every texel of the normal map, ``(S*S, 3)``, NaN
    where no skin maps (rasterised exactly as the bake does)."""
    import trimesh

    skin = trimesh.load(HEAD_ASSET / "skin.obj", process=False, maintain_order=True)
    positions = np.asarray(skin.vertices, np.float32)
    faces = np.asarray(skin.faces, np.uint32)
    uvs = np.asarray(skin.visual.uv, np.float32)
    prio = np.linalg.norm(positions[faces].mean(axis=1) - np.array(uv.PROJECTION_CENTRE), axis=1)
    ts = bake.rasterize(uvs, faces, maps.size, prio)
    out = np.full((maps.size * maps.size, 3), np.nan)
    out[ts.rows * maps.size + ts.cols] = ts.interpolate(faces, positions)
    return out


def texture_blender(base: np.ndarray, maps, variant: str = "llvm_ad_rgb"):
    """A bare bitmap texture holding ``base`` and its blender (no scene needed)."""
    mi.set_variant(variant)
    texture = mi.load_dict({"type": "bitmap", "bitmap": mi.Bitmap(base), "raw": True})
    params = mi.traverse(texture)
    return params, wrinkles.Blender(params, wrinkles.pack(maps, base), key="data")


def blended(aus: dict[str, float], base, maps, variant: str = "llvm_ad_rgb") -> np.ndarray:
    params, blender = texture_blender(base, maps, variant)
    blender.set(wrinkles.layer_weights(aus))
    params.update()
    return np.array(params["data"], np.float32)


def changed_texels(texture: np.ndarray, base: np.ndarray) -> np.ndarray:
    return np.flatnonzero(np.abs(texture - base).reshape(-1, 3).max(axis=1) > 0)


def test01_bake_and_blend_list_the_same_layers(maps):
    assert tuple(bake_wrinkles.LAYER_HEIGHTS) == wrinkles.LAYERS
    assert sorted(maps.index) == sorted(wrinkles.LAYERS)
    for name in wrinkles.LAYERS:
        assert len(maps.index[name]) > 1000, name
        assert np.all(np.diff(maps.index[name]) > 0)  # sorted, one entry per texel
        assert maps.delta[name].shape == (len(maps.index[name]), 2)
        # A crease tilts the normal by at most ~55 deg (offset 0.7): no spikes from kinks.
        assert 0.02 < np.abs(maps.delta[name]).max() < 0.7, name


def test02_asset_lists_the_wrinkle_file_baked_from_its_skin():
    meta = json.loads((HEAD_ASSET / "asset.json").read_text())
    assert meta["textures"]["skin_wrinkles"] == bake_wrinkles.FILE
    with np.load(HEAD_ASSET / bake_wrinkles.FILE) as data:
        source = data["source"].tobytes().decode()
    # A skin or landmarks rebuilt without `python -m pipeline.assets wrinkles` fails here.
    assert source == bake_wrinkles.source_digest(HEAD_ASSET)


def test03_weights_zero_at_neutral_and_grow_with_intensity():
    assert not wrinkles.layer_weights({}).any()
    assert not wrinkles.layer_weights({"AU1": 0.0, "L12": 0.0}).any()
    k = wrinkles.LAYERS.index("forehead_medial")
    values = [wrinkles.layer_weights({"AU1": i})[:, k] for i in (0.2, 0.5, 1.0)]
    assert values[0][0] < values[1][0] < values[2][0] == 1.0
    np.testing.assert_array_equal(values[1][0], values[1][1])  # bilateral: both sides
    # A broad smile creases the eye corners, a slight one does not.
    crow = wrinkles.LAYERS.index("crow_feet")
    assert wrinkles.layer_weights({"AU12": 0.4})[0, crow] == 0.0
    assert wrinkles.layer_weights({"AU12": 1.0})[0, crow] > 0.5


def test04_unilateral_au_weights_its_side_only():
    w = wrinkles.layer_weights({"L12": 1.0, "R4": 0.5})
    naso, glabella = wrinkles.LAYERS.index("nasolabial"), wrinkles.LAYERS.index("glabella")
    assert w[0, naso] > 0 and w[1, naso] == 0
    assert w[1, glabella] > 0 and w[0, glabella] == 0
    both = wrinkles.layer_weights({"AU12": 0.5, "L12": 0.5})
    assert both[0, naso] > both[1, naso] > 0


def test05_neutral_leaves_the_base_map_bit_for_bit(base, maps):
    params, blender = texture_blender(base, maps)
    np.testing.assert_array_equal(np.array(params["data"]), base)
    blender.set(wrinkles.layer_weights({"AU4": 1.0}))
    params.update()
    assert not np.array_equal(np.array(params["data"]), base)
    blender.set(wrinkles.layer_weights({}))  # back to neutral: exactly the base again
    params.update()
    np.testing.assert_array_equal(np.array(params["data"]), base)


def test06_offset_grows_linearly_with_intensity(base, maps):
    offsets = [np.abs(blended({"AU2": i}, base, maps) - base).sum() for i in (0.25, 0.5, 1.0)]
    assert offsets[0] > 0
    np.testing.assert_allclose(offsets[1] / offsets[0], 2.0, rtol=1e-3)
    np.testing.assert_allclose(offsets[2] / offsets[1], 2.0, rtol=1e-3)
    # Only red and green move: the blue channel (the normal's z) stays the base's.
    texture = blended({"AU1": 1.0, "AU9": 1.0}, base, maps)
    np.testing.assert_array_equal(texture[..., 2], base[..., 2])


REGIONS = {
    # layer -> bounds of (|x|, y) in metres its texels must lie in (rest pose)
    "forehead_medial": ((0.0, 0.035), (0.025, 0.085)),
    "forehead_lateral": ((0.008, 0.075), (0.025, 0.085)),
    "glabella": ((0.0, 0.026), (-0.002, 0.047)),
    "crow_feet": ((0.040, 0.080), (-0.022, 0.018)),
    "lower_lid": ((0.014, 0.060), (-0.022, 0.006)),
    "nose": ((0.0, 0.021), (-0.027, 0.013)),  # AU 9 lines reach the nasal root (11.7 mm)
    "nasolabial": ((0.006, 0.060), (-0.095, -0.020)),
    "chin": ((0.0, 0.031), (-0.123, -0.068)),  # the crease under the lower lip reaches -69.7 mm
    "lips": ((0.0, 0.060), (-0.085, -0.041)),
}


@pytest.mark.parametrize("layer", wrinkles.LAYERS)
def test07_each_layer_creases_its_region_only(layer, base, maps, texel_points):
    (x0, x1), (y0, y1) = REGIONS[layer]
    params, blender = texture_blender(base, maps)
    weights = np.zeros((2, len(wrinkles.LAYERS)), np.float32)
    weights[:, wrinkles.LAYERS.index(layer)] = 1.0
    blender.set(weights)
    params.update()
    changed = changed_texels(np.array(params["data"]), base)
    assert len(changed) > 500
    points = texel_points[changed]
    assert not np.isnan(points).any()  # every changed texel is skin
    ax = np.abs(points[:, 0])
    inside = (ax >= x0) & (ax <= x1) & (points[:, 1] >= y0) & (points[:, 1] <= y1)
    outside = np.round(points[~inside][:3] * 1000, 1).tolist()
    assert inside.all(), f"{(~inside).sum()} texels outside the {layer} region, e.g. {outside} mm"
    assert (points[:, 2] > 0.03).all()  # on the face, not the back of the head


@pytest.mark.parametrize(
    ("aus", "layers"),
    [({"AU1": 1.0, "AU2": 1.0}, {"forehead_medial", "forehead_lateral"}),
     ({"AU4": 1.0}, {"glabella"}),
     ({"AU6": 1.0}, {"crow_feet", "lower_lid"}),
     ({"AU9": 1.0}, {"nose", "nasolabial"}),
     ({"AU17": 1.0}, {"chin"}),
     ({"AU23": 1.0}, {"lips"})],
)  # fmt: skip
def test07b_each_au_reaches_only_its_layers(aus, layers, base, maps):
    changed = set(changed_texels(blended(aus, base, maps), base))
    own = set(np.concatenate([maps.index[name] for name in layers]))
    assert changed and changed <= own


def test08_left_au_creases_the_left_side_only(base, maps, texel_points):
    changed = changed_texels(blended({"L6": 1.0, "L12": 1.0, "L4": 1.0}, base, maps), base)
    x = texel_points[changed, 0]
    assert len(changed) > 1000 and (x > -LEFT).all()
    right = changed_texels(blended({"R6": 1.0}, base, maps), base)
    assert (texel_points[right, 0] < LEFT).all()


def test09_blend_compiles_no_kernel_after_the_first_frame(base, maps):
    params, blender = texture_blender(base, maps)
    blender.set(wrinkles.layer_weights({"AU1": 0.3, "AU12": 0.9}))
    params.update()
    dr.eval(params["data"])
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()  # clear
        for aus in ({"AU4": 0.7, "L12": 1.0}, {"AU17": 0.2, "AU9": 0.6}):
            blender.set(wrinkles.layer_weights(aus))
            params.update()
            dr.eval(params["data"])
        history = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    launched = [k for k in history if k["type"] == dr.KernelType.JIT]
    assert launched, "the blend launched no kernel"
    assert all(k["cache_hit"] for k in launched), launched


def test10_scalar_variant_blends_the_same(base, maps):
    if "scalar_rgb" not in mi.variants():
        pytest.skip("no scalar variant")
    aus = {"AU1": 0.6, "L6": 1.0, "AU23": 0.4}
    jit = blended(aus, base, maps, "llvm_ad_rgb")
    scalar = blended(aus, base, maps, "scalar_rgb")
    np.testing.assert_allclose(scalar, jit, atol=2e-6)


def _scene(mode: str):
    cfg = config.load(REPO / "configs" / "happiness.yaml", {"resolution": (96, 96), "spp": 4})
    cfg = dataclasses.replace(cfg, render=dataclasses.replace(cfg.render, mode=mode))
    built = rig.build(cfg)
    return cfg, built, render.Renderer(built, cfg.camera, cfg.render, render.select_variant("llvm"))


def _pixel_box(cfg, built, marks: list[int], half: float) -> tuple[slice, slice]:
    cam = camera.build(cfg.camera, cfg.render.resolution)
    centre = built.skin.positions[np.asarray(built.landmarks["ibug68"])[marks]].mean(axis=0)
    pixels, _ = cam.project(np.stack([centre, centre + np.array([half, half, 0.0])]))
    (cx, cy), (ex, ey) = pixels
    rx, ry = int(abs(ex - cx)) + 1, int(abs(ey - cy)) + 1
    return slice(int(cy) - ry, int(cy) + ry), slice(int(cx) - rx, int(cx) + rx)


@pytest.mark.parametrize("mode", ["textured", "clay"])
def test11_wrinkles_change_the_rendered_region(mode):
    cfg, built, renderer = _scene(mode)
    pose = built.skin.positions  # same geometry: only the normal map differs
    neutral = renderer.frame(pose).rgba[..., :3]
    # Up to float rounding: a re-uploaded mesh gets a multi-threaded BVH rebuild.
    np.testing.assert_allclose(renderer.frame(pose, aus={}).rgba[..., :3], neutral, atol=1e-5)
    creased = renderer.frame(pose, aus={"AU1": 1.0, "AU2": 1.0}).rgba[..., :3]
    diff = np.abs(creased - neutral).max(axis=2)
    forehead = _pixel_box(cfg, built, [19, 24], 0.03)
    forehead = (slice(forehead[0].start - 8, forehead[0].start), forehead[1])  # above brows
    chin = _pixel_box(cfg, built, [8, 57], 0.012)
    # Clay's grey crease shading: 0.026 at most above the brows (textured: 0.12); 0.03
    # was met only with the old renders' sampling noise on top.
    assert diff[forehead].max() > 0.02 and (diff[forehead] > 0.01).sum() > 10
    # Light that bounced off the forehead may reach the chin: a trace, no crease.
    assert diff[chin].max() < 0.01
