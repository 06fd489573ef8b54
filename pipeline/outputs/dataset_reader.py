"""A rendered data set read back: ``labels.jsonl``, its split, and each sample's files as
arrays, plus the fixed-order vectors that training code wants from a label.

Takes a data-set job folder (``run-pipeline`` of a config with ``dataset:``, see
``pipeline.jobs.dataset``); gives ``DatasetReader``, whose samples load lazily, one at a
time, so that a loader process holds only the labels. Nothing here imports Dr.Jit or
Mitsuba: ``pipeline.torch`` and ``pipeline.export`` read data sets on machines that
never render.

Arrays, with ``H, W`` the image size:

=================  =========================  ===============================================
name               shape, dtype               meaning
=================  =========================  ===============================================
image              (H, W, 3) uint8            the JPG: display sRGB over the background
segmentation       (H, W) uint8               class ids: the palette PNG's *indices*
rgba               (H, W, 4) float32          EXR: linear premultiplied radiance, coverage
albedo, normal     (H, W, 3) float32          EXR layers (normal: head space)
depth              (H, W) float32             EXR: camera depth in metres, +inf = no hit
landmarks          (68, 2) float32            iBUG 68 pixel positions, (0, 0) = top-left
landmarks_visible  (68,) bool                 inside the image and not occluded
aus                (len(AU_KEYS),) float32    AU intensities in ``AU_KEYS`` order, 0 = absent
emotion            int                        index into ``EMOTIONS``
head_pose          (3,) float32               yaw, pitch, roll in degrees (``HEAD_POSE``)
identity_params    (len(IDENTITY_FIELDS),)    the person's parameters, ``IDENTITY_FIELDS``
=================  =========================  ===============================================
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.config import DATASET_EMOTIONS
from pipeline.config.person import IdentityParams
from pipeline.errors import OutputError
from pipeline.motion import facs
from pipeline.outputs import writers
from pipeline.render import segmentation

AU_KEYS: tuple[str, ...] = tuple(
    key
    for number in facs.AU_NUMBERS
    for key in (
        (f"AU{number}", f"L{number}", f"R{number}")
        if number in facs.LATERAL_AU_NUMBERS
        else (f"AU{number}",)
    )
)
"""The AU vector's order: every catalogue AU by number, each lateral AU followed by its
left and right keys (``AU12, L12, R12``). Head pose and gaze are AUs 51-56 and 61-64."""
AU_INDEX = {key: i for i, key in enumerate(AU_KEYS)}
EMOTIONS: tuple[str, ...] = DATASET_EMOTIONS
"""Emotion labels by index: neutral first, then the seven emotions alphabetically."""
HEAD_POSE = ("yaw", "pitch", "roll")
IDENTITY_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(IdentityParams) if f.name != "targets"
)
"""The identity vector's order: ``IdentityParams``' scalar fields (MakeHuman's local
targets, which depend on the asset, stay in the label's ``identity_params.targets``)."""
N_LANDMARKS = 68
SPLITS = {"train": "train", "val": "val", "validation": "val"}
"""Split names a reader takes, and the label's ``split`` value each means."""
EXR_LAYERS: dict[str, tuple[str, ...]] = {
    "rgba": ("R", "G", "B", "A"),
    "albedo": ("albedo.R", "albedo.G", "albedo.B"),
    "normal": ("normal.X", "normal.Y", "normal.Z"),
    "depth": ("depth.Z",),
}
"""Layers read from a sample's EXR, and their channels."""
LAYERS = ("image", "segmentation", *EXR_LAYERS)
"""Every layer name ``DatasetReader.arrays`` takes."""


def au_vector(label: dict[str, Any]) -> np.ndarray:
    """``(len(AU_KEYS),) float32`` intensities of a label's ``aus``, 0 where absent."""
    out = np.zeros(len(AU_KEYS), np.float32)
    for key, value in label["aus"].items():
        out[AU_INDEX[str(facs.parse_au(key))]] = value
    return out


def landmarks68(label: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """``(68, 2) float32`` iBUG pixel positions and ``(68,) bool`` visibility."""
    entry = label["landmarks"]["ibug68"]
    points = np.asarray(entry["points2d"], np.float32).reshape(N_LANDMARKS, 2)
    return points, np.asarray(entry["visible"], bool).reshape(N_LANDMARKS)


def emotion_index(label: dict[str, Any]) -> int:
    """The label's emotion as an index into ``EMOTIONS``."""
    return EMOTIONS.index(label["emotion"])


def head_pose(label: dict[str, Any]) -> np.ndarray:
    """``(3,) float32`` head yaw, pitch, roll in degrees (``HEAD_POSE``)."""
    return np.array([label["head_pose"][k] for k in HEAD_POSE], np.float32)


def identity_vector(label: dict[str, Any]) -> np.ndarray:
    """``(len(IDENTITY_FIELDS),) float32`` parameters of the label's person; the base head
    (``identity_params`` null) gives ``IdentityParams()``'s defaults, which are its own."""
    params = label.get("identity_params") or {}
    base = IdentityParams()
    return np.array([params.get(k, getattr(base, k)) for k in IDENTITY_FIELDS], np.float32)


def split_name(split: str) -> str:
    """The label ``split`` value of ``split`` (``validation`` is ``val``)."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}: expected one of {', '.join(SPLITS)}")
    return SPLITS[split]


@dataclass(frozen=True)
class SampleArrays:
    """One sample read back: its label (the ``labels.jsonl`` line) and the layers asked for."""

    label: dict[str, Any]
    layers: dict[str, np.ndarray]

    @property
    def index(self) -> int:
        """0-based sample index (the label's ``sample`` is 1-based)."""
        return int(self.label["sample"]) - 1


class DatasetReader:
    """A data-set job folder on disk. Reads ``labels.jsonl`` and ``dataset.json`` once;
    each sample's files only when asked (``arrays``, iteration).

    Raises ``OutputError`` (one line) when the folder holds no finished data set.
    """

    def __init__(self, job_dir: str | Path, split: str | None = None):
        self.job_dir = Path(job_dir)
        labels_path = self.job_dir / "labels.jsonl"
        sheet_path = self.job_dir / "dataset.json"
        if not labels_path.is_file() or not sheet_path.is_file():
            raise OutputError(
                f"{self.job_dir}: not a rendered data set (no labels.jsonl and dataset.json; "
                "run-pipeline a config with a dataset: section first)"
            )
        sheet = json.loads(sheet_path.read_text())
        self.job: str = sheet["job"]
        self.resolution: tuple[int, int] = tuple(sheet["resolution"])
        self.classes: tuple[tuple[int, str], ...] = tuple(
            (c["id"], c["name"]) for c in sheet.get("segmentation", {}).get("classes", ())
        )
        """(id, name) of every segmentation class, from the data set's own sheet."""
        lines = labels_path.read_text().splitlines()
        every = [json.loads(line) for line in lines if line.strip()]
        wanted = None if split is None else split_name(split)
        self.labels: list[dict[str, Any]] = [
            label for label in every if wanted is None or label["split"] == wanted
        ]
        """The labels of the split (all of them when ``split`` is None), sample order."""

    def __len__(self) -> int:
        return len(self.labels)

    def __iter__(self) -> Iterator[SampleArrays]:
        for label in self.labels:
            yield self.arrays(label)

    def path(self, label: dict[str, Any], kind: str) -> Path:
        """The sample's file of ``kind`` (``jpg``, ``exr``, ``segmentation``)."""
        files = label.get("files", {})
        if kind not in files:
            raise OutputError(
                f"{self.job_dir}: sample {label['sample']} has no {kind} file (outputs.kinds)"
            )
        return self.job_dir / files[kind]

    def arrays(
        self, label: dict[str, Any], layers: Sequence[str] = ("image", "segmentation")
    ) -> SampleArrays:
        """The sample of ``label`` with the ``layers`` asked for (names in ``LAYERS``)."""
        unknown = [name for name in layers if name not in LAYERS]
        if unknown:
            raise ValueError(f"unknown layer(s) {unknown}: expected some of {', '.join(LAYERS)}")
        out: dict[str, np.ndarray] = {}
        if "image" in layers:
            out["image"] = read_rgb(self.path(label, "jpg"))
        if "segmentation" in layers:
            # The palette PNG's indices are the class ids (a reader that converts to RGB,
            # as OpenCV's imread does, would give colours).
            out["segmentation"] = segmentation.read_png(self.path(label, "segmentation"))
        exr_wanted = [name for name in layers if name in EXR_LAYERS]
        if exr_wanted:
            channels = writers.read_exr(self.path(label, "exr"))
            for name in exr_wanted:
                planes = [channels[c].astype(np.float32) for c in EXR_LAYERS[name]]
                out[name] = planes[0] if len(planes) == 1 else np.stack(planes, axis=-1)
        return SampleArrays(label=label, layers=out)


def read_rgb(path: Path) -> np.ndarray:
    """``(H, W, 3) uint8`` pixels of an image file."""
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))
