"""``--format coco``: COCO person-keypoint JSON, one file per split, and the images.

Writes ``annotations/person_keypoints_<split>.json`` (``train``, ``val``) and
``images/<split>/<job>.NNNNNN.jpg``. Per image:

- one ``face`` annotation (category ``FACE_CATEGORY``): the 68 iBUG landmarks as
  ``keypoints`` ``[x, y, v] * 68`` with COCO's flags, 2 visible, 1 inside the image but
  occluded, 0 outside it (then ``x = y = 0``, as COCO has it); its ``segmentation`` is
  the head (every non-background pixel) as RLE, with that mask's ``bbox`` and ``area``
  (a data set rendered without segmentation gives the landmarks' box instead);
- one annotation per segmentation class present: category id = the class id (the PNG's
  value), its pixels as RLE (``pycocotools.mask.encode``), ``bbox`` and ``area``.

What COCO has no field for (AUs, emotion, head pose, person, camera, 3D landmarks, the
landmarks outside the image) is in each image's ``mimika`` field: its whole
``labels.jsonl`` line. ``pycocotools.coco.COCO(path)`` reads a file back and
``annToMask`` gives each class's pixels.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
from pycocotools import mask as rle

from pipeline import files
from pipeline.outputs import dataset_reader as dr
from pipeline.outputs.dataset_reader import DatasetReader

FACE_CATEGORY = 100
"""The keypoint category's id: above every class id, so that a class's category id can
be its PNG value."""
VISIBLE, OCCLUDED, ABSENT = 2, 1, 0
"""COCO's keypoint flags."""
CHAINS = ((0, 17), (17, 22), (22, 27), (27, 31), (31, 36))
LOOPS = ((36, 42), (42, 48), (48, 60), (60, 68))
"""iBUG 68's open chains (jaw, brows, nose bridge, nostrils: start, stop) and closed
loops (eyes, outer and inner lips), for the category's ``skeleton``."""


def skeleton() -> list[list[int]]:
    """The landmark graph as COCO's 1-based keypoint pairs."""
    pairs = [(i, i + 1) for start, stop in CHAINS for i in range(start, stop - 1)]
    pairs += [
        (i, i + 1 if i + 1 < stop else start) for start, stop in LOOPS for i in range(start, stop)
    ]
    return [[a + 1, b + 1] for a, b in pairs]


def categories(reader: DatasetReader) -> list[dict[str, Any]]:
    """The face's keypoint category, then one per segmentation class but background."""
    face = {
        "id": FACE_CATEGORY,
        "name": "face",
        "supercategory": "person",
        "keypoints": [f"ibug_{k}" for k in range(dr.N_LANDMARKS)],
        "skeleton": skeleton(),
    }
    parts = [
        {"id": cid, "name": name, "supercategory": "face"}
        for cid, name in reader.classes
        if cid != 0
    ]
    return [face, *parts]


def keypoints(label: dict[str, Any], width: int, height: int) -> list[float]:
    """``[x, y, v] * 68`` of the label's landmarks (flags in the module docstring)."""
    points, visible = dr.landmarks68(label)
    out: list[float] = []
    for (x, y), seen in zip(points.tolist(), visible.tolist(), strict=True):
        if not (0 <= x < width and 0 <= y < height):
            out += [0.0, 0.0, ABSENT]
        else:
            out += [round(x, 3), round(y, 3), VISIBLE if seen else OCCLUDED]
    return out


def region(pixels: np.ndarray) -> dict[str, Any]:
    """A boolean mask as COCO's ``segmentation`` (compressed RLE), ``area`` and ``bbox``."""
    encoded = rle.encode(np.asfortranarray(pixels.astype(np.uint8)))
    return {
        "segmentation": {"size": list(encoded["size"]), "counts": encoded["counts"].decode()},
        "area": int(rle.area(encoded)),
        "bbox": [float(v) for v in rle.toBbox(encoded)],
        "iscrowd": 0,
    }


def landmark_box(points: list[float]) -> dict[str, Any]:
    """Without a segmentation: the box of the landmarks inside the image, as ``bbox`` and
    ``area`` (no ``segmentation``)."""
    xy = np.reshape(points, (-1, 3))
    inside = xy[xy[:, 2] != ABSENT, :2]
    if not len(inside):
        return {"bbox": [0.0, 0.0, 0.0, 0.0], "area": 0.0, "iscrowd": 0}
    (x0, y0), (x1, y1) = inside.min(axis=0), inside.max(axis=0)
    box = [float(x0), float(y0), float(x1 - x0), float(y1 - y0)]
    return {"bbox": box, "area": box[2] * box[3], "iscrowd": 0}


def write(reader: DatasetReader, folder: Path) -> None:
    """The annotation files and image copies into ``folder``."""
    width, height = reader.resolution
    for split in ("train", "val"):
        labels = [label for label in reader.labels if label["split"] == split]
        if not labels:
            continue
        images, annotations = [], []
        for label in labels:
            source = reader.path(label, "jpg")
            name = f"{split}/{source.name}"
            target = files.inside(folder / "images", name)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
            image_id = int(label["sample"])
            images.append(
                {
                    "id": image_id,
                    "file_name": name,
                    "width": width,
                    "height": height,
                    "mimika": label,
                }
            )
            points = keypoints(label, width, height)
            face = {
                "image_id": image_id,
                "category_id": FACE_CATEGORY,
                "keypoints": points,
                "num_keypoints": sum(1 for v in points[2::3] if v != ABSENT),
            }
            if "segmentation" not in label.get("files", {}):  # dataset.segmentation: false
                annotations.append({**face, **landmark_box(points)})
                continue
            ids = reader.arrays(label, ("segmentation",)).layers["segmentation"]
            annotations.append({**face, **region(ids != 0)})
            for cid in sorted(int(c) for c in np.unique(ids) if c != 0):
                annotations.append({"image_id": image_id, "category_id": cid, **region(ids == cid)})
        for number, annotation in enumerate(annotations, start=1):
            annotation["id"] = number
        files.write_json(
            folder / "annotations" / f"person_keypoints_{split}.json",
            {
                "info": {"description": f"Mimika data set {reader.job} ({split})"},
                "licenses": [],
                "images": images,
                "annotations": annotations,
                "categories": categories(reader),
            },
        )
