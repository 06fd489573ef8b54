"""The ``dataset`` section: how many labelled faces to sample, and the ranges and
weights they are drawn from."""

from __future__ import annotations

import dataclasses
from typing import Any

from pipeline.config.checker import Checker
from pipeline.config.messages import KeyPath, kind
from pipeline.config.parse_expression import au_amounts
from pipeline.config.person import ANCESTRIES, PEOPLE, PeopleDistribution
from pipeline.config.sections import (
    BEARD_NAMES,
    DATASET,
    DATASET_PEOPLE,
    DATASET_PRESET,
    HAIR_NAMES,
    MAX_AGE,
)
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
    if "people" in spec:
        values["people"] = people(ck, spec["people"], path + ("people",))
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


def people(ck: Checker, value: Any, path: KeyPath) -> PeopleDistribution:
    """``dataset.people``: the share of women, the ages (a range or a histogram of bins)
    and the ancestry odds, each left out its ``PEOPLE`` default."""
    spec = ck.section(DATASET_PEOPLE, value, path)
    fields = DATASET_PEOPLE.fields or {}
    values = ck.attrs(DATASET_PEOPLE, spec, path)  # female (age and ancestry: below)
    if "age" in spec:
        values.update(_ages(ck, spec["age"], path + ("age",), fields["age"]))
    if "ancestry" in spec:
        odds = _odds(ck, spec["ancestry"], path + ("ancestry",), fields["ancestry"])
        if odds is not None:
            values["ancestry"] = odds
    if "hair" in spec:
        hair_spec = fields["hair"]
        by_sex = ck.section(hair_spec, spec["hair"], path + ("hair",))
        for sex in ("female", "male"):
            if sex in by_sex:
                item = (hair_spec.fields or {})[sex]
                values[f"hair_{sex}"] = _weights(
                    ck, by_sex[sex], path + ("hair", sex), item, HAIR_NAMES
                )
    if "beard" in spec:
        values["beard"] = _weights(
            ck, spec["beard"], path + ("beard",), fields["beard"], BEARD_NAMES
        )
    return dataclasses.replace(PEOPLE, **values)


def _weights(
    ck: Checker, value: Any, path: KeyPath, spec: Any, names: tuple[str, ...]
) -> tuple[tuple[str, float], ...]:
    """Style (one of ``names``) -> odds, sorted by name; at least one above 0."""
    out = []
    for name, weight in ck.mapping(value, path).items():
        if ck.choice(name, path + (name,), names) is not None:
            checked = ck.check(spec.item, weight, path + (name,))
            if checked is not None:
                out.append((name, float(checked)))
    if out and not any(w > 0 for _, w in out):
        ck.fail(path, "the style odds sum to 0; give at least one odds above 0")
    return tuple(sorted(out))


def _ages(ck: Checker, value: Any, path: KeyPath, spec: Any) -> dict[str, Any]:
    """``people.age``: ``[lo, hi]`` (uniform) or ``{bins: [[lo, hi, weight], ...]}``."""
    pair, histogram = spec.options
    if isinstance(value, list | tuple):
        checked = ck.check(pair, value, path)
        return {} if checked is None else {"age": checked}
    if not isinstance(value, dict | None):
        ck.fail(path, pair.message.format(got=kind(value)))
        return {}
    n_problems = len(ck.problems)
    section = ck.section(histogram, value, path)
    if "bins" not in section:
        if len(ck.problems) == n_problems:  # not where a misspelt key said it already
            ck.fail(path, "an age histogram needs 'bins': [[lo, hi, weight], ...] in years")
        return {}
    bins_spec = (histogram.fields or {})["bins"]
    bins_path = path + ("bins",)
    raw = section["bins"]
    if not ck.shape(bins_spec, raw, bins_path):
        return {}
    bins = [_bin(ck, b, bins_path + (i,), bins_spec.item) for i, b in enumerate(raw)]
    if any(b is None for b in bins):
        return {}
    if not any(w > 0 for _, _, w in bins):  # type: ignore[misc]
        ck.fail(bins_path, "the bins' weights sum to 0; give at least one a weight above 0")
        return {}
    return {"age_bins": tuple(bins)}


def _bin(ck: Checker, value: Any, path: KeyPath, spec: Any) -> tuple[float, float, float] | None:
    """One age bin ``[lo, hi, weight]``: years ``lo < hi`` in range, a weight >= 0."""
    if not ck.shape(spec, value, path):
        return None
    lo, hi, weight = value
    years = [ck.number(v, path + (i,), *MAX_AGE) for i, v in enumerate((lo, hi))]
    amount = ck.number(weight, path + (2,))
    if amount is not None and amount < 0:
        ck.fail(path + (2,), f"a bin's weight must not be negative, got {weight}")
        amount = None
    if None in years or amount is None:
        return None
    if not years[0] < years[1]:  # type: ignore[operator]
        ck.fail(path, f"lo {lo} must be below hi {hi}")
        return None
    return float(years[0]), float(years[1]), float(amount)  # type: ignore[arg-type]


def _odds(ck: Checker, value: Any, path: KeyPath, spec: Any) -> tuple[float, ...] | None:
    """``people.ancestry``: odds by ancestry (``ANCESTRIES`` order), one above 0."""
    n_problems = len(ck.problems)
    section = ck.section(spec, value, path)
    odds = [ck.get(spec, section, name, path) if name in section else 0.0 for name in ANCESTRIES]
    if any(v is None for v in odds) or len(ck.problems) > n_problems:
        return None
    if not any(v > 0 for v in odds):
        ck.fail(path, "the ancestry odds sum to 0; give at least one odds above 0")
        return None
    return tuple(float(v) for v in odds)
