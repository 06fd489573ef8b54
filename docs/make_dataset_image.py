"""docs/dataset.jpg: eight samples of the example data set above their segmentation.

run-pipeline configs/examples/dataset.yaml --output /tmp/ds
python docs/make_dataset_image.py /tmp/ds/dataset
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from pipeline.outputs import media
from pipeline.render import segmentation

PICKED = (1, 3, 5, 7, 10, 14, 19, 22)


def main(job: Path) -> None:
    colours = np.array(segmentation.palette(), np.uint8).reshape(256, 3)
    lines = (job / "labels.jsonl").read_text().splitlines()
    records = {r["sample"]: r for r in map(json.loads, lines)}
    images, captions = [], []
    for n in PICKED:
        r = records[n]
        with Image.open(job / r["files"]["jpg"]) as image:
            images.append(np.asarray(image.convert("RGB")))
        captions.append(f"{n:02d} {r['emotion']}, id {r['identity']}, {r['lighting']['preset']}")
    for n in PICKED:
        images.append(colours[segmentation.read_png(job / records[n]["files"]["segmentation"])])
        captions.append(f"{n:02d} segmentation")
    media.write_contact_sheet(
        Path(__file__).parent / "dataset.jpg",
        images,
        captions,
        columns=len(PICKED),
        title="configs/examples/dataset.yaml: sampled faces, their segmentation (256x256, 16 spp)",
    )


if __name__ == "__main__":
    main(Path(sys.argv[1]))
