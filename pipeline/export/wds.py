"""``--format webdataset``: tar shards for streaming, ``<job>-<split>-000000.tar`` on.

Each sample is one key, ``<job>_<sample:06d>`` (WebDataset cuts a file name's key at its
first dot, so a dot in the job name becomes ``_``), with its files as the job wrote them:
``.jpg`` (the image), ``.png`` (segmentation class ids, palette PNG), ``.exr`` (every
layer) when the job wrote EXRs, and ``.json`` (its ``labels.jsonl`` line). A shard holds
``shard_samples`` samples (the last fewer); ``shards.json`` lists the shards of each
split, so ``webdataset.WebDataset(urls)`` streams one split::

    import json, webdataset as wds
    urls = json.load(open("dataset-webdataset/shards.json"))["train"]
    for sample in wds.WebDataset([f"dataset-webdataset/{u}" for u in urls]).decode("pil"):
        sample["jpg"], sample["png"], sample["json"]["aus"]

Shards are written per split (train first), so a split never shares a shard.
"""

from __future__ import annotations

from pathlib import Path

import webdataset

from pipeline import files
from pipeline.export import label_json
from pipeline.outputs.dataset_reader import DatasetReader

EXTENSIONS = {"jpg": "jpg", "segmentation": "png", "exr": "exr"}
"""A label's ``files`` kind -> the extension it has in a shard."""


def write(reader: DatasetReader, folder: Path, shard_samples: int) -> None:
    """Write the shards and ``shards.json`` into ``folder``."""
    names: dict[str, list[str]] = {}
    prefix = reader.job.replace(".", "_")
    for split in ("train", "val"):
        labels = [label for label in reader.labels if label["split"] == split]
        if not labels:
            continue
        pattern = str(folder / f"{reader.job}-{split}-%06d.tar")
        # maxsize far above any shard: the shard's size is its sample count alone.
        with webdataset.ShardWriter(
            pattern, maxcount=shard_samples, maxsize=float("inf"), verbose=0
        ) as sink:
            for label in labels:
                entry: dict[str, object] = {"__key__": f"{prefix}_{label['sample']:06d}"}
                for kind, ext in EXTENSIONS.items():
                    if kind in label.get("files", {}):
                        entry[ext] = reader.path(label, kind).read_bytes()
                entry["json"] = label_json(label).encode()
                sink.write(entry)
            count = sink.shard
        names[split] = [Path(pattern % i).name for i in range(count)]
    files.write_json(folder / "shards.json", names)
