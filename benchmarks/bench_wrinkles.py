"""Cost of the per-frame wrinkle blend against ``mi.render``, and region crops to look at.

Plain script, one process, prints ratios against ``mi.render`` measured in the same run:

    .venv/bin/python benchmarks/bench_wrinkles.py [--resolution 512] [--spp 16]
        [--repeats 5] [--mode textured] [--crops DIR] [--json]

The blend is timed as ``Blender.set`` (trace the fused kernel and scatter) plus the
``params.update()`` that hands the texture to Mitsuba, with the texture the only dirty
parameter, evaluated to completion; weights alternate between two AU sets so every frame
does the work. ``--crops DIR`` writes ``wrinkle_<region>.png``: for each region the
neutral frame, the AU at E without wrinkles and with them, side by side, cut from a
``--resolution`` render and enlarged 2x (nearest) so single texels stay visible.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipeline import config, jit  # noqa: E402
from pipeline.face import rig
from pipeline.jobs import runner
from pipeline.motion import facs
from pipeline.outputs import writers
from pipeline.render import camera as pipeline_camera  # noqa: E402
from pipeline.render import render, wrinkles

jit.prepare_llvm()

REGIONS = {
    # name: (AUs at E, iBUG landmarks the crop is centred on, crop half-size and how far
    # above the landmarks its centre lies, metres)
    "forehead": ({"AU1": 1.0, "AU2": 1.0}, [19, 24], 0.036, 0.022),
    "glabella": ({"AU4": 1.0}, [21, 22, 27], 0.020, 0.0),
    "eye_corners": ({"AU6": 1.0, "AU12": 1.0}, [45, 46], 0.020, 0.0),
    "nose": ({"AU9": 1.0}, [27, 28, 29], 0.020, 0.0),
    "nasolabial": ({"AU10": 1.0, "AU12": 1.0}, [31, 35, 48, 54], 0.032, 0.004),
    "chin": ({"AU17": 1.0}, [57, 8], 0.022, 0.0),
    "lips": ({"AU23": 1.0, "AU24": 1.0}, [48, 54, 51, 57], 0.022, 0.0),
}


def pose(built, aus: dict[str, float]):
    keys = [facs.parse_au(k) for k in aus]
    matrix = facs.au_matrix(keys, built.channel_names)
    factors = np.clip(np.array([list(aus.values())], np.float32) @ matrix, 0.0, 1.0)
    posed = runner.pose_frames(built, factors)
    return posed.skin[0], {k: v[0] for k, v in posed.parts.items()}


def image(renderer, cfg, built, aus: dict[str, float], creased: bool) -> np.ndarray:
    skin, parts = pose(built, aus)
    frame = renderer.frame(skin, parts=parts, aus=aus if creased else None)
    return writers.display_from_linear(frame.composited(cfg.render.background))


def crop_box(built, cam, landmarks: list[int], half: float, lift: float) -> tuple[int, int, int]:
    points = built.skin.positions[np.asarray(built.landmarks["ibug68"])[landmarks]]
    centre = points.mean(axis=0) + np.array([0.0, lift, 0.0])
    pixels, _ = cam.project(np.stack([centre, centre + np.array([half, 0.0, 0.0])]))
    (px, py), (ex, _) = pixels
    size = int(abs(ex - px))
    return int(px), int(py), size


def write_crops(renderer, cfg, built, folder: Path) -> list[Path]:
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    cam = pipeline_camera.build(cfg.camera, cfg.render.resolution)
    neutral = image(renderer, cfg, built, {}, False)
    written = []
    for name, (aus, marks, half, lift) in REGIONS.items():
        x, y, s = crop_box(built, cam, marks, half, lift)
        panels = [neutral]
        panels += [image(renderer, cfg, built, aus, creased) for creased in (False, True)]
        tiles = [p[max(y - s, 0) : y + s, max(x - s, 0) : x + s] for p in panels]
        gap = np.full((tiles[0].shape[0], 4, 3), 255, np.uint8)
        sheet = np.concatenate([tiles[0], gap, tiles[1], gap, tiles[2]], axis=1)
        big = Image.fromarray(sheet).resize((sheet.shape[1] * 2, sheet.shape[0] * 2), Image.NEAREST)
        path = folder / f"wrinkle_{name}.png"
        big.save(path)
        written.append(path)
    return written


def bench(renderer, repeats: int) -> dict[str, float]:
    import drjit as dr

    blender = renderer.wrinkles
    if blender is None:
        raise SystemExit("this asset/mode has no wrinkles")
    sets = [
        wrinkles.layer_weights({"AU1": 1.0, "AU2": 1.0, "AU4": 0.6, "AU17": 0.8}),
        wrinkles.layer_weights({"AU6": 1.0, "AU12": 1.0, "L9": 0.5, "AU23": 0.7}),
    ]
    blend_s, render_s = [], []
    for i in range(2 * repeats + 2):
        start = time.perf_counter()
        blender.set(sets[i % 2])
        renderer.params.update()
        dr.eval(renderer.params[wrinkles.TEXTURE_KEY])
        dr.sync_thread()
        blended = time.perf_counter()
        np.array(renderer._mi.render(renderer.scene, spp=renderer.spp, seed=renderer.seed))
        rendered = time.perf_counter()
        if i >= 2:  # the first two compile
            blend_s.append(blended - start)
            render_s.append(rendered - blended)
    blend, shade = statistics.median(blend_s), statistics.median(render_s)
    return {"blend_ms": 1e3 * blend, "render_ms": 1e3 * shade, "ratio": blend / shade}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="configs/happiness.yaml")
    p.add_argument("--resolution", type=int, default=512)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--mode", default="textured", choices=wrinkles.MODES)
    p.add_argument("--variant", default="auto")
    p.add_argument("--crops", type=Path)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    overrides = {"resolution": (args.resolution, args.resolution), "spp": args.spp}
    cfg = config.load(args.config, overrides)
    cfg = dataclasses.replace(cfg, render=dataclasses.replace(cfg.render, mode=args.mode))
    built = rig.build(cfg)
    variant = render.select_variant(args.variant)
    renderer = render.Renderer(built, cfg.camera, cfg.render, variant)
    result = {"variant": variant, "resolution": args.resolution, "spp": args.spp}
    result.update(bench(renderer, args.repeats))
    if not args.json:
        print(result)
    if args.crops:
        result["crops"] = [str(p) for p in write_crops(renderer, cfg, built, args.crops)]
    if args.json:
        print(json.dumps(result))
        return
    print(
        f"{variant} {args.resolution}^2 {args.spp} spp {args.mode}: wrinkle blend "
        f"{result['blend_ms']:.1f} ms/frame, mi.render {result['render_ms']:.0f} ms/frame, "
        f"ratio {result['ratio']:.4f}"
    )
    for path in result.get("crops", []):
        print(path)


if __name__ == "__main__":
    main()
