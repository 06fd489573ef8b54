"""A data set's job-wide files (labels, split lists, datasheet, manifest, sheets) and
its check against the seed."""

from __future__ import annotations

import dataclasses
import json
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pipeline import files
from pipeline.config import JobConfig
from pipeline.config.person import ANCESTRIES
from pipeline.jobs import frame
from pipeline.jobs.sampling import au_order, dataset_config, person, plan
from pipeline.jobs.summary import package_versions
from pipeline.outputs import labels, writers
from pipeline.render import segmentation

SHEET_SAMPLES = 24
"""The contact sheet shows the first this many samples on disk."""
HISTOGRAM_BINS = 10
AGE_EDGES = tuple(range(10, 91, 10))
"""Decades the datasheet counts the identities' ages in (``IdentityParams.age`` is 18 to
90 years; the last bin holds 80 to 90 inclusive)."""
FEMALE_BELOW = 0.5
"""A person whose ``sex`` is below this is counted a woman."""


def _states(config: JobConfig, job_dir: Path) -> list[dict[str, Any]]:
    states = []
    for index in range(dataset_config(config).samples):
        state = files.read_state(frame.state_path(config, job_dir, index))
        if state is not None:
            states.append(state)
    return states


def histogram(values: Sequence[float], bounds: tuple[float, float]) -> dict[str, list]:
    """``{"edges": [...], "counts": [...]}`` over ``bounds`` in ``HISTOGRAM_BINS`` bins."""
    lo, hi = bounds
    if hi <= lo:
        hi = lo + 1e-9
    counts, edges = np.histogram(np.asarray(values, np.float64), HISTOGRAM_BINS, (lo, hi))
    return {"edges": [round(float(e), 6) for e in edges], "counts": counts.tolist()}


def people_counts(persons: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """How many of ``persons`` (labels' ``identity_params``) there are, women and men
    (``FEMALE_BELOW``), in each decade of age (``AGE_EDGES``) and of each dominant
    ancestry (the largest weight)."""
    ages = np.asarray([p["age"] for p in persons], np.float64)
    counts, edges = np.histogram(ages, AGE_EDGES)
    dominant = Counter(max(ANCESTRIES, key=lambda name: p[name]) for p in persons)
    women = sum(1 for p in persons if p["sex"] < FEMALE_BELOW)
    return {
        "identities": len(persons),
        "sex": {"female": women, "male": len(persons) - women},
        "age": {"edges": [int(e) for e in edges], "counts": counts.tolist()},
        "ancestry": {name: dominant.get(name, 0) for name in ANCESTRIES},
    }


def people_sheet(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``dataset.json``'s ``people``: ``people_counts`` of the data set's identities
    (each once, the base head left out), and per split of the identities in it."""

    def persons(split: str | None) -> list[dict[str, Any]]:
        seen: dict[int, dict[str, Any]] = {}
        for r in records:
            if r.get("identity_params") is not None and split in (None, r["split"]):
                seen.setdefault(r["identity"], r["identity_params"])
        return [seen[k] for k in sorted(seen)]

    return {
        **people_counts(persons(None)),
        "split": {split: people_counts(persons(split)) for split in ("train", "val")},
    }


def datasheet(config: JobConfig, records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``dataset.json``: counts and histograms of every sampled quantity in ``records``
    (the labels on disk), the identities' people (``people_sheet``), plus the sampling
    settings and the class table."""
    ds = dataset_config(config)
    ranges = {
        "intensity": ("intensity", None, ds.intensity),
        "head_pose.yaw": ("head_pose", "yaw", ds.head_yaw),
        "head_pose.pitch": ("head_pose", "pitch", ds.head_pitch),
        "head_pose.roll": ("head_pose", "roll", ds.head_roll),
        "gaze.yaw": ("gaze", "yaw", ds.gaze_yaw),
        "gaze.pitch": ("gaze", "pitch", ds.gaze_pitch),
        "camera.distance": ("camera_sampled", "distance", ds.camera_distance),
        "camera.yaw": ("camera_sampled", "yaw", ds.camera_yaw),
        "camera.pitch": ("camera_sampled", "pitch", ds.camera_pitch),
        "lighting.rotation": ("lighting", "rotation", ds.light_rotation),
    }
    histograms = {}
    for name, (key, sub, bounds) in ranges.items():
        values = [r[key] if sub is None else r[key][sub] for r in records]
        histograms[name] = histogram(values, bounds)
    au_keys = sorted({k for r in records for k in r["aus"]}, key=au_order)
    for key in au_keys:
        histograms[f"aus.{key}"] = histogram([r["aus"].get(key, 0.0) for r in records], (0, 1))
    pixels: Counter[str] = Counter()
    for r in records:
        pixels.update(r.get("segmentation", {}))
    identities = Counter(str(r["identity"]) for r in records)
    return {
        "job": config.job,
        "samples": ds.samples,
        "on_disk": len(records),
        "seed": ds.seed,
        "counts": {
            "split": dict(Counter(r["split"] for r in records)),
            "emotion": dict(Counter(r["emotion"] for r in records)),
            "lighting": dict(Counter(r["lighting"]["preset"] for r in records)),
            "mode": dict(Counter(r["mode"] for r in records)),
            "identities": len(identities),
            "identity": dict(identities),
            "aus": {k: sum(1 for r in records if k in r["aus"]) for k in au_keys},
        },
        "histograms": histograms,
        "people": people_sheet(records),
        "segmentation": {
            "classes": [
                {"id": cid, "name": name, "colour": list(colour)}
                for cid, name, colour in segmentation.CLASSES
            ],
            "pixels": dict(sorted(pixels.items())),
        },
        "sampling": {
            k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(ds).items()
        },
        "resolution": list(config.render.resolution),
    }


def write_job_files(
    config: JobConfig,
    job_dir: Path,
    variant: str = "",
    seconds: dict[str, float] | None = None,
    log: Callable[[str], None] = lambda message: None,
) -> None:
    """Write the job-level files from every sample's state record on disk, in index
    order: ``labels.jsonl``, ``train.txt``/``val.txt``, ``dataset.json``,
    ``manifest.json``, ``contact_sheet.jpg``, ``segmentation_sheet.jpg``."""
    states = _states(config, job_dir)
    records = [s["label"] for s in states]
    lines = [json.dumps(r, sort_keys=True) for r in records]
    files.write_bytes(job_dir / "labels.jsonl", ("\n".join(lines) + "\n").encode())
    for split in ("train", "val"):
        names = [r["files"] for r in records if r["split"] == split]
        paths = [f.get("jpg") or f.get("exr") or "" for f in names]
        files.write_bytes(job_dir / f"{split}.txt", "".join(p + "\n" for p in paths).encode())
    files.write_json(job_dir / "dataset.json", datasheet(config, records))
    width, height = config.render.resolution
    files.write_json(
        job_dir / "manifest.json",
        {
            "job": config.job,
            "kind": "dataset",
            "config": str(Path(config.source).resolve()),
            "config_hash": config.config_hash,
            "asset": config.asset,
            "versions": package_versions(),
            "variant": variant,
            "resolution": [width, height],
            "spp": config.render.spp,
            "seed": config.render.seed,
            "samples": [{k: v for k, v in s.items() if k != "label"} for s in states],
            "last_run_seconds": seconds or {},
        },
    )
    _write_sheet(config, job_dir, records)


def check(config: JobConfig, job_dir: Path) -> list[str]:
    """Problems with the data set on disk (empty: it validates): every sample has a label
    line whose sampled parameters and person are those ``plan`` and ``person`` draw from
    the config (so the same seed gave the same data set), its AUs and angles are inside
    the config's bounds, its files exist, its segmentation holds only known class ids
    and covers every pixel the image's alpha covers (when the EXR is there), and the
    split lists match the labels."""
    ds = dataset_config(config)
    problems: list[str] = []
    path = job_dir / "labels.jsonl"
    try:
        records = [json.loads(line) for line in path.read_text().splitlines() if line]
    except (OSError, ValueError) as exc:
        return [f"{path}: unreadable ({exc})"]
    by_sample = {r.get("sample"): r for r in records}
    known = set(segmentation.CLASS_IDS.values())
    for sample in plan(config):
        where = f"{path}: sample {sample.index + 1}"
        record = by_sample.get(sample.index + 1)
        if record is None:
            problems.append(f"{where}: no label")
            continue
        expected = json.loads(json.dumps(sample.to_json()))
        drawn = {k: record.get(k) for k in expected}
        if drawn != expected:
            bad = sorted(k for k in expected if drawn[k] != expected[k])
            problems.append(f"{where}: {', '.join(bad)} differ from what seed {ds.seed} draws")
        drawn_person = json.loads(
            json.dumps(labels.identity_label(person(config, sample.identity)))
        )
        if record.get("identity_params") != drawn_person:
            problems.append(
                f"{where}: identity_params differ from the person identity seed "
                f"{sample.identity} draws"
            )
        aus = record.get("aus", {})
        sampled = {k: round(float(np.float32(v)), 6) for k, v in sample.all_aus().items()}
        if dict(aus) != {k: v for k, v in sampled.items() if v > 0}:
            problems.append(f"{where}: AUs differ from the sampled ones")
        if any(not 0.0 <= v <= 1.0 for v in aus.values()):
            problems.append(f"{where}: an AU intensity is outside [0, 1]")
        for ranges, values in (
            ((ds.head_yaw, ds.head_pitch, ds.head_roll), sample.head),
            ((ds.gaze_yaw, ds.gaze_pitch), sample.gaze),
            ((ds.camera_distance, ds.camera_yaw, ds.camera_pitch), sample.camera),
            ((ds.intensity,) if sample.aus else (), (sample.intensity,) if sample.aus else ()),
            ((ds.light_rotation,), (sample.light_rotation,)),
        ):
            for (lo, hi), v in zip(ranges, values, strict=True):
                if not lo <= v <= hi:
                    problems.append(f"{where}: {v} is outside [{lo}, {hi}]")
        names = record.get("files", {})
        for rel in names.values():
            if not (job_dir / rel).is_file():
                problems.append(f"{where}: {rel} is missing")
        if "segmentation" in names and (job_dir / names["segmentation"]).is_file():
            ids = segmentation.read_png(job_dir / names["segmentation"])
            if not set(np.unique(ids).tolist()) <= known:
                problems.append(f"{where}: unknown class ids in {names['segmentation']}")
            if "exr" in names and (job_dir / names["exr"]).is_file():
                alpha = np.asarray(writers.read_exr(job_dir / names["exr"])["A"], np.float32)
                if ((alpha > 0) != (ids > 0)).any():
                    problems.append(f"{where}: segmentation and alpha disagree")
        if len(record.get("landmarks", {}).get("ibug68", {}).get("points2d", [])) != 68:
            problems.append(f"{where}: not 68 ibug landmarks")
    for split in ("train", "val"):
        listed = (
            (job_dir / f"{split}.txt").read_text().split()
            if (job_dir / f"{split}.txt").is_file()
            else []
        )
        labelled = [
            (r["files"].get("jpg") or r["files"].get("exr") or "")
            for r in records
            if r.get("split") == split
        ]
        if listed != labelled:
            problems.append(
                f"{job_dir / (split + '.txt')}: does not list the {split} samples of the labels"
            )
    return problems


def _write_sheet(config: JobConfig, job_dir: Path, records: Sequence[dict[str, Any]]) -> None:
    if "sheet" not in config.output.kinds or "jpg" not in config.output.kinds:
        return
    from PIL import Image

    from pipeline.outputs import media

    picked = [r for r in records if (job_dir / r["files"].get("jpg", "")).is_file()]
    picked = picked[:SHEET_SAMPLES]
    if not picked:
        return
    images, captions = [], []
    for r in picked:
        with Image.open(job_dir / r["files"]["jpg"]) as image:
            images.append(np.asarray(image.convert("RGB")))
        captions.append(f"{r['sample']:04d} {r['emotion']} id {r['identity']}")
    media.write_contact_sheet(
        job_dir / "contact_sheet.jpg",
        images,
        captions,
        title=f"{config.job}  ({len(records)} of {dataset_config(config).samples} samples)",
    )
    masks = [r for r in picked if (job_dir / r["files"].get("segmentation", "")).is_file()]
    if masks:  # the same samples' classes in the palette colours, to check them by eye
        colours = np.array(segmentation.palette(), np.uint8).reshape(256, 3)
        media.write_contact_sheet(
            job_dir / "segmentation_sheet.jpg",
            [colours[segmentation.read_png(job_dir / r["files"]["segmentation"])] for r in masks],
            [f"{r['sample']:04d} {r['emotion']}" for r in masks],
            title=f"{config.job}  segmentation (pipeline/render/segmentation.py CLASSES)",
        )
