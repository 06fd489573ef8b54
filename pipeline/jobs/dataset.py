"""Dataset mode: N labelled faces sampled from a seed, one image each.

Takes a job whose config has a ``dataset:`` section (``config.DatasetConfig``); gives,
under ``<root>/<job>/``::

    frames/<job>.000001.jpg         the image (sRGB, background composited)
    exr/<job>.000001.exr            linear RGBA + albedo/normal/depth/masks as for frames,
                                    plus seg.id and seg.<class> coverage layers
    segmentation/<job>.000001.png   8-bit palette PNG, pixel value = class id
                                    (``pipeline.render.segmentation.CLASSES``)
    state/000001.json               the sample's input hash, files, timings and label
    labels.jsonl                    one line per sample: sampled parameters, AUs, emotion,
                                    head pose, gaze, camera, lighting, 2D/3D landmarks
    train.txt, val.txt              the split: one image path per line
    dataset.json                    datasheet: counts and histograms of every sampled quantity
    manifest.json, contact_sheet.jpg, segmentation_sheet.jpg (the same samples' classes)

A sample is drawn from its own generators, seeded by ``(dataset.seed, index, 0)`` and
``(..., 1)`` for its AUs, with a fixed order of draws, so sample i is the same in any
subset, order or process: shards and workers split the indices freely (``plan``,
``render_samples``, ``write_job_files``). For each sample, in order: the split (when splitting
by sample), identity, emotion (by weight), intensity, head yaw/pitch/roll, gaze
yaw/pitch, camera distance/yaw/pitch, lighting preset, its rotation about the vertical
axis and the render mode; and from the AU stream, per preset AU a scale in
[1 - au_jitter, 1 + au_jitter] and whether it drops out. Expression AUs come from the
mapping's emotion presets (``facs.PRESETS``), or from ``dataset.presets`` where it gives
an emotion another mapping or adds AUs, so AUs co-occur as the emotion's do; head pose
and gaze become AUs 51-56 and 61-64 at the angles ``pipeline.deform.headpose`` gives a full
contraction.

With two or more identities the split is by identity (validation faces are never seen
in training): ``round(identities * val_fraction)`` of them, at least one when
``val_fraction > 0``, picked from the seed. With fewer, each sample is drawn into the
validation split with probability ``val_fraction``.

Example::

    dataset:
      samples: 200
      seed: 1
      identities: 40
      emotions: {neutral: 1, happiness: 2, surprise: 1}
      head: {yaw: [-20, 20]}
      lighting: {presets: [three-point, studio], rotation: [-45, 45]}
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline import files
from pipeline.config import (
    DATASET_GAZE_LIMITS,
    DATASET_HEAD_LIMITS,
    DATASET_NEUTRAL,
    CameraConfig,
    DatasetConfig,
    JobConfig,
)
from pipeline.face import identity, rig
from pipeline.jobs import frame
from pipeline.jobs.summary import RunSummary, package_versions
from pipeline.motion import facs
from pipeline.outputs import labels, writers
from pipeline.render import camera, segmentation

HEAD_AUS = {"yaw": ("AU51", "AU52"), "pitch": ("AU53", "AU54"), "roll": ("AU55", "AU56")}
"""Head angle -> (AU for a positive angle, AU for a negative one); see ``headpose``."""
GAZE_AUS = {"yaw": ("AU61", "AU62"), "pitch": ("AU63", "AU64")}
SHEET_SAMPLES = 24
"""The contact sheet shows the first this many samples on disk."""
HISTOGRAM_BINS = 10


@dataclass(frozen=True)
class Sample:
    """One sampled face: everything that decides its image and label.

    Angles are degrees; ``aus`` are the expression's AUs (canonical keys, in [0, 1]);
    head pose and gaze add their own AUs in ``all_aus``. ``identity`` is the identity
    seed (``pipeline.face.identity.from_seed``), None for the base head.
    """

    index: int
    split: str
    identity: int | None
    emotion: str
    intensity: float
    aus: tuple[tuple[str, float], ...]
    head: tuple[float, float, float]
    """yaw (toward the subject's left), pitch (up), roll (crown toward the left)."""
    gaze: tuple[float, float]
    """yaw (toward the subject's left), pitch (up)."""
    camera: tuple[float, float, float]
    """distance (m), yaw, pitch."""
    lighting: str
    light_rotation: float
    mode: str

    def all_aus(self) -> dict[str, float]:
        """Expression AUs plus the head-pose and gaze AUs, by canonical key."""
        out = dict(self.aus)
        for angles, limits, aus in (
            (self.head, DATASET_HEAD_LIMITS, HEAD_AUS),
            (self.gaze, DATASET_GAZE_LIMITS, GAZE_AUS),
        ):
            for angle, (name, limit) in zip(angles, limits.items(), strict=True):
                if angle != 0:
                    out[aus[name][0 if angle > 0 else 1]] = min(abs(angle) / limit, 1.0)
        return out

    def camera_config(self, base: CameraConfig) -> CameraConfig:
        """``base`` (fov, target) at this sample's distance, yaw and pitch, held still."""
        distance, yaw, pitch = self.camera
        return dataclasses.replace(
            base, distance=distance, yaw=yaw, pitch=pitch, turntable=0.0, fit_face=None
        )

    def to_json(self) -> dict[str, Any]:
        """The sampled parameters as label fields."""
        return {
            "sample": self.index + 1,
            "split": self.split,
            "identity": self.identity,
            "emotion": self.emotion,
            "intensity": round(self.intensity, 6),
            "head_pose": dict(zip(("yaw", "pitch", "roll"), map(_r, self.head), strict=True)),
            "gaze": dict(zip(("yaw", "pitch"), map(_r, self.gaze), strict=True)),
            "camera_sampled": dict(
                zip(("distance", "yaw", "pitch"), map(_r, self.camera), strict=True)
            ),
            "lighting": {"preset": self.lighting, "rotation": _r(self.light_rotation)},
            "mode": self.mode,
        }


def _r(value: float) -> float:
    return round(float(value), 6)


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    lo, hi = bounds
    return float(lo + (hi - lo) * rng.random())  # exactly lo when lo == hi


def val_identities(ds: DatasetConfig) -> frozenset[int]:
    """Identity seeds in the validation split (empty when splitting by sample)."""
    if ds.identities < 2 or ds.val_fraction <= 0:
        return frozenset()
    n_val = min(max(int(round(ds.identities * ds.val_fraction)), 1), ds.identities - 1)
    order = np.random.default_rng([ds.seed, 2**32 - 1]).permutation(ds.identities)
    return frozenset(int(i) for i in order[:n_val])


def draw(ds: DatasetConfig, index: int, val: frozenset[int] = frozenset()) -> Sample:
    """Sample ``index`` of the data set (see the module docstring for the draw order);
    ``val`` is ``val_identities(ds)``, passed in so that it is computed once."""
    rng = np.random.default_rng([ds.seed, index, 0])
    # The AU draws have their own stream: a preset with more or fewer AUs (another
    # mapping, a retuned table) changes those, not the pose, camera or lighting.
    au_rng = np.random.default_rng([ds.seed, index, 1])
    by_sample_val = rng.random() < ds.val_fraction
    identity = int(rng.integers(ds.identities)) if ds.identities > 0 else None
    if ds.identities >= 2:
        split = "val" if identity in val else "train"
    else:
        split = "val" if by_sample_val else "train"
    names = [name for name, _ in ds.emotions]
    weights = np.array([w for _, w in ds.emotions], np.float64)
    emotion = names[int(rng.choice(len(names), p=weights / weights.sum()))]
    intensity = _uniform(rng, ds.intensity)
    aus: dict[str, float] = {}
    if emotion != DATASET_NEUTRAL:
        _, table = ds.emotion_preset(emotion)
        preset = {key: value * intensity for key, value in table.items()}
        for key, value in preset.items():
            scale = 1.0 + ds.au_jitter * (2.0 * au_rng.random() - 1.0)
            dropped = au_rng.random() < ds.au_dropout
            if not dropped:
                aus[key] = float(np.clip(value * scale, 0.0, 1.0))
        if not aus and preset:  # never an emotion label on a neutral face
            key, value = max(preset.items(), key=lambda kv: kv[1])
            aus[key] = float(np.clip(value, 0.0, 1.0))
    else:
        intensity = 0.0
    head = (_uniform(rng, ds.head_yaw), _uniform(rng, ds.head_pitch), _uniform(rng, ds.head_roll))
    gaze = (_uniform(rng, ds.gaze_yaw), _uniform(rng, ds.gaze_pitch))
    cam = (
        _uniform(rng, ds.camera_distance),
        _uniform(rng, ds.camera_yaw),
        _uniform(rng, ds.camera_pitch),
    )
    lighting = ds.lighting[int(rng.integers(len(ds.lighting)))]
    rotation = _uniform(rng, ds.light_rotation)
    mode = ds.modes[int(rng.integers(len(ds.modes)))]
    return Sample(
        index=index,
        split=split,
        identity=identity,
        emotion=emotion,
        intensity=intensity,
        aus=tuple(sorted(aus.items(), key=lambda kv: _au_order(kv[0]))),
        head=head,
        gaze=gaze,
        camera=cam,
        lighting=lighting,
        light_rotation=rotation,
        mode=mode,
    )


def _au_order(key: str) -> tuple[int, str]:
    parsed = facs.parse_au(key)
    return parsed.number, parsed.side or ""


def plan(config: JobConfig) -> list[Sample]:
    """Every sample of the job's data set, index order (``len == dataset.samples``)."""
    ds = _dataset(config)
    val = val_identities(ds)
    return [draw(ds, i, val) for i in range(ds.samples)]


def samples_at(config: JobConfig, indices: Iterable[int]) -> list[Sample]:
    """The samples at ``indices`` (0-based), without drawing the others."""
    ds = _dataset(config)
    val = val_identities(ds)
    return [draw(ds, i, val) for i in indices]


def _dataset(config: JobConfig) -> DatasetConfig:
    if config.dataset is None:
        raise ValueError(f"{config.source}: the job has no dataset: section")
    return config.dataset


# --------------------------------------------------------------------------- rendering


@dataclass
class RenderedSample:
    """A sample's arrays, ready to write: the frame, its pose and its class ids."""

    sample: Sample
    frame: Any
    """``render.Frame``."""
    pose: np.ndarray
    camera: camera.Camera
    rig: rig.Rig
    au_keys: tuple[str, ...]
    au_values: np.ndarray
    coverage: np.ndarray | None
    class_ids: np.ndarray | None
    timings: dict[str, float]


class SampleRenderer:
    """Builds the rig once and one ``render.Renderer`` per (lighting, mode), lazily, and
    renders samples through them: camera, lights, mesh and textures change through
    scene parameters, never a rebuild. Build one per process (or Ray actor)."""

    IDENTITY_CACHE = 4
    """Identity rigs kept; ``render_samples`` renders samples grouped by identity."""

    def __init__(self, config: JobConfig, log: Callable[[str], None] = lambda message: None):
        from pipeline.render import render

        self.config = config
        self.variant = render.select_variant(config.render.variant)
        self.base = rig.build(config)
        self.classes = segmentation.rig_classes(self.base)
        self._renderers: dict[tuple[str, str], Any] = {}
        self._holds: dict[tuple[str, str], int | None] = {}
        """Identity whose textures each renderer's scene holds."""
        self._rigs: dict[int, Any] = {}
        self.log = log

    def rig_for(self, sample: Sample) -> tuple[rig.Rig, Any]:
        """The identity's rig and its identity parameters (None: the base head)."""
        if sample.identity is None:
            return self.base, None
        if sample.identity not in self._rigs:
            if len(self._rigs) >= self.IDENTITY_CACHE:
                self._rigs.pop(next(iter(self._rigs)))
            params = identity.from_seed(sample.identity)
            self._rigs[sample.identity] = (identity.apply(self.base, params), params)
        return self._rigs[sample.identity]

    def renderer_for(self, sample: Sample) -> Any:
        """The scene for the sample's lighting preset and render mode (built once, from
        the sample's identity so that its textures are in-memory and replaceable), with
        the sample's identity textures in it."""
        from pipeline.render import render

        key = (sample.lighting, sample.mode)
        the_rig, params = self.rig_for(sample)
        identity = sample.identity if params is not None else None
        if key not in self._renderers:
            settings = dataclasses.replace(
                self.config.render, lighting=sample.lighting, mode=sample.mode
            )
            self._holds[key] = identity
            self._renderers[key] = render.Renderer(
                the_rig,
                self.config.camera,
                settings,
                self.variant,
                with_masks="exr" in self.config.output.kinds,
            )
        elif self._holds[key] != identity:
            self._renderers[key].set_identity(the_rig)
            self._holds[key] = identity
        return self._renderers[key]

    def render(self, samples: Sequence[Sample]) -> Iterable[RenderedSample]:
        """Render ``samples`` (posed together per identity), yielding each as it is done."""
        for group in by_identity(samples):
            the_rig, params = self.rig_for(group[0])
            keys = tuple(sorted({k for s in group for k in s.all_aus()}, key=_au_order))
            values = np.array([[s.all_aus().get(k, 0.0) for k in keys] for s in group])
            matrix = facs.au_matrix([facs.parse_au(k) for k in keys], the_rig.channel_names)
            factors = np.clip(values @ matrix, 0.0, 1.0).astype(np.float32)
            t0 = time.perf_counter()
            posed = frame.pose_frames(the_rig, factors)
            deform_each = (time.perf_counter() - t0) / len(group)
            eyes = segmentation.eye_classes(the_rig)
            for k, sample in enumerate(group):
                yield self._one(
                    sample, the_rig, params, posed, k, keys, values[k], eyes, deform_each
                )

    def _one(self, sample, the_rig, params, posed, k, keys, values, eyes, deform_s):
        renderer = self.renderer_for(sample)
        parts = {part.name: part.positions for part in the_rig.parts}  # identity moves them
        parts.update({name: p[k] for name, p in posed.parts.items()})
        renderer.set_light_rotation(sample.lighting, sample.light_rotation)
        frame_camera = sample.camera_config(self.config.camera)
        aus = dict(zip(keys, map(float, values), strict=True))
        passes = renderer.render_passes(posed.skin[k], frame_camera, parts, aus=aus)
        cover = ids = None
        timings: dict[str, float] = {"deform": deform_s}
        if _dataset(self.config).segmentation:
            t0 = time.perf_counter()
            hits = renderer.hit_samples(segmentation.HIT_SAMPLES)
            shapes = segmentation.shapes(
                the_rig, posed.skin[k], parts, self.classes, renderer.part_names
            )
            cover = segmentation.coverage(segmentation.classify(hits, shapes, eyes))
            timings["segmentation"] = time.perf_counter() - t0
        finished = passes.finish()
        if cover is not None:
            ids = segmentation.class_image(cover, finished.rgba[..., 3])
        return RenderedSample(
            sample=sample,
            frame=finished,
            pose=posed.skin[k],
            camera=camera.build(frame_camera, self.config.render.resolution),
            rig=the_rig,
            au_keys=keys,
            au_values=np.asarray(values, np.float32),
            coverage=cover,
            class_ids=ids,
            timings={**finished.timings, **timings},
        )


def by_identity(samples: Sequence[Sample]) -> list[list[Sample]]:
    """Samples grouped by identity (first appearance order), then by scene, in runs of at
    most ``frame.DEFORM_CHUNK``: one group is posed in one launch, so this bounds memory
    at a chunk's poses however many samples an identity has."""
    groups: dict[int | None, list[Sample]] = {}
    for s in samples:
        groups.setdefault(s.identity, []).append(s)
    chunk = frame.DEFORM_CHUNK
    out = []
    for group in groups.values():
        ordered = sorted(group, key=lambda s: (s.lighting, s.mode, s.index))
        out += [ordered[i : i + chunk] for i in range(0, len(ordered), chunk)]
    return out


# --------------------------------------------------------------------------- files


def input_hash(config: JobConfig, sample: Sample, asset_hash: str, versions: dict) -> str:
    """Hash of everything that decides one sample's files and label."""
    digest = hashlib.sha256()
    for part in (
        asset_hash,
        repr(sample),
        repr(_dataset(config).emotion_preset(sample.emotion)[0]),
        repr((config.camera.fov, config.camera.target)),
        repr(config.render),
        repr((config.output.kinds, config.output.jpg_quality, config.output.exr_half)),
        repr(_dataset(config).segmentation),
        repr(sorted(versions.items())),
    ):
        digest.update(part.encode())
    return digest.hexdigest()[:20]


def _write_sample(
    config: JobConfig, job_dir: Path, done: RenderedSample, hash_: str
) -> dict[str, float]:
    """Write one sample's files, its state record last; returns its timings."""
    sample, finished = done.sample, done.frame
    label = labels.frame_label(
        labels.LabelInput(
            index=sample.index,
            time=0.0,
            au_keys=done.au_keys,
            au_values=done.au_values,
            emotion=sample.emotion,
            mapping=_dataset(config).emotion_preset(sample.emotion)[0],
            camera=done.camera,
            pose=done.pose,
            landmarks=done.rig.landmarks,
            depth=finished.depth,
        )
    )
    label.pop("time")
    label.update(sample.to_json())
    t0 = time.perf_counter()
    names = frame.output_files(config, sample.index)
    label["files"] = names
    if done.class_ids is not None:
        label["segmentation"] = segmentation.counts(done.class_ids)
    seg_layers = None
    if "exr" in names and done.coverage is not None and done.class_ids is not None:
        seg_layers = segmentation.exr_layers(done.coverage, done.class_ids, config.output.exr_half)
    frame.write_images(config, job_dir, names, finished, seg_layers)
    if "segmentation" in names and done.class_ids is not None:
        files.write_bytes(
            files.inside(job_dir, names["segmentation"]),
            segmentation.png_bytes(done.class_ids),
        )
    timings = dict(done.timings, write=time.perf_counter() - t0)
    files.write_json(
        frame.state_path(config, job_dir, sample.index),
        {
            "sample": sample.index + 1,
            "input_hash": hash_,
            "files": names,
            "seconds": timings,
            "label": label,
        },
    )
    return timings


def render_samples(
    config: JobConfig,
    indices: Sequence[int],
    job_dir: Path,
    renderer: SampleRenderer | None = None,
    log: Callable[[str], None] = lambda message: print(message, file=sys.stderr),
    tick: Callable[[int, int], None] | None = None,
    stop_requested: Callable[[], bool] = lambda: False,
) -> tuple[list[int], list[int]]:
    """Render and write the samples at ``indices`` (0-based) into ``job_dir``.

    Takes no lock and writes no job-level file (``write_job_files`` does); a sample whose
    state record matches its input hash and whose files exist is skipped. Returns
    (rendered, skipped) indices. ``tick(done, index)`` is called after each sample.
    """
    renderer = renderer or SampleRenderer(config, log)
    versions = package_versions()
    wanted = samples_at(config, indices)
    hashes = {s.index: input_hash(config, s, renderer.base.asset_hash, versions) for s in wanted}
    todo = [s for s in wanted if not frame.is_done(config, job_dir, s.index, hashes[s.index])]
    skipped = sorted(set(hashes) - {s.index for s in todo})
    rendered: list[int] = []
    with writers.BackgroundWriter(frame.WRITE_QUEUE) as writer:
        for done in renderer.render(todo):
            if stop_requested():
                raise KeyboardInterrupt
            index = done.sample.index
            writer.submit(functools.partial(_write_sample, config, job_dir, done, hashes[index]))
            rendered.append(index)
            if tick:
                tick(len(rendered), index)
    return sorted(rendered), skipped


# --------------------------------------------------------------------------- job files


def _states(config: JobConfig, job_dir: Path) -> list[dict[str, Any]]:
    states = []
    for index in range(_dataset(config).samples):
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


def datasheet(config: JobConfig, records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``dataset.json``: counts and histograms of every sampled quantity in ``records``
    (the labels on disk), plus the sampling settings and the class table."""
    ds = _dataset(config)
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
    au_keys = sorted({k for r in records for k in r["aus"]}, key=_au_order)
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
    line whose sampled parameters are those ``plan`` draws from the config (so the same
    seed gave the same data set), its AUs and angles are inside the config's bounds, its
    files exist, its segmentation holds only known class ids and covers every pixel the
    image's alpha covers (when the EXR is there), and the split lists match the labels."""
    ds = _dataset(config)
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
        title=f"{config.job}  ({len(records)} of {_dataset(config).samples} samples)",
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


def run(
    config: JobConfig,
    dry_run: bool = False,
    progress: Callable[[int], Callable[[int, int], None]] | None = None,
    log: Callable[[str], None] = lambda message: print(message, file=sys.stderr),
    stop_requested: Callable[[], bool] = lambda: False,
) -> RunSummary:
    """Render the selected samples (``config.frame_indices``) under the job lock, then
    ``write_job_files``; the data-set counterpart of ``clip.run``."""
    started = time.perf_counter()
    job_dir = files.inside(Path(config.output.root), config.job)
    indices = list(config.frame_indices)
    if dry_run:
        from pipeline.render import render

        variant = render.select_variant(config.render.variant)
        counts = Counter(s.emotion for s in samples_at(config, indices))
        log(
            f"{config.job}: data set of {_dataset(config).samples} sample(s), {len(indices)} "
            f"selected ({dict(sorted(counts.items()))}), "
            f"{config.render.resolution[0]}x{config.render.resolution[1]} at "
            f"{config.render.spp} spp, variant {variant}; output {job_dir}"
        )
        return RunSummary(job_dir=job_dir, variant=variant)
    with files.job_lock(job_dir):
        stale = files.remove_stale_temporaries(job_dir)
        if stale:
            log(f"{config.job}: removed {len(stale)} partial file(s) of an interrupted run")
        renderer = SampleRenderer(config, log)
        seconds = {"rig": time.perf_counter() - started}
        todo_count = len(indices)
        tick = progress(todo_count) if progress else None
        rendered, skipped = render_samples(
            config, indices, job_dir, renderer, log, tick, stop_requested
        )
        if skipped:
            log(f"{config.job}: {len(skipped)} sample(s) already done, skipped them")
        seconds["total"] = time.perf_counter() - started
        write_job_files(config, job_dir, renderer.variant, seconds, log)
    return RunSummary(
        job_dir=job_dir,
        variant=renderer.variant,
        rendered=rendered,
        skipped=skipped,
        seconds=seconds,
    )
