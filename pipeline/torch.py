"""``MimikaDataset``: a rendered data set as a PyTorch ``Dataset`` (the ``torch`` extra).

Takes a data-set job folder (``run-pipeline`` of a config with ``dataset:``); each item
is a dict of tensors, ready for ``DataLoader``'s default collation::

    from torch.utils.data import DataLoader
    from pipeline.torch import MimikaDataset

    train = MimikaDataset("outputs/dataset", split="train")
    batch = next(iter(DataLoader(train, batch_size=8, num_workers=2)))
    batch["image"].shape         # (8, 3, H, W) float32 in [0, 1]

=================  ======================  ==================================================
key                shape, dtype            meaning
=================  ======================  ==================================================
image              (3, H, W) float32       the JPG, sRGB in [0, 1], channels first
segmentation       (H, W) int64            class ids (``classes``; the PNG's palette indices)
rgba               (4, H, W) float32       EXR linear premultiplied radiance and coverage
albedo, normal     (3, H, W) float32       EXR layers
depth              (H, W) float32          EXR camera depth, metres (+inf: background)
landmarks          (68, 2) float32         iBUG 68 pixels (x right, y down from top-left)
landmarks_visible  (68,) bool              inside the image and not occluded
aus                (A,) float32            intensities in ``AU_KEYS`` order (0: absent)
emotion            () int64                index into ``EMOTIONS`` (neutral = 0)
head_pose          (3,) float32            yaw, pitch, roll, degrees
identity           () int64                identity seed, -1 for the base head
identity_params    (P,) float32            the person, ``IDENTITY_FIELDS`` order
index              () int64                0-based sample index (label ``sample`` - 1)
=================  ======================  ==================================================

Only the ``layers`` asked for are read (``image`` and ``segmentation`` by default; any of
``LAYERS``). ``transform(item) -> item`` runs last. The dataset holds only the labels, so
it pickles into ``DataLoader`` workers (``num_workers > 0``); nothing imports Mitsuba or
Dr.Jit.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from pipeline.outputs import dataset_reader
from pipeline.outputs.dataset_reader import (
    AU_KEYS,
    EMOTIONS,
    HEAD_POSE,
    IDENTITY_FIELDS,
    LAYERS,
    DatasetReader,
)

__all__ = [
    "AU_KEYS",
    "EMOTIONS",
    "HEAD_POSE",
    "IDENTITY_FIELDS",
    "LAYERS",
    "MimikaDataset",
    "item_tensors",
]

Item = dict[str, torch.Tensor]


class MimikaDataset(Dataset):
    """The samples of one split of a rendered data set (see the module docstring).

    Parameters
    ----------
    job_dir
        The data set's job folder (``labels.jsonl``, ``dataset.json``, ``frames/`` ...).
    split
        ``train``, ``val`` (or ``validation``), or None for every sample.
    layers
        Image layers to read per item, names of ``LAYERS``.
    transform
        Called on each item dict last (augmentation, cropping, normalisation).
    """

    def __init__(
        self,
        job_dir: str | os.PathLike[str],
        split: str | None = "train",
        layers: Sequence[str] = ("image", "segmentation"),
        transform: Callable[[Item], Any] | None = None,
    ):
        self.reader = DatasetReader(job_dir, split)
        self.layers = tuple(layers)
        unknown = [name for name in self.layers if name not in LAYERS]
        if unknown:
            raise ValueError(f"unknown layer(s) {unknown}: expected some of {', '.join(LAYERS)}")
        self.transform = transform
        self.classes: tuple[str, ...] = tuple(name for _, name in self.reader.classes)

    def __len__(self) -> int:
        return len(self.reader)

    def __getitem__(self, i: int) -> Any:
        label = self.reader.labels[i]
        item = item_tensors(label, self.reader.arrays(label, self.layers).layers)
        return self.transform(item) if self.transform is not None else item

    @property
    def labels(self) -> list[dict[str, Any]]:
        """The split's ``labels.jsonl`` lines, in item order."""
        return self.reader.labels


def item_tensors(label: dict[str, Any], layers: dict[str, np.ndarray]) -> Item:
    """One item's tensors from a label and its layer arrays (``DatasetReader.arrays``)."""
    item: Item = {}
    for name, array in layers.items():
        # Copies: PIL's arrays are read-only, which torch.from_numpy warns about.
        if name == "segmentation":
            item[name] = torch.from_numpy(array.astype(np.int64))
        elif name == "image":
            item[name] = torch.from_numpy(array.transpose(2, 0, 1).astype(np.float32) / 255.0)
        elif array.ndim == 3:
            item[name] = torch.from_numpy(array.transpose(2, 0, 1).astype(np.float32))
        else:
            item[name] = torch.from_numpy(array.astype(np.float32))
    points, visible = dataset_reader.landmarks68(label)
    identity = label.get("identity")
    item.update(
        landmarks=torch.from_numpy(points),
        landmarks_visible=torch.from_numpy(visible),
        aus=torch.from_numpy(dataset_reader.au_vector(label)),
        emotion=torch.tensor(dataset_reader.emotion_index(label), dtype=torch.int64),
        head_pose=torch.from_numpy(dataset_reader.head_pose(label)),
        identity=torch.tensor(-1 if identity is None else identity, dtype=torch.int64),
        identity_params=torch.from_numpy(dataset_reader.identity_vector(label)),
        index=torch.tensor(int(label["sample"]) - 1, dtype=torch.int64),
    )
    return item
