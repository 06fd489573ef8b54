"""Regenerate the side-by-side images in docs/: render modes and lighting presets.

    .venv/bin/python docs/make_images.py [--config configs/happiness.yaml] [--size 512]

Writes ``docs/modes.jpg`` (textured, clay, wireframe, zones) and ``docs/lighting.jpg``
(three-point, studio, environment), each panel the config's apex at ``size`` x ``size``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline import config, jit, media, outputs, render, rig, runner  # noqa: E402

jit.prepare_llvm()


def apex_image(cfg, built, settings, variant) -> np.ndarray:
    expr = runner.job_expression(cfg, built)
    poses = runner.pose_frames(built, expr.factors[[expr.apex_frame]])
    renderer = render.Renderer(built, cfg.camera, settings, variant)
    frame = renderer.frame(poses.skin[0], parts={k: v[0] for k, v in poses.parts.items()})
    return outputs.srgb_from_linear(frame.composited(settings.background))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default=str(ROOT / "configs" / "happiness.yaml"))
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--spp", type=int, default=64)
    args = p.parse_args()
    cfg = config.load(args.config, {"resolution": (args.size, args.size), "spp": args.spp})
    built = rig.build(cfg)
    variant = render.select_variant("auto")
    sheets = {
        "modes": [("mode", m) for m in ("textured", "clay", "wireframe", "zones")],
        "lighting": [("lighting", name) for name in ("three-point", "studio", "environment")],
    }
    for sheet, panels in sheets.items():
        images = [apex_image(cfg, built, dataclasses.replace(cfg.render, **{key: value}), variant)
                  for key, value in panels]
        media.write_contact_sheet(
            ROOT / "docs" / f"{sheet}.jpg", images, [value for _, value in panels],
            columns=len(images), max_width=len(images) * args.size,
            title=f"{cfg.job} apex, {args.size}x{args.size}, {args.spp} spp, {variant}",
        )
        print(f"wrote docs/{sheet}.jpg")


if __name__ == "__main__":
    main()
