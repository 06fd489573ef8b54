"""Semantic segmentation: vertex regions, hit lookup, coverage of every head pixel."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import REPO

from pipeline import config
from pipeline.face import rig
from pipeline.jobs import runner
from pipeline.render import render, segmentation


def test_class_table_is_face_synthetics_compatible():
    ids = segmentation.CLASS_IDS
    # Face Synthetics ids where the classes coincide.
    expected = {"background": 0, "skin": 1, "nose": 2, "eye_right": 3, "eye_left": 4}
    expected.update(brow_right=5, brow_left=6, ear_right=7, ear_left=8, mouth_interior=9)
    expected.update(lip_upper=10, lip_lower=11, neck=12, hair=13)
    assert {k: ids[k] for k in expected} == expected
    assert len(set(ids.values())) == len(ids) == len(segmentation.CLASSES)
    colours = [c for _, _, c in segmentation.CLASSES]
    assert len(set(colours)) == len(colours)


def test_palette_png_round_trips_class_ids(tmp_path):
    ids = np.random.default_rng(0).choice(list(segmentation.CLASS_IDS.values()), (7, 9))
    path = tmp_path / "seg.png"
    path.write_bytes(segmentation.png_bytes(ids.astype(np.uint8)))
    np.testing.assert_array_equal(segmentation.read_png(path), ids)
    from PIL import Image

    with Image.open(path) as image:
        assert image.mode == "P"
        rgb = np.asarray(image.convert("RGB"))
    colour = dict((cid, c) for cid, _, c in segmentation.CLASSES)
    assert tuple(rgb[0, 0]) == colour[int(ids[0, 0])]


def _triangle_shape(name, role, classes, offset=0.0):
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32) + np.float32(offset)
    faces = np.array([[0, 1, 2]], np.uint32)
    return segmentation.Shape(name, role, positions, positions, faces, np.array(classes, np.uint8))


def test_classify_takes_the_shape_the_hit_lies_on_and_its_nearest_corner():
    skin = _triangle_shape("skin", "skin", [1, 2, 10])
    teeth = _triangle_shape("teeth_upper", "teeth", [23, 23, 23], offset=5.0)
    eyes = segmentation.EyeClasses(0.5, 0.1, {}, {})
    hits = np.zeros((1, 1, 4, 5), np.float32)
    hits[0, 0, 0] = [0, 0.1, 0.1, 0, 1]  # near corner 0 of the skin triangle
    hits[0, 0, 1] = [0, 0.8, 0.1, 0, 1]  # near corner 1
    hits[0, 0, 2] = [0, 5.1, 5.1, 5.0, 1]  # on the teeth triangle
    hits[0, 0, 3] = [0, 0, 0, 0, 0]  # nothing hit
    got = segmentation.classify(hits, [skin, teeth], eyes)
    assert got[0, 0].tolist() == [1, 2, 23, 0]


def test_eye_hits_are_sclera_iris_or_pupil_by_angle_from_the_gaze_axis():
    # One triangle of an "eyeball" centred at the origin, hit at three polar angles.
    angles = np.radians([5.0, 20.0, 60.0])
    points = np.stack([np.sin(angles), np.zeros(3), np.cos(angles)], 1).astype(np.float32)
    shapes = []
    hits = np.zeros((1, 1, 3, 5), np.float32)
    for k, p in enumerate(points):
        tri = np.array([p, p + [1e-3, 0, 0], p + [0, 1e-3, 0]], np.float32)
        faces = np.array([[0, 1, 2]], np.uint32)
        classes = np.full(3, segmentation.CLASS_IDS["eye_left"], np.uint8)
        shapes.append(segmentation.Shape(f"eye{k}", "eye", tri, tri, faces, classes))
        hits[0, 0, k] = [0, *p, 1]
    centres = {s.name: np.zeros(3) for s in shapes}
    eyes = segmentation.EyeClasses(
        np.radians(30.0), np.radians(10.0), centres, dict.fromkeys(centres, "left")
    )
    got = segmentation.classify(hits, shapes, eyes)[0, 0]
    ids = segmentation.CLASS_IDS
    assert got.tolist() == [ids["pupil_left"], ids["iris_left"], ids["eye_left"]]


def test_class_image_follows_alpha_and_fills_unsampled_edge_pixels():
    cover = np.zeros((segmentation.N_IDS, 1, 4), np.float32)
    cover[0, 0] = [1, 0, 0, 1]
    cover[2, 0, 1] = 1.0  # nose seen at pixel 1
    cover[10, 0, 2] = 1.0  # lip seen at pixel 2
    alpha = np.array([[0.0, 1.0, 0.5, 0.1]])  # pixel 3: the image saw a sliver, the hits not
    ids = segmentation.class_image(cover, alpha)
    assert ids[0].tolist() == [0, 2, 10, 10]


@pytest.fixture(scope="module")
def head():
    cfg = config.load(REPO / "configs" / "happiness.yaml", {"resolution": (64, 64), "spp": 4})
    return cfg, rig.build(cfg)


def test_skin_vertex_classes_put_landmarks_in_their_regions(head):
    _, the_rig = head
    classes = segmentation.rig_classes(the_rig)["skin"]
    ibug = np.asarray(the_rig.landmarks["ibug68"])
    ids = segmentation.CLASS_IDS
    assert classes[ibug[30]] == ids["nose"]  # nose tip
    assert classes[ibug[51]] == ids["lip_upper"] and classes[ibug[57]] == ids["lip_lower"]
    assert classes[ibug[19]] == ids["brow_right"] and classes[ibug[24]] == ids["brow_left"]
    top = int(np.argmax(the_rig.skin.positions[:, 1]))
    bottom = int(np.argmin(the_rig.skin.positions[:, 1]))
    assert classes[top] == ids["hair"] and classes[bottom] == ids["neck"]
    assert {ids["ear_left"], ids["ear_right"]} <= set(classes.tolist())


@pytest.mark.parametrize("yaw, max_depth", [(0.0, 3), (60.0, 3), (0.0, 5)])
def test_classes_cover_every_head_pixel(head, yaw, max_depth):
    cfg, the_rig = head
    expr = runner.job_expression(cfg, the_rig)
    posed = runner.pose_frames(the_rig, expr.factors[[expr.apex_frame]])
    cam = dataclasses.replace(cfg.camera, yaw=yaw)
    settings = dataclasses.replace(cfg.render, max_depth=max_depth)  # 5: corneas in the scene
    renderer = render.Renderer(the_rig, cam, settings, render.select_variant("auto"))
    if max_depth == 5:
        assert {"cornea_left", "cornea_right"} <= renderer.part_names
    parts = {name: p[0] for name, p in posed.parts.items()}
    frame = renderer.frame(posed.skin[0], cam, parts)
    hits = renderer.hit_samples(segmentation.HIT_SAMPLES)
    shapes = segmentation.shapes(
        the_rig, posed.skin[0], parts, segmentation.rig_classes(the_rig), renderer.part_names
    )
    cover = segmentation.coverage(
        segmentation.classify(hits, shapes, segmentation.eye_classes(the_rig))
    )
    ids = segmentation.class_image(cover, frame.rgba[..., 3])
    head_pixels = frame.rgba[..., 3] > 0
    assert head_pixels.sum() > 500
    assert (ids[head_pixels] != segmentation.BACKGROUND).all()
    assert (ids[~head_pixels] == segmentation.BACKGROUND).all()
    np.testing.assert_allclose(cover.sum(0), 1.0, atol=1e-6)
    seen = set(segmentation.counts(ids))
    assert {"skin", "nose", "hair", "neck", "lip_upper"} <= seen
    if yaw == 0.0:
        assert {"iris_left", "iris_right", "brow_left", "brow_right"} <= seen
    # Hit samples see what the shading samples see: most head pixels had a hit.
    assert (cover[1:].sum(0)[head_pixels] > 0).mean() > 0.95
