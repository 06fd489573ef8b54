"""A rendered data set in the formats training code reads: Hugging Face ``datasets``
(``hf``), WebDataset tar shards (``webdataset``) and COCO person keypoints (``coco``).

Takes a data-set job folder (``pipeline.outputs.dataset_reader``); writes
``<output>/<job>-<format>/`` (``run-pipeline export JOB_DIR --format F --output DIR``).
Each format keeps what it cannot type in a side field (the whole ``labels.jsonl`` line),
so nothing is lost, and every export holds ``mimika_export.json``: the format, the
source, and the orders of the fixed-length vectors (``AU_KEYS``, ``EMOTIONS``,
``IDENTITY_FIELDS``) and the segmentation classes.

The export is built beside its target and renamed into place; an earlier export of the
same name is replaced, anything else there is refused. Each format's library is
imported only when that format is asked for (the ``export`` extra).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pipeline import files
from pipeline.errors import OutputError
from pipeline.outputs import dataset_reader
from pipeline.outputs.dataset_reader import DatasetReader

MARKER = "mimika_export.json"
"""The file that makes a folder a Mimika export (and so replaceable by the next one)."""
SHARD_SAMPLES = 1000
"""WebDataset samples per tar shard unless ``shard_samples`` says otherwise."""
LIBRARIES = {"hf": "datasets", "webdataset": "webdataset", "coco": "pycocotools"}
"""The package each format needs (all three: ``pip install 'mimika[export]'``)."""


def _writer(name: str) -> Callable[..., None]:
    """The format's ``write(reader, folder, **options)``, importing its library now."""
    from pipeline.export import coco, hf, wds

    return {"hf": hf.write, "webdataset": wds.write, "coco": coco.write}[name]


FORMATS = tuple(LIBRARIES)


def export(
    job_dir: str | os.PathLike[str],
    format: str,
    output: str | os.PathLike[str],
    shard_samples: int = SHARD_SAMPLES,
) -> Path:
    """Export the data set in ``job_dir`` as ``format`` to ``<output>/<job>-<format>/``;
    returns that folder.

    Raises ``OutputError`` (one line) for a folder that holds no data set, a target that
    is not an earlier export, a missing library or a failed write.
    """
    if format not in LIBRARIES:
        raise ValueError(f"unknown export format {format!r}: expected one of {', '.join(FORMATS)}")
    if shard_samples < 1:
        raise ValueError(f"shard_samples must be at least 1, got {shard_samples}")
    reader = DatasetReader(job_dir)
    try:
        write = _writer(format)
    except ImportError as exc:
        raise OutputError(
            f"export --format {format} needs the {LIBRARIES[format]} package ({exc.msg}): "
            "pip install 'mimika[export]'"
        ) from None
    target = files.inside(Path(output), f"{reader.job}-{format}")
    if target.exists() and not (target / MARKER).is_file():
        raise OutputError(f"{target}: exists and is not a Mimika export; refusing to replace it")
    partial = files.inside(target.parent, f".{target.name}.partial-{os.getpid()}")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    try:
        options = {"shard_samples": shard_samples} if format == "webdataset" else {}
        write(reader, partial, **options)
        files.write_json(partial / MARKER, description(reader, format))
        if target.exists():
            shutil.rmtree(target)
        partial.rename(target)
    except OSError as exc:
        raise files.write_failure(target, exc) or exc from None
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    return target


def description(reader: DatasetReader, format: str) -> dict[str, Any]:
    """``mimika_export.json``: what was exported from where, and the vectors' orders."""
    return {
        "format": format,
        "job": reader.job,
        "source": str(reader.job_dir.resolve()),
        "samples": len(reader),
        "splits": split_counts(reader),
        "au_keys": list(dataset_reader.AU_KEYS),
        "emotions": list(dataset_reader.EMOTIONS),
        "head_pose": list(dataset_reader.HEAD_POSE),
        "identity_fields": list(dataset_reader.IDENTITY_FIELDS),
        "classes": [{"id": cid, "name": name} for cid, name in reader.classes],
    }


def split_counts(reader: DatasetReader) -> dict[str, int]:
    """Samples per split, by the label's ``split`` value."""
    counts: dict[str, int] = {}
    for label in reader.labels:
        counts[label["split"]] = counts.get(label["split"], 0) + 1
    return counts


def label_json(label: dict[str, Any]) -> str:
    """A label as its ``labels.jsonl`` line (keys sorted, as the job wrote it)."""
    return json.dumps(label, sort_keys=True)
