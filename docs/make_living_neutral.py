"""Render ``configs/examples/living_neutral.yaml`` and write ``docs/living_neutral.jpg``.

    .venv/bin/python docs/make_living_neutral.py [--size 256] [--spp 16] [--out docs]

Every frame of the job (4 s at 12 fps, seed 3) in one sheet, in order, so that the
blinks (about 0.25-0.6 s and 2.8-3.0 s), the gaze shifts and the head sway of
``pipeline.motion.life`` can be followed frame by frame. The job itself goes to
``outputs/living_neutral/``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline import config, jit  # noqa: E402
from pipeline.jobs import runner  # noqa: E402
from pipeline.outputs import media, writers  # noqa: E402

CONFIG = ROOT / "configs" / "examples" / "living_neutral.yaml"
COLUMNS = 8


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    parser.add_argument("--output-root", type=Path, default=ROOT / "outputs")
    args = parser.parse_args()
    jit.prepare_llvm()
    overrides = {
        "resolution": (args.size, args.size),
        "spp": args.spp,
        "output": str(args.output_root),
    }
    job = config.load(CONFIG, overrides)
    summary = runner.run(job)
    from PIL import Image

    images, captions = [], []
    for index in range(job.n_frames):
        frame = summary.job_dir / "frames" / writers.frame_name(job.job, index, "jpg")
        images.append(np.asarray(Image.open(frame).convert("RGB")))
        aus = summary.expression.au_values[index]
        blink = float(aus[summary.expression.au_keys.index("AU45")])
        captions.append(f"{media.frame_caption(index, job.fps)}  AU45 {blink:.2f}")
    title = f"{job.job}: life {{blink, gaze, sway, breathing}}, seed {job.life.seed}, every frame"
    media.write_contact_sheet(
        args.out / "living_neutral.jpg", images, captions, columns=COLUMNS, title=title
    )
    print(f"wrote {args.out / 'living_neutral.jpg'} ({job.n_frames} frames)")


if __name__ == "__main__":
    main()
