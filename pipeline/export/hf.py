"""``--format hf``: a Hugging Face ``datasets.DatasetDict`` saved to disk (Arrow).

Splits ``train`` and ``validation``, by identity as the data set drew them (a split with
no sample is left out). Columns, typed by ``features``:

===================  ============================================  =========================
column               feature                                       holds
===================  ============================================  =========================
image                Image                                         the JPG
segmentation         Image                                         the palette PNG (ids)
exr                  Value(binary)                                 the EXR file, or empty
sample, identity     Value(int32)                                  1-based; -1 = base head
emotion              ClassLabel(EMOTIONS)                          the emotion
aus                  Sequence(float32, len(AU_KEYS))               ``AU_KEYS`` order
landmarks            Sequence(Sequence(float32, 2), 68)            iBUG 68 pixels
landmarks_visible    Sequence(bool, 68)                            visibility
head_pose            Sequence(float32, 3)                          yaw, pitch, roll (deg)
identity_params      Sequence(float32, len(IDENTITY_FIELDS))       the person
label                Value(string)                                 the labels.jsonl line
===================  ============================================  =========================

``datasets.load_from_disk(folder)`` reads it back; ``segmentation`` decodes to a PIL
image in mode ``P`` whose ``np.asarray`` is the class ids.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import datasets

from pipeline.export import label_json
from pipeline.outputs import dataset_reader as dr
from pipeline.outputs.dataset_reader import DatasetReader

SPLITS = {"train": "train", "val": "validation"}
"""The label's split -> the ``DatasetDict`` key (Hugging Face's name)."""


def features() -> datasets.Features:
    """The columns' types (see the module docstring)."""
    floats = datasets.Value("float32")
    return datasets.Features(
        {
            "image": datasets.Image(),
            "segmentation": datasets.Image(),
            "exr": datasets.Value("binary"),
            "sample": datasets.Value("int32"),
            "identity": datasets.Value("int32"),
            "emotion": datasets.ClassLabel(names=list(dr.EMOTIONS)),
            "aus": datasets.Sequence(floats, length=len(dr.AU_KEYS)),
            "landmarks": datasets.Sequence(
                datasets.Sequence(floats, length=2), length=dr.N_LANDMARKS
            ),
            "landmarks_visible": datasets.Sequence(datasets.Value("bool"), length=dr.N_LANDMARKS),
            "head_pose": datasets.Sequence(floats, length=len(dr.HEAD_POSE)),
            "identity_params": datasets.Sequence(floats, length=len(dr.IDENTITY_FIELDS)),
            "label": datasets.Value("string"),
        }
    )


def row(reader: DatasetReader, label: dict[str, Any]) -> dict[str, Any]:
    """One sample's column values."""
    points, visible = dr.landmarks68(label)
    files = label.get("files", {})
    exr = (reader.job_dir / files["exr"]).read_bytes() if "exr" in files else b""
    identity = label.get("identity")
    return {
        "image": {"bytes": reader.path(label, "jpg").read_bytes(), "path": None},
        "segmentation": (
            {"bytes": reader.path(label, "segmentation").read_bytes(), "path": None}
            if "segmentation" in files
            else None  # dataset.segmentation: false
        ),
        "exr": exr,
        "sample": int(label["sample"]),
        "identity": -1 if identity is None else int(identity),
        "emotion": dr.emotion_index(label),
        "aus": dr.au_vector(label).tolist(),
        "landmarks": points.tolist(),
        "landmarks_visible": visible.tolist(),
        "head_pose": dr.head_pose(label).tolist(),
        "identity_params": dr.identity_vector(label).tolist(),
        "label": label_json(label),
    }


def _rows(job_dir: str, split: str) -> Iterator[dict[str, Any]]:
    # A fresh reader per generator call: datasets hashes the arguments, and a folder
    # name hashes quickly where a reader's labels would not.
    reader = DatasetReader(job_dir)
    for label in reader.labels:
        if label["split"] == split:
            yield row(reader, label)


def write(reader: DatasetReader, folder: Path) -> None:
    """Save the ``DatasetDict`` into ``folder`` (``save_to_disk``)."""
    present = {label["split"] for label in reader.labels}
    datasets.disable_progress_bars()  # run-pipeline reports one line, not bars per split
    # The Arrow files are built in a scratch cache, not in ~/.cache/huggingface, so an
    # export leaves nothing behind outside its own folder.
    with tempfile.TemporaryDirectory(prefix="mimika-hf-", dir=folder.parent) as cache:
        parts = {
            SPLITS[split]: datasets.Dataset.from_generator(
                _rows,
                features=features(),
                cache_dir=cache,
                gen_kwargs={"job_dir": str(reader.job_dir.resolve()), "split": split},
            )
            for split in SPLITS
            if split in present
        }
        datasets.DatasetDict(parts).save_to_disk(str(folder))
