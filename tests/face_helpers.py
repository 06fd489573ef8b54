"""A mirror-symmetric toy *face* asset for mechanism tests: the UV-sphere head of
``helpers`` plus what the default mechanisms need (iBUG-68 landmarks, eye centres, a
jaw hinge, jaw/lid/lip groups with weights, lower teeth).

The ellipsoid (the helpers' sphere of radius 0.1 m, stretched along y) has a vertex
column on x = 0 and is symmetric under x -> -x, so mirrored landmarks land on mirrored
vertices and paired muscles can be compared vertex for vertex.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from helpers import make_toy_asset, uv_sphere, write_obj

RADIUS = 0.1
STRETCH = 1.4
"""The head is the sphere stretched 1.4x along y: a face-like front down to the chin."""
EYE_X, EYE_RADIUS = 0.032, 0.012
EYE_Z = float(np.sqrt(RADIUS**2 - EYE_X**2)) - EYE_RADIUS - 0.0015
HINGE = (0.0, -0.03, 0.0)


def ibug_xy() -> np.ndarray:
    """(68, 2) canonical frontal (x, up) of the iBUG-68 points, metres, mirror-symmetric."""
    t = np.pi * np.arange(17) / 16
    jaw = np.stack([-0.065 * np.cos(t), -0.01 - 0.1 * np.sin(t)], 1)
    brow_r = np.stack([np.linspace(-0.055, -0.012, 5), [0.022, 0.027, 0.028, 0.027, 0.024]], 1)
    brow_l = brow_r[::-1] * [-1, 1]
    bridge = np.stack([np.zeros(4), [0.005, -0.007, -0.018, -0.03]], 1)
    nostrils = np.stack([[-0.015, -0.008, 0.0, 0.008, 0.015], np.full(5, -0.04)], 1)
    eye_r = np.array(
        [
            [-0.046, 0.0],
            [-0.037, 0.005],
            [-0.026, 0.005],
            [-0.017, 0.0],
            [-0.026, -0.005],
            [-0.037, -0.005],
        ]
    )
    eye_l = eye_r[[3, 2, 1, 0, 5, 4]] * [-1, 1]
    outer = np.array(
        [
            [-0.025, -0.055],
            [-0.016, -0.049],
            [-0.007, -0.047],
            [0.0, -0.048],
            [0.007, -0.047],
            [0.016, -0.049],
            [0.025, -0.055],
            [0.016, -0.062],
            [0.007, -0.065],
            [0.0, -0.066],
            [-0.007, -0.065],
            [-0.016, -0.062],
        ]
    )
    inner = np.array(
        [
            [-0.021, -0.0552],
            [-0.01, -0.054],
            [0.0, -0.054],
            [0.01, -0.054],
            [0.021, -0.0552],
            [0.01, -0.056],
            [0.0, -0.056],
            [-0.01, -0.056],
        ]
    )
    return np.concatenate([jaw, brow_r, brow_l, bridge, nostrils, eye_r, eye_l, outer, inner])


def smooth(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def face_groups(p: np.ndarray) -> dict[str, np.ndarray]:
    """Dense weights (V,) of the groups the default mechanisms use."""
    x, y, z = p[:, 0].astype(np.float64), p[:, 1].astype(np.float64), p[:, 2].astype(np.float64)
    front = smooth((z - 0.02) / 0.03)
    out = {
        "jaw": smooth((-0.0552 - y) / 0.006) * front * smooth((0.07 - np.abs(x)) / 0.02),
        "lip_upper": ((y > -0.0552) & (y < -0.045) & (np.abs(x) < 0.025) & (z > 0.05)) * 1.0,
        "lip_lower": ((y < -0.0552) & (y > -0.068) & (np.abs(x) < 0.025) & (z > 0.05)) * 1.0,
        "chin": ((y < -0.075) & (np.abs(x) < 0.03) & (z > 0.04)) * 1.0,
        "nose": ((np.abs(x) < 0.012) & (y > -0.042) & (y < 0.0) & (z > 0.09)) * 1.0,
    }
    for side, tag in ((1, "left"), (-1, "right")):
        dx = np.abs(x - side * EYE_X)
        across = smooth((0.018 - dx) / 0.006)
        out[f"upper_lid_{tag}"] = across * smooth((0.014 - y) / 0.008) * (y > 0) * front
        out[f"lower_lid_{tag}"] = across * smooth((y + 0.012) / 0.006) * (y <= 0) * front
    return {k: np.clip(v, 0, 1) for k, v in out.items()}


def make_face_asset(folder: Path, rows: int = 60, cols: int = 90) -> Path:
    """Write the toy face into ``folder`` (textures from ``helpers.make_toy_asset``)."""
    make_toy_asset(folder)
    positions, faces, uvs = uv_sphere(RADIUS, rows, cols)
    positions = positions * np.float32([1.0, STRETCH, 1.0])
    write_obj(folder / "skin.obj", positions, faces, uvs)
    parts = [{"name": "skin", "file": "skin.obj", "role": "skin"}]
    for side, tag in ((1, "left"), (-1, "right")):
        ep, ef, euv = uv_sphere(EYE_RADIUS, 8, 12)
        write_obj(folder / f"eye_{tag}.obj", ep + np.float32([side * EYE_X, 0.0, EYE_Z]), ef, euv)
        parts.append({"name": f"eye_{tag}", "file": f"eye_{tag}.obj", "role": "eye"})
    tp, tf, tuv = uv_sphere(0.01, 6, 8)
    write_obj(
        folder / "teeth_lower.obj",
        tp * np.float32([2.0, 0.5, 1.0]) + np.float32([0, -0.06, 0.075]),
        tf,
        tuv,
    )
    parts.append({"name": "teeth_lower", "file": "teeth_lower.obj", "role": "teeth"})
    meta = json.loads((folder / "asset.json").read_text())
    meta["parts"] = parts
    meta["eyes"] = {
        tag: {"centre": [side * EYE_X, 0.0, EYE_Z], "radius": EYE_RADIUS}
        for side, tag in ((1, "left"), (-1, "right"))
    }
    meta["jaw_hinge"] = {"point": list(HINGE), "axis": [1.0, 0.0, 0.0]}
    (folder / "asset.json").write_text(json.dumps(meta))
    xy = ibug_xy()
    zz = RADIUS * np.sqrt(
        np.maximum(1 - (xy[:, 0] / RADIUS) ** 2 - (xy[:, 1] / (STRETCH * RADIUS)) ** 2, 0)
    )
    targets = np.column_stack([xy, zz])
    ibug = [int(np.argmin(np.linalg.norm(positions - t, axis=1))) for t in targets]
    (folder / "landmarks.json").write_text(
        json.dumps({"ibug68": ibug, "named": {"nose_tip": ibug[30]}})
    )
    groups = {}
    for name, w in face_groups(positions).items():
        idx = np.flatnonzero(w > 0.01).astype(np.uint32)
        groups[name] = idx
        groups[f"{name}.weights"] = w[idx].astype(np.float32)
    np.savez(folder / "groups.npz", **groups)
    return folder


def face_config(
    asset: Path, root: Path, mechanisms: str = "{defaults: true}", frames: int = 3
) -> str:
    """A config text for the toy face with the given ``mechanisms:`` section."""
    return (
        f"job: face\nhead: {{asset: {asset}}}\nmechanisms: {mechanisms}\n"
        "expression: {keyframes: [{time: 0, pose: neutral}]}\n"
        f"timeline: {{fps: 4, frames: {frames}}}\n"
        f"render: {{resolution: [32, 32], spp: 2}}\noutputs: {{root: {root}}}\n"
    )
