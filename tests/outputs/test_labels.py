"""Labels: 2D points are the projections of the 3D points, and sit on the rendered surface."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from helpers import make_toy_asset, write_config

from pipeline.app import cli
from pipeline.outputs import labels


def reproject(points3d: np.ndarray, cam: dict) -> np.ndarray:
    """Independent pinhole projection from the label's own camera record."""
    m = np.asarray(cam["world_from_camera"])
    rel = points3d - m[:3, 3]
    x, y, z = rel @ m[:3, 0], rel @ m[:3, 1], rel @ m[:3, 2]
    return np.column_stack([cam["cx"] + cam["fx"] * x / z, cam["cy"] - cam["fy"] * y / z])


def test_labels_file_projects_and_marks_visibility(tmp_path: Path):
    asset = make_toy_asset(tmp_path / "asset")
    meta = json.loads((asset / "landmarks.json").read_text())
    meta["named"]["back"] = int(
        np.argmin(
            np.loadtxt(asset / "skin.obj", usecols=(1, 2, 3), max_rows=2501, comments=("vt", "f"))[
                :, 2
            ]
        )
    )
    (asset / "landmarks.json").write_text(json.dumps(meta))
    path = write_config(tmp_path, asset=str(asset), root=str(tmp_path / "out"))
    assert cli.main([str(path), "--quiet", "--resolution", "64x64", "--spp", "16"]) == 0
    lines = (tmp_path / "out" / "toy" / "labels.jsonl").read_text().splitlines()
    assert len(lines) == 5
    label = json.loads(lines[2])
    assert label["frame"] == 3 and label["time"] == 0.5 and label["mapping"] == "thesis"
    named = label["landmarks"]["named"]
    assert named["names"] == ["nose_tip", "back"]
    points3d, points2d = np.array(named["points3d"]), np.array(named["points2d"])
    np.testing.assert_allclose(reproject(points3d, label["camera"]), points2d, atol=1e-3)
    assert named["visible"] == [True, False]
    # The nose tip of the toy sphere is straight ahead: the image centre.
    np.testing.assert_allclose(points2d[0], [32.0, 32.0], atol=1e-3)


def test_visibility_uses_depth_and_image_bounds():
    depth = np.full((4, 4), np.inf, np.float32)
    depth[1, 1] = 0.5
    pixels = np.array([[1.5, 1.5], [1.5, 1.5], [2.5, 2.5], [9.0, 1.0]])
    z = np.array([0.501, 0.6, 0.7, 0.5])
    np.testing.assert_array_equal(labels.visibility(pixels, z, depth), [True, False, True, False])


def test_mouth_corner_labels_sit_on_the_rendered_mouth_corners(tmp_path: Path):
    """On the real head at apex: each labelled 2D mouth corner lies on the rendered skin
    at its labelled depth, inside the rendered mask of its mouth-corner zone."""
    from helpers import REPO

    from pipeline.outputs import writers

    config = REPO / "configs" / "happiness.yaml"
    assert (
        cli.main(
            [
                str(config),
                "--quiet",
                "--frames",
                "12",
                "--resolution",
                "160x160",
                "--spp",
                "4",
                "--output",
                str(tmp_path),
            ]
        )
        == 0
    )
    label = json.loads((tmp_path / "happiness" / "labels.jsonl").read_text().splitlines()[0])
    exr = writers.read_exr(tmp_path / "happiness" / "exr" / "happiness.0012.exr")
    named = label["landmarks"]["named"]
    cam = label["camera"]
    for side in ("left", "right"):
        k = named["names"].index(f"mouth_corner_{side}")
        point3d = np.array(named["points3d"][k])
        x, y = named["points2d"][k]
        np.testing.assert_allclose(reproject(point3d[None], cam)[0], [x, y], atol=1e-3)
        assert named["visible"][k]
        col, row = int(x), int(y)
        z = (point3d - np.asarray(cam["world_from_camera"])[:3, 3]) @ np.asarray(
            cam["world_from_camera"]
        )[:3, 2]
        window = exr["depth.Z"][row - 1 : row + 2, col - 1 : col + 2]
        assert np.abs(window - z).min() < 0.003, (side, window, z)
        mask = exr[f"mask.mouth_corner_{side}"][row - 2 : row + 3, col - 2 : col + 3]
        assert mask.max() > 0.2, side
        # Subject's left is the image's right.
        assert (x > cam["cx"]) == (side == "left")


def test_identity_params_round_trip_through_json():
    from pipeline.config.person import BASE
    from pipeline.face import identity

    assert labels.identity_label(None) is None and labels.identity_from_label(None) is None
    for person in (BASE, identity.from_seed(3)):
        label = json.loads(json.dumps(labels.identity_label(person)))
        assert isinstance(label["targets"], dict) and label["age"] == person.age
        assert labels.identity_from_label(label) == person
