"""Rendering: variant choice, per-frame updates of one scene, AOVs, masks, denoising."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import drjit as dr
import numpy as np
import pytest
from helpers import REPO, job_files, make_toy_asset, write_config

from pipeline import config
from pipeline.deform import deform
from pipeline.errors import RenderError
from pipeline.face import rig
from pipeline.motion import expression
from pipeline.render import render


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    folder = tmp_path_factory.mktemp("toy")
    path = write_config(
        folder, asset=str(make_toy_asset(folder / "asset")), root=str(folder / "out")
    )
    cfg = config.load(path, {"resolution": (48, 48)})
    return cfg, rig.build(cfg)


def test_auto_variant_prefers_jit_backends():
    variant = render.select_variant("auto")
    expected = "cuda_ad_rgb" if dr.has_backend(dr.JitBackend.CUDA) else "llvm_ad_rgb"
    assert variant == expected


@pytest.mark.skipif(dr.has_backend(dr.JitBackend.CUDA), reason="this machine has CUDA")
def test_requesting_missing_cuda_is_a_clear_error():
    with pytest.raises(RenderError, match="cuda_ad_rgb' is not usable here"):
        render.select_variant("cuda")


def test_frame_layers_shapes_and_background(toy):
    cfg, built = toy
    renderer = render.Renderer(
        built, cfg.camera, cfg.render, render.select_variant("auto"), with_masks=True
    )
    frame = renderer.frame(built.skin.positions)
    assert frame.rgba.shape == (48, 48, 4) and frame.albedo.shape == (48, 48, 3)
    corner = (0, 0)
    assert frame.rgba[corner][3] == 0 and np.isinf(frame.depth[corner])
    centre = (24, 24)
    assert frame.rgba[centre][3] == pytest.approx(1.0)
    # Camera at 0.6 m from the sphere centre, radius 0.1: the nearest point is 0.5 m away.
    assert frame.depth[centre] == pytest.approx(0.5, abs=0.002)
    np.testing.assert_allclose(frame.normal[centre], [0, 0, 1], atol=0.1)
    composited = frame.composited((0.2, 0.3, 0.4))
    np.testing.assert_allclose(composited[corner], [0.2, 0.3, 0.4], atol=1e-6)


def test_masks_mark_the_zone_pixels_only(toy):
    cfg, built = toy
    renderer = render.Renderer(
        built, cfg.camera, cfg.render, render.select_variant("auto"), with_masks=True
    )
    masks = renderer.frame(built.skin.positions).masks
    assert set(masks) == {"brow", "corner"}
    brow = masks["brow"]
    assert 0.0 <= brow.min() and brow.max() == pytest.approx(1.0)
    rows, cols = np.nonzero(brow > 0.5)
    # The brow zone (up 0.02..0.06 m, |x| < 0.04 m) lies above the centre, straddling it.
    assert rows.max() < 24 and cols.min() < 24 < cols.max()
    rows, cols = np.nonzero(masks["corner"] > 0.5)
    assert rows.min() > 24 and cols.min() > 24  # below centre, on the subject's left (image right)


def test_scene_is_reused_and_same_pose_renders_same_pixels(toy):
    cfg, built = toy
    renderer = render.Renderer(built, cfg.camera, cfg.render, render.select_variant("auto"))
    factors = expression.evaluate(cfg.keyframes, built.channel_names, cfg.n_frames, cfg.fps).factors
    poses = deform.zones(built.skin.positions, built.zone_weights, built.zone_basis, factors)
    first = renderer.frame(poses[2]).rgba
    renderer.frame(poses[0])
    again = renderer.frame(poses[2]).rgba
    # Equal up to float rounding: the rebuilt acceleration structure is built on
    # several threads, so a hit point can differ in its last bit (seen on 2-core CI).
    np.testing.assert_allclose(first, again, rtol=0, atol=1e-5)
    assert np.abs(first - renderer.frame(poses[0]).rgba).max() > 0.01


def test_denoise_brings_low_spp_closer_to_reference(toy):
    cfg, built = toy
    variant = render.select_variant("auto")
    settings = cfg.render
    reference = (
        render.Renderer(built, cfg.camera, dataclasses.replace(settings, spp=256), variant)
        .frame(built.skin.positions)
        .rgba[..., :3]
    )
    # 1 spp: with every light sampled at each vertex (pipeline.render.integrator) the toy's 4-spp
    # frame is already within OIDN's own error at 48^2 (RMSE 0.016 noisy, 0.019 denoised;
    # 1 spp: 0.064 and 0.034).
    noisy_cfg = dataclasses.replace(settings, spp=1)
    noisy = render.Renderer(built, cfg.camera, noisy_cfg, variant).frame(built.skin.positions)
    denoised_cfg = dataclasses.replace(settings, spp=1, denoise=True)
    denoised = render.Renderer(built, cfg.camera, denoised_cfg, variant).frame(built.skin.positions)
    error = lambda image: float(np.sqrt(np.mean((image[..., :3] - reference) ** 2)))  # noqa: E731
    assert error(denoised.rgba) < 0.8 * error(noisy.rgba)
    assert "denoise" in denoised.timings


@pytest.fixture(scope="module")
def happiness():
    cfg = config.load(REPO / "configs" / "happiness.yaml", {"resolution": (96, 96), "spp": 16})
    built = rig.build(cfg)
    return cfg, built


def test_apex_differs_from_neutral_at_mouth_corners_only(happiness):
    cfg, built = happiness
    factors = expression.evaluate(cfg.keyframes, built.channel_names, cfg.n_frames, cfg.fps).factors
    apex_index = int(np.argmax(factors.sum(1)))
    both = factors[[0, apex_index]]
    posed = deform.apply(built, both)
    renderer = render.Renderer(
        built, cfg.camera, cfg.render, render.select_variant("auto"), with_masks=True
    )
    neutral, apex = (
        renderer.frame(posed.skin[t], parts={k: v[t] for k, v in posed.parts.items()})
        for t in (0, 1)
    )
    changed = np.abs(apex.rgba[..., :3] - neutral.rgba[..., :3]).max(-1) > 0.02
    background = (neutral.rgba[..., 3] == 0) & (apex.rgba[..., 3] == 0)
    np.testing.assert_array_equal(apex.rgba[background], neutral.rgba[background])
    # Pixels near a mouth-corner zone change.
    corners = sum(
        neutral.masks[name] for name in built.channel_names if name.startswith("mouth_corner")
    )
    near = _dilate(corners > 0, 3)
    assert changed[near].mean() > 0.15
    # Far from every channel the apex drives nothing changes beyond noise-free equality
    # (same seed, same pixels).
    driven = [name for name, f in zip(built.channel_names, both[1], strict=True) if f > 0]
    weight = sum(neutral.masks[name] for name in driven if name in neutral.masks)
    any_zone = _dilate(weight > 0.02, 4)
    far = ~any_zone & ~background
    assert far.sum() > 100, far.sum()  # the scalp, ears and neck are left to check
    assert changed[far].mean() < 0.02


def _dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    out = mask.copy()
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            out |= np.roll(np.roll(mask, dy, 0), dx, 1)
    return out


def test_exr_of_cli_run_reopens_with_documented_channels(tmp_path: Path, toy):
    from pipeline.app import cli
    from pipeline.outputs import writers

    cfg, _ = toy
    assert cli.main([cfg.source, "--quiet", "--frames", "2", "--output", str(tmp_path)]) == 0
    channels = writers.read_exr(tmp_path / "toy" / "exr" / "toy.0002.exr")
    expected = {*writers.EXR_LAYERS, "mask.brow", "mask.corner"}
    assert set(channels) == expected


def test_scalar_variant_renders_the_same_scene(toy):
    cfg, built = toy
    frames = {}
    for variant in ("scalar_rgb", render.select_variant("auto")):
        renderer = render.Renderer(built, cfg.camera, cfg.render, variant, with_masks=True)
        frames[variant] = renderer.frame(built.skin.positions)
    scalar, jit = frames["scalar_rgb"], frames[render.select_variant("auto")]
    # Same silhouette up to edge pixels, where 4 samples land differently.
    assert np.mean((scalar.rgba[..., 3] > 0.5) != (jit.rgba[..., 3] > 0.5)) < 0.02
    assert scalar.rgba[..., :3].mean() == pytest.approx(jit.rgba[..., :3].mean(), rel=0.1)
    assert set(scalar.masks) == set(jit.masks)
    np.testing.assert_allclose(scalar.masks["brow"].mean(), jit.masks["brow"].mean(), rtol=0.1)


def test_per_frame_parameter_updates_and_unchanged_parts(toy):
    """``updates`` reach the scene before the render; a pose that did not change is not
    uploaded again (and renders the same pixels)."""
    cfg, built = toy
    renderer = render.Renderer(built, cfg.camera, cfg.render, render.select_variant("auto"))
    key = "key.emitter.radiance.value"
    assert key in renderer.params.keys()
    before = renderer.frame(built.skin.positions)
    uploaded = renderer._uploaded[render.scene.SKIN_POSITIONS]
    brighter = renderer.frame(built.skin.positions, updates={key: renderer.params[key] * 2.0})
    assert renderer._uploaded[render.scene.SKIN_POSITIONS] is uploaded
    assert brighter.rgba[..., :3].mean() > 1.2 * before.rgba[..., :3].mean()
    np.testing.assert_array_equal(brighter.rgba[..., 3], before.rgba[..., 3])


RENDER_WITH_THREADS = """
import sys
import drjit as dr
from pipeline.app.cli import main
if sys.argv[1] != "default":
    dr.set_thread_count(int(sys.argv[1]))
sys.exit(main(sys.argv[2:]))
"""


def test_frames_are_byte_identical_across_processes_and_thread_counts(tmp_path):
    """The real head's frame 19 (the smile easing out) changed one RGBA pixel from run to
    run while the scene's first BVH was built on several threads."""
    jobs = {}
    for threads in ("1", "2", "default"):
        out = tmp_path / threads
        args = ["configs/happiness.yaml", "--frames", "19", "--resolution", "128x128"]
        args += ["--spp", "8", "--output", str(out), "--quiet"]
        run = subprocess.run(
            [sys.executable, "-c", RENDER_WITH_THREADS, threads, *args],
            cwd=REPO,
            capture_output=True,
            text=True,
        )
        assert run.returncode == 0, run.stderr
        jobs[threads] = job_files(out / "happiness")
    assert any(name.startswith("exr/") for name in jobs["1"])
    for threads in ("2", "default"):
        differ = sorted(name for name in jobs["1"] if jobs[threads].get(name) != jobs["1"][name])
        assert not differ, f"{threads} threads: {differ}"


def test_strand_hair_renders_in_every_layer_and_mode(happiness):
    """A groom is in the picture, its albedo and normal layers and the segmentation; clay
    shows it grey; set_grooms swaps a same-sized groom in (its pigment included) and
    refuses one of another size."""
    from pipeline.config.person import BASE, Grooming
    from pipeline.face import hair
    from pipeline.render import segmentation

    cfg, built = happiness
    small = dataclasses.replace(cfg.render, resolution=(48, 48), spp=4)
    groom = Grooming(hair="bob", seed=1, density=0.08)
    groomed = hair.groomed(built, groom, BASE)
    variant = render.select_variant("auto")
    bald = render.Renderer(built, cfg.camera, small, variant).frame(built.skin.positions)
    renderer = render.Renderer(groomed, cfg.camera, small, variant)
    hairy = renderer.frame(groomed.skin.positions)
    # The bob's sides hang past the cheeks: coverage where the bald head had none.
    assert (hairy.rgba[..., 3] > 0.5).sum() > (bald.rgba[..., 3] > 0.5).sum() + 20
    grew = (hairy.rgba[..., 3] > 0.5) & (bald.rgba[..., 3] < 0.01)
    # Strands' normals (shorter than 1 where a pixel's samples partly missed them).
    assert np.linalg.norm(hairy.normal[grew], axis=-1).min() > 0.2
    assert hairy.albedo[grew].max() > 0.0
    hits = renderer.hit_samples(1)
    shapes = segmentation.shapes(
        groomed, groomed.skin.positions, {}, segmentation.rig_classes(groomed), renderer.part_names
    )
    strands = segmentation.strand_shapes(groomed, {})
    ids = segmentation.classify(hits, shapes, segmentation.eye_classes(groomed), strands)[0]
    assert (ids[grew] == segmentation.CLASS_IDS["hair"]).mean() > 0.9
    clay = render.Renderer(groomed, cfg.camera, dataclasses.replace(small, mode="clay"), variant)
    grey = clay.frame(groomed.skin.positions).albedo[grew]
    assert np.allclose(grey, grey[:, :1], atol=1e-3)  # no colour
    blond = dataclasses.replace(BASE, hair_eumelanin=0.3)
    renderer.set_grooms(hair.groomed(built, groom, blond))
    lighter = renderer.frame(groomed.skin.positions).rgba[grew, :3].mean()
    assert lighter > 1.5 * hairy.rgba[grew, :3].mean()
    with pytest.raises(RenderError, match="the scene holds grooms"):
        renderer.set_grooms(hair.groomed(built, dataclasses.replace(groom, density=0.1), BASE))
