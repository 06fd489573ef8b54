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

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.config.person import IdentityParams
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


@dataclass(frozen=True)
class LabelInput:
    """What one frame's label reports: its AUs, emotion, camera, posed skin and depth."""

    index: int
    """0-based; the label says it 1-based."""
    time: float
    au_keys: tuple[str, ...]
    au_values: np.ndarray
    """``(A,)`` AU intensities, in ``au_keys`` order."""
    emotion: str
    mapping: str
    camera: Camera
    pose: np.ndarray
    """``(V, 3) float32`` posed skin, head space."""
    landmarks: dict[str, Any]
    """The asset's ``landmarks.json``."""
    depth: np.ndarray
    """``(H, W) float32`` rendered camera-space depth."""


def frame_label(frame: LabelInput) -> dict[str, Any]:
    """The label of one frame: a line of ``labels.jsonl``."""
    aus = zip(frame.au_keys, frame.au_values, strict=True)
    label: dict[str, Any] = {
        "frame": frame.index + 1,
        "time": round(frame.time, 6),
        "aus": {k: round(float(v), 6) for k, v in aus if v > 0},
        "emotion": frame.emotion,
        "mapping": frame.mapping,
        "camera": frame.camera.to_json(),
        "landmarks": {},
    }
    names = list(frame.landmarks.get("named", {}))
    for set_name, indices in landmark_sets(frame.landmarks).items():
        points = frame.pose[indices].astype(np.float64)
        pixels, z = frame.camera.project(points)
        entry = {
            "vertices": indices.tolist(),
            "points3d": np.round(points, 6).tolist(),
            "points2d": np.round(pixels, 3).tolist(),
            "visible": visibility(pixels, z, frame.depth).tolist(),
        }
        if set_name == "named":
            entry["names"] = names
        label["landmarks"][set_name] = entry
    return label


def identity_label(params: IdentityParams | None) -> dict[str, Any] | None:
    """A person as a label's ``identity_params``: every ``IdentityParams`` field, exact
    (so ``identity_from_label`` gives the same person back), ``targets`` as a
    ``{name: weight}`` mapping; None for the base head."""
    if params is None:
        return None
    out: dict[str, Any] = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    out["targets"] = dict(params.targets)
    return out


def identity_from_label(label: dict[str, Any] | None) -> IdentityParams | None:
    """The person of a label's ``identity_params`` (None: the base head)."""
    if label is None:
        return None
    return IdentityParams(**{**label, "targets": tuple(sorted(label["targets"].items()))})
