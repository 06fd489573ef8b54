"""Dataset mode: N labelled faces sampled from a seed, one image each.

Takes a job whose config has a ``dataset:`` section (``config.DatasetConfig``); gives,
under ``<root>/<job>/``::

    frames/<job>.000001.jpg         the image (sRGB, background composited)
    exr/<job>.000001.exr            linear RGBA + albedo/normal/depth/masks as for frames,
                                    plus seg.id and seg.<class> coverage layers
    segmentation/<job>.000001.png   8-bit palette PNG, pixel value = class id
                                    (``pipeline.render.segmentation.CLASSES``)
    state/000001.json               the sample's input hash, files, timings and label
    labels.jsonl                    one line per sample: sampled parameters, the identity
                                    seed and every parameter of its person, AUs, emotion,
                                    head pose, gaze, camera, lighting, 2D/3D landmarks
    train.txt, val.txt              the split: one image path per line
    dataset.json                    datasheet: counts and histograms of every sampled quantity,
                                    the identities' sex, age and ancestry among them
    manifest.json, contact_sheet.jpg, segmentation_sheet.jpg (the same samples' classes)

The samples come from ``pipeline.jobs.sampling``; the job-wide files from
``pipeline.jobs.dataset_files``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline import files
from pipeline.config import JobConfig
from pipeline.config.person import IdentityParams
from pipeline.face import hair, identity, rig
from pipeline.jobs import frame, sampling
from pipeline.jobs.dataset_files import write_job_files
from pipeline.jobs.sampling import Sample, au_order, dataset_config, person, samples_at
from pipeline.jobs.summary import RunSummary, package_versions
from pipeline.motion import facs
from pipeline.outputs import labels, writers
from pipeline.render import camera, segmentation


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
    identity_params: IdentityParams | None = None
    """The sample's person (``sampling.person``); None for the base head."""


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
        self._renderers: dict[tuple, Any] = {}
        self._holds: dict[tuple, int | None] = {}
        """Identity whose textures each renderer's scene holds."""
        self._rigs: dict[int, Any] = {}
        self.log = log

    def rig_for(self, sample: Sample) -> tuple[rig.Rig, Any]:
        """The identity's rig and its person (None: the base head), drawn from
        ``dataset.people`` with the asset's targets (``sampling.person``)."""
        if sample.identity is None:
            return self.base, None
        if sample.identity not in self._rigs:
            if len(self._rigs) >= self.IDENTITY_CACHE:
                self._rigs.pop(next(iter(self._rigs)))
            params = person(self.config, sample.identity)
            groom = sampling.grooming(self.config, sample.identity, params)
            self._rigs[sample.identity] = (
                hair.groomed(identity.apply(self.base, params), groom, params),
                params,
            )
        return self._rigs[sample.identity]

    def renderer_for(self, sample: Sample) -> Any:
        """The scene for the sample's lighting preset and render mode (built once, from
        the sample's identity so that its textures are in-memory and replaceable), with
        the sample's identity textures in it."""
        from pipeline.render import render

        the_rig, params = self.rig_for(sample)
        # A curve shape's size is fixed once loaded: a scene per set of groom sizes.
        key = (sample.lighting, sample.mode, tuple((g.name, g.shape) for g in the_rig.grooms))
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
            keys = tuple(sorted({k for s in group for k in s.all_aus()}, key=au_order))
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
        if dataset_config(self.config).segmentation:
            t0 = time.perf_counter()
            hits = renderer.hit_samples(segmentation.HIT_SAMPLES)
            shapes = segmentation.shapes(
                the_rig, posed.skin[k], parts, self.classes, renderer.part_names
            )
            strands = segmentation.strand_shapes(the_rig, parts)
            cover = segmentation.coverage(segmentation.classify(hits, shapes, eyes, strands))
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
            identity_params=params,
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
        repr(dataset_config(config).emotion_preset(sample.emotion)[0]),
        repr((config.camera.fov, config.camera.target)),
        repr(config.render),
        repr((config.output.kinds, config.output.jpg_quality, config.output.exr_half)),
        repr(dataset_config(config).segmentation),
        repr(dataset_config(config).people),
        repr(sorted(versions.items())),
    ):
        digest.update(part.encode())
    return digest.hexdigest()[:20]


def sample_label(config: JobConfig, done: RenderedSample) -> dict[str, Any]:
    """A rendered sample's line of ``labels.jsonl``, less ``files`` (which ``_write_sample``
    adds): what it drew, its person, landmarks and class pixel counts."""
    sample, finished = done.sample, done.frame
    label = labels.frame_label(
        labels.LabelInput(
            index=sample.index,
            time=0.0,
            au_keys=done.au_keys,
            au_values=done.au_values,
            emotion=sample.emotion,
            mapping=dataset_config(config).emotion_preset(sample.emotion)[0],
            camera=done.camera,
            pose=done.pose,
            landmarks=done.rig.landmarks,
            depth=finished.depth,
        )
    )
    label.pop("time")
    label.update(sample.to_json())
    label["identity_params"] = labels.identity_label(done.identity_params)
    groom = sampling.grooming(config, sample.identity, done.identity_params)
    label["groom"] = groom.label()
    if done.class_ids is not None:
        label["segmentation"] = segmentation.counts(done.class_ids)
    return label


def _write_sample(
    config: JobConfig, job_dir: Path, done: RenderedSample, hash_: str
) -> dict[str, float]:
    """Write one sample's files, its state record last; returns its timings."""
    sample, finished = done.sample, done.frame
    label = sample_label(config, done)
    t0 = time.perf_counter()
    names = frame.output_files(config, sample.index)
    label["files"] = names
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


def run(
    config: JobConfig,
    dry_run: bool = False,
    progress: Callable[[int], Callable[[int, int], None]] | None = None,
    log: Callable[[str], None] = lambda message: print(message, file=sys.stderr),
    stop_requested: Callable[[], bool] = lambda: False,
    renderer: SampleRenderer | None = None,
) -> RunSummary:
    """Render the selected samples (``config.frame_indices``) under the job lock, then
    ``write_job_files``; the data-set counterpart of ``clip.run``. ``renderer``: one
    built earlier for this config, reused (``pipeline.api.Job`` keeps one)."""
    started = time.perf_counter()
    job_dir = files.inside(Path(config.output.root), config.job)
    indices = list(config.frame_indices)
    if dry_run:
        from pipeline.render import render

        variant = render.select_variant(config.render.variant)
        counts = Counter(s.emotion for s in samples_at(config, indices))
        log(
            f"{config.job}: data set of {dataset_config(config).samples} sample(s), {len(indices)} "
            f"selected ({dict(sorted(counts.items()))}), "
            f"{config.render.resolution[0]}x{config.render.resolution[1]} at "
            f"{config.render.spp} spp, variant {variant}; output {job_dir}"
        )
        return RunSummary(job_dir=job_dir, variant=variant)
    with files.job_lock(job_dir):
        stale = files.remove_stale_temporaries(job_dir)
        if stale:
            log(f"{config.job}: removed {len(stale)} partial file(s) of an interrupted run")
        renderer = renderer or SampleRenderer(config, log)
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
