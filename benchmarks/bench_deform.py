"""Deformation speed: Dr.Jit ``deform.apply`` vs its numpy twin, and its share of a frame.

Plain script: warm up, median of N, one line per case with a
ratio to a baseline measured in the same run::

    .venv/bin/python benchmarks/bench_deform.py [--frames 100] [--repeats 5] [--json]

Uses the project head (``assets/head``) with ``mechanisms: {defaults: true}``; when
that asset is absent it falls back to the toy face of ``tests/face_helpers.py`` and
says so. The frame baseline renders one 256x256 16-spp frame with
``pipeline.render.render.Renderer``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from pipeline import jit  # noqa: E402

jit.prepare_llvm()

from pipeline import config  # noqa: E402
from pipeline.deform import deform  # noqa: E402
from pipeline.face import rig  # noqa: E402

CONFIG = """\
job: bench
head: {{asset: {asset}}}
mechanisms: {{defaults: true}}
expression: {{keyframes: [{{time: 0, pose: neutral}}]}}
timeline: {{fps: 24, frames: 1}}
render: {{resolution: [256, 256], spp: 16}}
outputs: {{root: {root}, kinds: [jpg]}}
"""


def median_seconds(fn, repeats: int) -> float:
    fn()  # warm-up: kernel compilation and uploads happen here
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true", help="one JSON object instead of lines")
    parser.add_argument("--no-render", action="store_true", help="skip the frame baseline")
    args = parser.parse_args()

    work = Path(tempfile.mkdtemp(prefix="bench_deform_"))
    asset = REPO / "assets" / "head"
    head = "assets/head"
    if not (asset / "asset.json").is_file():
        from face_helpers import make_face_asset

        asset, head = make_face_asset(work / "face"), "toy face (assets/head missing)"
    (work / "job.yaml").write_text(CONFIG.format(asset=asset, root=work / "out"))
    cfg = config.load(work / "job.yaml")
    built = rig.build(cfg)
    backend = jit.backend()
    factors = (
        np.random.default_rng(0).random((args.frames, len(built.channel_names))).astype(np.float32)
    )

    arrays = deform.prepare(built, backend)
    drjit_s = median_seconds(lambda: deform.apply(arrays, factors), args.repeats)
    numpy_s = median_seconds(
        lambda: deform.apply_reference(built, factors), max(1, args.repeats // 2)
    )
    result = {
        "head": head,
        "device": backend.__name__,
        "V": built.n_vertices,
        "K": len(built.channel_names),
        "T": args.frames,
        "influences_per_vertex": arrays.n_influences,
        "deform_drjit_s_per_frame": drjit_s / args.frames,
        "deform_numpy_s_per_frame": numpy_s / args.frames,
        "deform drjit/numpy": drjit_s / numpy_s,
    }
    if not args.no_render:
        from pipeline.render import render

        variant = render.select_variant("auto")
        renderer = render.Renderer(built, cfg.camera, cfg.render, variant)
        pose = deform.apply(arrays, factors[:1]).skin[0]
        frame_s = median_seconds(lambda: renderer.frame(pose), max(1, args.repeats // 2))
        per_frame = drjit_s / args.frames
        result.update(
            {
                "variant": variant,
                "resolution": "256x256",
                "spp": 16,
                "frame_s": frame_s,
                "deform/frame": per_frame / (per_frame + frame_s),
            }
        )
    if args.json:
        print(json.dumps(result))
        return
    print(
        f"head {result['head']}, {result['device']}, V {result['V']}, K {result['K']}, "
        f"T {result['T']}, J {result['influences_per_vertex']}"
    )
    print(
        f"deform drjit/numpy {result['deform drjit/numpy']:.3f}  "
        f"({1e3 * result['deform_drjit_s_per_frame']:.3f} vs "
        f"{1e3 * result['deform_numpy_s_per_frame']:.3f} ms/frame)"
    )
    if "frame_s" in result:
        print(
            f"deform/frame {result['deform/frame']:.4f}  (render {result['frame_s']:.3f} s/frame, "
            f"{result['variant']}, 256x256, 16 spp)"
        )


if __name__ == "__main__":
    main()
