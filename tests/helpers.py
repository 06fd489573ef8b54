"""Shared builders for tests: a toy asset folder and config files, seeded randomness.

The toy asset is a UV sphere "head" of radius 0.1 m (about 2.5k vertices), small
enough that deformation and 32x32 renders take milliseconds, with the same files
as the real asset (``asset.json``, OBJ parts, textures, ``groups.npz``).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
HEAD_ASSET = REPO / "assets" / "head"


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def uv_sphere(radius: float = 0.1, rows: int = 40, cols: int = 60) -> tuple[np.ndarray, ...]:
    """Positions (V, 3), faces (F, 3) counter-clockwise from outside, uvs (V, 2)."""
    theta = np.linspace(0, np.pi, rows + 1)  # from +Y down
    phi = np.linspace(-np.pi, np.pi, cols + 1)  # seam at the back (-Z)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    positions = np.stack(
        [radius * np.sin(t) * np.sin(p), radius * np.cos(t), radius * np.sin(t) * np.cos(p)], -1
    ).reshape(-1, 3)
    uvs = np.stack([(p + np.pi) / (2 * np.pi), 1 - t / np.pi], -1).reshape(-1, 2)
    faces = []
    for r in range(rows):
        for c in range(cols):
            a, b = r * (cols + 1) + c, r * (cols + 1) + c + 1
            d, e = a + cols + 1, b + cols + 1
            faces += [[a, d, b], [b, d, e]]
    return positions.astype(np.float32), np.array(faces, np.uint32), uvs.astype(np.float32)


def write_obj(path: Path, positions: np.ndarray, faces: np.ndarray, uvs: np.ndarray) -> None:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in positions]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in uvs]
    lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def make_toy_asset(folder: Path) -> Path:
    """Write the toy asset into ``folder`` and return it."""
    folder.mkdir(parents=True, exist_ok=True)
    positions, faces, uvs = uv_sphere()
    write_obj(folder / "skin.obj", positions, faces, uvs)
    eye_p, eye_f, eye_uv = uv_sphere(0.012, 8, 12)
    write_obj(folder / "eye_left.obj", eye_p + np.float32([0.03, 0.0, 0.095]), eye_f, eye_uv)
    albedo = np.full((16, 16, 3), (200, 150, 130), np.uint8)
    albedo[8:] = (150, 60, 60)  # lower half darker: texture lookups are visible
    Image.fromarray(albedo).save(folder / "skin_albedo.png")
    Image.fromarray(np.full((8, 8, 3), (128, 128, 255), np.uint8)).save(folder / "skin_normal.png")
    meta = {
        "format_version": 1,
        "parts": [
            {"name": "skin", "file": "skin.obj", "role": "skin"},
            {"name": "eye_left", "file": "eye_left.obj", "role": "eye"},
        ],
        "textures": {"skin_albedo": "skin_albedo.png", "skin_normal": "skin_normal.png"},
    }
    (folder / "asset.json").write_text(json.dumps(meta))
    front = np.flatnonzero(positions[:, 2] > 0.05).astype(np.uint32)
    np.savez(folder / "groups.npz", front=front)
    (folder / "landmarks.json").write_text(
        json.dumps({"named": {"nose_tip": int(np.argmax(positions[:, 2]))}})
    )
    return folder


TOY_CONFIG = """\
job: toy
head: {{asset: {asset}}}
zones:
  brow: {{shape: rectangle, x: [-0.04, 0.04], up: [0.02, 0.06], depth: [0.05, 0.11]}}
  corner:
    {{shape: triangle, points: [[0.0, -0.03], [0.06, -0.01], [0.06, -0.07]], depth: [0.03, 0.11]}}
expression:
  poses:
    apex: {{channels: {{brow: 0.5, corner: 0.4}}}}
  keyframes:
    - {{time: 0.0, pose: neutral, curve: quadratic}}
    - {{time: 0.5, pose: apex, curve: linear}}
    - {{time: 1.0, pose: neutral}}
timeline: {{fps: 4, frames: 5}}
camera: {{fov: 30, distance: 0.6, target: [0.0, 0.0, 0.0]}}
render: {{resolution: [32, 32], spp: 4}}
outputs: {{root: {root}}}
"""


DATASET_CONFIG = """\
extends: {repo}/configs/examples/dataset.yaml
job: faces
dataset:
  samples: 5
  identities: 3
  lighting: {{presets: [three-point], rotation: [-45, 45]}}
render: {{resolution: [32, 32], spp: 4}}
outputs: {{root: {root}}}
"""
"""A small data set of the real head (``{repo}``: the checkout, ``{root}``: output root):
one lighting preset, so one scene per process."""


def write_config(folder: Path, text: str | None = None, **fields: str) -> Path:
    """Write a config file (default: the toy job with ``asset`` and ``root`` filled in)."""
    path = folder / "job.yaml"
    body = text if text is not None else TOY_CONFIG.format(**fields)
    path.write_text(textwrap.dedent(body))
    return path


LONG_JOB_FRAMES = 40


def start_long_job(
    tmp_path: Path,
    toy: dict[str, str],
    wait_for: int,
    text: bool = False,
    frames: int = LONG_JOB_FRAMES,
    size: str = "160x160",
    spp: int = 64,
) -> tuple[list[str], subprocess.Popen, Path]:
    """Start a toy job of ``frames`` frames in a subprocess and return once ``wait_for``
    frames are done: (CLI arguments, the running process, the job folder)."""
    path = write_config(
        tmp_path, TOY_CONFIG.format(**toy).replace("frames: 5", f"frames: {frames}")
    )
    job = Path(toy["root"]) / "toy"
    args = [sys.executable, "-m", "pipeline.app.cli", str(path), "--quiet",
            "--resolution", size, "--spp", str(spp)]  # fmt: skip
    process = subprocess.Popen(args, cwd=REPO, stderr=subprocess.PIPE, text=text)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(done_states(job)) < wait_for:
        time.sleep(0.05)
    return args, process, job


def done_states(job: Path) -> list[Path]:
    """The job's state files under their final names, sorted (pathlib's glob also
    matches the ``.NNNN.*.json`` temporary of a write in flight or cut short)."""
    return sorted(p for p in (job / "state").glob("*.json") if not p.name.startswith("."))


def job_files(job: Path) -> dict[str, bytes]:
    """Every file a finished job or data set leaves, by path in the job folder, minus what
    records timings or locks: ``state/`` and ``shards/`` records, the lock, and the
    manifest's seconds (dropped from its JSON)."""
    found = {}
    for path in sorted(job.rglob("*")):
        rel = path.relative_to(job).as_posix()
        if path.is_file() and not rel.startswith(("state/", "shards/")) and rel != ".lock":
            found[rel] = path.read_bytes()
    manifest = json.loads(found.pop("manifest.json"))
    manifest.pop("last_run_seconds")
    for frame in manifest.get("frames", []) + manifest.get("samples", []):  # job, data set
        frame.pop("seconds")
    found["manifest.json"] = json.dumps(manifest, sort_keys=True).encode()
    return found
