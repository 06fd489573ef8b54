"""The ``dataset`` section: how many labelled faces to sample, and the ranges and
weights they are drawn from."""

from __future__ import annotations

from typing import Any

from pipeline.config.checker import Checker
from pipeline.config.messages import KeyPath
from pipeline.config.parse_expression import au_amounts
from pipeline.config.sections import DATASET, DATASET_PRESET
from pipeline.config.types import DATASET_EMOTIONS, DatasetConfig
from pipeline.motion import facs

SUBSECTIONS = ("head", "gaze", "camera", "lighting")
"""The keys of ``dataset`` whose own keys fill the record's fields (``head.yaw`` fills
``head_yaw``)."""


def dataset(ck: Checker, value: Any) -> DatasetConfig:
    """``dataset``: the record, each key checked, each absent key its default."""
    path: KeyPath = ("dataset",)
    spec = ck.section(DATASET, value, path)
    if "samples" not in spec:
        ck.fail(path, "a data set needs 'samples': how many images")
    fields = DATASET.fields or {}
    values = {}
    for key in SUBSECTIONS:
        sub = ck.section(fields[key], spec.get(key), path + (key,))
        values.update(ck.attrs(fields[key], sub, path + (key,)))
    if "emotions" in spec:
        values["emotions"] = _emotions(ck, spec["emotions"], path + ("emotions",))
    values.update(ck.attrs(DATASET, spec, path))
    values["presets"] = _presets(ck, spec.get("presets"), path + ("presets",), values)
    for key in ("lighting", "modes"):
        if key in values:
            values[key] = tuple(dict.fromkeys(values[key]))
    return DatasetConfig(**{"samples": 1, **values})


def _emotions(ck: Checker, value: Any, path: KeyPath) -> tuple[tuple[str, float], ...]:
    """``dataset.emotions``: sampling weight per emotion label, one of them above 0."""
    raw = ck.mapping(value, path)
    weight = (DATASET.fields or {})["emotions"].item
    picked = []
    for name, amount in raw.items():
        if ck.choice(name, path + (name,), DATASET_EMOTIONS) is not None:
            checked = ck.check(weight, amount, path + (name,))  # type: ignore[arg-type]
            if checked is not None:
                picked.append((name, checked))
    if raw and not any(w > 0 for _, w in picked) and len(picked) == len(raw):
        ck.fail(path, "at least one emotion needs a weight above 0")
    return tuple(picked) or DatasetConfig.emotions


def _presets(
    ck: Checker, value: Any, path: KeyPath, values: dict[str, Any]
) -> tuple[tuple[str, str, tuple[tuple[str, float], ...]], ...]:
    """``dataset.presets``: per emotion, its mapping (default: ``dataset.mapping``) and
    the AUs added to that mapping's preset."""
    mapping = values.get("mapping", DatasetConfig.mapping)
    out = []
    for name, entry in ck.mapping(value, path).items():
        epath = path + (name,)
        entry = ck.section(DATASET_PRESET, entry, epath)
        if ck.choice(name, epath, facs.EMOTIONS) is None:
            continue
        own = mapping
        if "mapping" in entry:
            own = ck.get(DATASET_PRESET, entry, "mapping", epath) or mapping
        added = au_amounts(ck, entry.get("aus"), epath + ("aus",))
        out.append((name, own, tuple(added.items())))
    return tuple(out)
