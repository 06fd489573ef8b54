"""Per-frame labels: what each frame shows, in numbers a dataset builder can trust.

Takes the frame's AU intensities, emotion label, camera, posed skin and depth
buffer; gives one JSON-ready dict per frame (a line of ``labels.jsonl``).

Landmarks are skin vertices picked on the asset (``landmarks.json``): ``ibug68`` in
the iBUG 300-W 68-point order (0-16 jaw line from the subject's right to left,
17-21 right brow, 22-26 left brow, 27-35 nose, 36-41 right eye, 42-47 left eye,
48-59 outer lip, 60-67 inner lip; "right" is the subject's right, on the image's
left) plus ``named`` points. 3D positions are head space (metres, posed), 2D are
pixel coordinates of ``pipeline.render.camera`` ((0, 0) = top-left corner of the image).
A landmark is visible when it lies inside the image and the rendered depth at its
pixel is not nearer than the landmark by more than ``VISIBILITY_TOLERANCE``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeline.render.camera import Camera

VISIBILITY_TOLERANCE = 0.004
"""Metres of depth by which a surface may lie in front of a landmark and still count
as the landmark's own surface (pixel footprint and normal interpolation)."""


def landmark_sets(landmarks: dict[str, Any]) -> dict[str, np.ndarray]:
    """Landmark sets of an asset as ``name -> (L,) int64`` vertex indices."""
    sets = {}
    if "ibug68" in landmarks:
        sets["ibug68"] = np.asarray(landmarks["ibug68"], np.int64)
    named = landmarks.get("named", {})
    if named:
        sets["named"] = np.asarray(list(named.values()), np.int64)
    return sets


def visibility(pixels: np.ndarray, z: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """``(L,) bool``: inside the image and not hidden behind nearer geometry.

    Parameters
    ----------
    pixels : (L, 2) float
        Pixel coordinates.
    z : (L,) float
        Camera-space depth of each landmark, metres.
    depth : (H, W) float32
        Rendered camera-space depth, +inf where nothing was hit.
    """
    height, width = depth.shape
    col = np.floor(pixels[:, 0]).astype(np.int64)
    row = np.floor(pixels[:, 1]).astype(np.int64)
    inside = (col >= 0) & (col < width) & (row >= 0) & (row < height) & (z > 0)
    seen = np.full(len(z), np.inf)
    seen[inside] = depth[row[inside], col[inside]]
    return inside & (seen >= z - VISIBILITY_TOLERANCE)


def frame_label(
    index: int,
    time: float,
    au_keys: tuple[str, ...],
    au_values: np.ndarray,
    emotion: str,
    mapping: str,
    camera: Camera,
    pose: np.ndarray,
    landmarks: dict[str, Any],
    depth: np.ndarray,
) -> dict[str, Any]:
    """The label of frame ``index`` (0-based; written 1-based).

    Parameters
    ----------
    au_values : (A,) float
        AU intensities of this frame, in ``au_keys`` order.
    pose : (V, 3) float32
        Posed skin, head space.
    depth : (H, W) float32
        Rendered camera-space depth.
    """
    label: dict[str, Any] = {
        "frame": index + 1,
        "time": round(time, 6),
        "aus": {k: round(float(v), 6) for k, v in zip(au_keys, au_values, strict=True) if v > 0},
        "emotion": emotion,
        "mapping": mapping,
        "camera": camera.to_json(),
        "landmarks": {},
    }
    names = list(landmarks.get("named", {}))
    for set_name, indices in landmark_sets(landmarks).items():
        points = pose[indices].astype(np.float64)
        pixels, z = camera.project(points)
        entry = {
            "vertices": indices.tolist(),
            "points3d": np.round(points, 6).tolist(),
            "points2d": np.round(pixels, 3).tolist(),
            "visible": visibility(pixels, z, depth).tolist(),
        }
        if set_name == "named":
            entry["names"] = names
        label["landmarks"][set_name] = entry
    return label
