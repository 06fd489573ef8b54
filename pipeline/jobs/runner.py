"""Wires the stages: config -> rig -> timeline -> deform -> render -> outputs.

The only module that knows the whole chain. Frames are independent (posed from
rest), so any subset renders in any order; a frame whose state record matches
its input hash and whose files exist is skipped, which makes a re-run resume.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pipeline import __version__, files, jit
from pipeline.config import CameraConfig, JobConfig
from pipeline.deform import deform, headpose
from pipeline.errors import OutputError
from pipeline.face import attach, rig
from pipeline.jobs import shards
from pipeline.motion import expression
from pipeline.outputs import labels, writers
from pipeline.render import camera

if TYPE_CHECKING:
    from pipeline.jobs import ray_executor
    from pipeline.render import render

DEFORM_CHUNK = 64
"""Frames posed per Dr.Jit launch: bounds memory at T x V x 3 floats per launch."""
WRITE_QUEUE = 2
"""Rendered frames that may wait for (or be in) the background writer at once."""


@dataclass
class RunSummary:
    """What a run did: frames rendered and skipped, where, and how long each stage took."""

    job_dir: Path
    variant: str
    rendered: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    expression: expression.Expression | None = None
    """The job's per-frame AUs and factors, every frame (not only the selected ones)."""


def package_versions() -> dict[str, str]:
    """Versions of everything that can change a pixel, for the manifest."""
    versions = {"mimika": __version__, "python": platform.python_version()}
    for name in ("mitsuba", "drjit", "numpy", "trimesh", "OpenEXR", "pillow"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "absent"
    return versions


def job_expression(
    config: JobConfig, the_rig: rig.Rig, log: Callable[[str], None] = lambda message: None
) -> expression.Expression:
    """Keyframes (+ envelopes) or an imported track -> per-frame AUs and factors, with
    ``expression.life``'s motion on top (``pipeline.motion.life``)."""
    from pipeline.motion import life

    if config.expression_source is None:
        expr = expression.evaluate(
            config.keyframes, the_rig.channel_names, config.n_frames, config.fps, config.envelopes
        )
        return life.apply(expr, config.life, the_rig.channel_names, config.fps)
    track = config.expression_source.track  # read once, when the config was checked
    assert track is not None, "a validated config holds its source's track"
    for warning in track.warnings:
        log(f"{config.expression_source.where}: {warning}")
    expr = expression.from_track(
        track,
        the_rig.channel_names,
        config.n_frames,
        config.fps,
        emotion=f"imported:{Path(config.expression_source.path).name}",
    )
    return life.apply(expr, config.life, the_rig.channel_names, config.fps)


def pose_frames(the_rig: rig.Rig, factors: np.ndarray, backend=None) -> deform.Poses:
    """Deformation then head pose and gaze: the posed skin and parts of ``(T, K)`` factors."""
    posed = headpose.apply(the_rig, deform.apply(the_rig, factors, backend=backend), factors)
    return attach.apply(the_rig.bindings, posed)  # lashes follow the posed skin


def frame_input_hash(
    config: JobConfig,
    index: int,
    asset_hash: str,
    expr: expression.Expression,
    versions: dict,
) -> str:
    """Hash of everything that decides one frame's files and label."""
    digest = hashlib.sha256()
    for part in (
        asset_hash,
        repr((expr.au_keys, expr.emotions[index], config.mapping, index / config.fps)),
        repr(camera.at_frame(config.camera, index, config.n_frames)),
        repr(config.render),
        repr((config.output.kinds, config.output.jpg_quality, config.output.exr_half)),
        repr(config.output.export_meshes),
        repr(sorted(versions.items())),
    ):
        digest.update(part.encode())
    digest.update(np.ascontiguousarray(expr.factors[index], np.float32).tobytes())
    digest.update(np.ascontiguousarray(expr.au_values[index], np.float32).tobytes())
    return digest.hexdigest()[:20]


def frame_files(config: JobConfig, index: int) -> dict[str, str]:
    """Files (relative to the job folder) that frame ``index`` produces."""
    names = {}
    if "jpg" in config.output.kinds:
        names["jpg"] = f"frames/{writers.frame_name(config.job, index, 'jpg')}"
    if "exr" in config.output.kinds:
        names["exr"] = f"exr/{writers.frame_name(config.job, index, 'exr')}"
    if config.output.export_meshes:
        names["ply"] = f"meshes/{writers.frame_name(config.job, index, 'ply')}"
    return names


def _is_done(job_dir: Path, index: int, input_hash: str, names: dict[str, str]) -> bool:
    state = files.read_state(job_dir / "state" / f"{index + 1:04d}.json")
    if state is None or state.get("input_hash") != input_hash:
        return False
    return all((job_dir / rel).is_file() for rel in names.values())


def _split_done(
    config: JobConfig, job_dir: Path, hashes: dict[int, str], indices: tuple[int, ...]
) -> tuple[list[int], list[int]]:
    """``indices`` as (to render, already done with matching inputs)."""
    todo, done = [], []
    for i in indices:
        (done if _is_done(job_dir, i, hashes[i], frame_files(config, i)) else todo).append(i)
    return todo, done


Progress = Callable[[int, int], None]


@dataclass
class Plan:
    """A job made ready to render: the config (camera fitted), rig, per-frame expression,
    output folder and each selected frame's input hash."""

    config: JobConfig
    rig: rig.Rig
    expr: expression.Expression
    job_dir: Path
    versions: dict[str, str]
    hashes: dict[int, str]


def plan(config: JobConfig, log: Callable[[str], None] = lambda message: None) -> Plan:
    """Build the rig, fit the camera, evaluate the expression and hash every selected frame."""
    the_rig = rig.build(config)
    if config.camera.fit_face is not None:
        face = the_rig.skin.positions[labels.landmark_sets(the_rig.landmarks).get("ibug68", [])]
        fitted = camera.fit_face(config.camera, face, config.render.resolution)
        config = dataclasses.replace(config, camera=fitted)
    expr = job_expression(config, the_rig, log)
    versions = package_versions()
    hashes = {
        i: frame_input_hash(config, i, the_rig.asset_hash, expr, versions)
        for i in config.frame_indices
    }
    job_dir = files.inside(Path(config.output.root), config.job)
    return Plan(config, the_rig, expr, job_dir, versions, hashes)


def frame_passes(
    prepared: Plan,
    renderer: render.Renderer,
    posed: deform.Poses,
    k: int,
    index: int,
) -> tuple[CameraConfig, render.Passes]:
    """Render frame ``index``, the ``k``-th of the chunk ``posed``: its camera and passes."""
    config, expr = prepared.config, prepared.expr
    parts = {name: part[k] for name, part in posed.parts.items()}
    frame_camera = camera.at_frame(config.camera, index, config.n_frames)
    aus = dict(zip(expr.au_keys, map(float, expr.au_values[index]), strict=True))
    return frame_camera, renderer.render_passes(posed.skin[k], frame_camera, parts, aus=aus)


def run(
    config: JobConfig,
    dry_run: bool = False,
    progress: Callable[[int], Progress] | None = None,
    log: Callable[[str], None] = lambda message: print(message, file=sys.stderr),
    stop_requested: Callable[[], bool] = lambda: False,
    shard: shards.Shard | None = None,
    executor: ray_executor.RayExecutor | None = None,
) -> RunSummary:
    """Render the job's selected frames.

    Parameters
    ----------
    config
        A validated job.
    dry_run
        Build the rig and plan the frames, render nothing, write nothing.
    progress
        Called with the number of frames to render; returns a callback that is
        called after each frame with (frames done, frame index).
    log
        Where one-line status messages go.
    stop_requested
        Polled before and after every frame's render; when it turns true the run
        raises ``KeyboardInterrupt`` without writing that frame. Mitsuba's own Ctrl-C
        handler may cut a render short, so a frame rendered while a stop was asked
        for is never trusted.
    shard
        Render only this shard's block of the selected frames (``pipeline.jobs.shards``),
        write its shard manifest, and finalize the job when it completes it.
    executor
        Render on Ray workers (``pipeline.jobs.ray_executor``) instead of in this process.
    """
    if config.dataset is not None:  # a data set samples its own faces (pipeline.jobs.dataset)
        from pipeline.jobs import dataset

        if shard is not None or executor is not None:
            from pipeline.jobs import dataset_parallel

            return dataset_parallel.run_dataset(
                config, dry_run, progress, log, stop_requested, shard, executor
            )
        return dataset.run(config, dry_run, progress, log, stop_requested)
    from pipeline.render import render

    seconds: dict[str, float] = {}
    started = time.perf_counter()
    variant = render.select_variant(config.render.variant)
    if executor is not None and not dry_run:
        executor.start(config)  # its workers build rig and scene while this process plans
    prepared = plan(config, log)
    config, the_rig, expr = prepared.config, prepared.rig, prepared.expr
    job_dir, versions, hashes = prepared.job_dir, prepared.versions, prepared.hashes
    seconds["rig"] = time.perf_counter() - started
    all_factors = expr.factors
    selected = shards.select(config.frame_indices, shard)
    summary = RunSummary(job_dir=job_dir, variant=variant, seconds=seconds, expression=expr)

    if dry_run:
        todo, summary.skipped = _split_done(config, job_dir, hashes, selected)
        in_shard = f" (shard {shard}: {len(selected)})" if shard else ""
        log(
            f"{config.job}: {len(config.frame_indices)} frame(s) selected{in_shard}, "
            f"{len(todo)} to render, "
            f"{config.render.resolution[0]}x{config.render.resolution[1]} "
            f"at {config.render.spp} spp, variant {variant}, {the_rig.n_vertices} skin "
            f"vertices, {len(the_rig.channel_names)} channels ({the_rig.n_zones} zones); "
            f"output {job_dir}"
        )
        return summary

    with shards.lock(job_dir, shard) if shard else files.job_lock(job_dir):
        # Other shards may be writing temporaries now; finalize removes a dead one's.
        stale = [] if shard else files.remove_stale_temporaries(job_dir)
        if stale:
            log(f"{config.job}: removed {len(stale)} partial file(s) of an interrupted run")
        todo, summary.skipped = _split_done(config, job_dir, hashes, selected)
        if summary.skipped:
            log(f"{config.job}: {len(summary.skipped)} frame(s) already done, skipping them")
        tick = progress(len(todo)) if progress else None
        renderer = None
        backend = jit.backend(prefer_cuda=variant.startswith("cuda"))

        def add_seconds(timings: dict[str, float]) -> None:
            for key, value in timings.items():
                seconds[key] = seconds.get(key, 0.0) + value

        if executor is not None:
            summary.rendered = executor.render(prepared, todo, tick, stop_requested, add_seconds)
            todo = []  # the loop below renders in this process; the executor did it all

        # Files of frame n are written while frame n + 1 renders; the queue holds one
        # frame in flight plus one waiting, so memory stays at two frames' buffers.
        with writers.BackgroundWriter(WRITE_QUEUE, on_done=add_seconds) as writer:
            for start in range(0, len(todo), DEFORM_CHUNK):
                chunk = todo[start : start + DEFORM_CHUNK]
                t0 = time.perf_counter()
                posed = pose_frames(the_rig, all_factors[chunk], backend)
                deform_each = (time.perf_counter() - t0) / len(chunk)
                if renderer is None:
                    t0 = time.perf_counter()
                    renderer = render.Renderer(
                        the_rig,
                        config.camera,
                        config.render,
                        variant,
                        with_masks="exr" in config.output.kinds,
                    )
                    seconds["scene"] = time.perf_counter() - t0
                for k, index in enumerate(chunk):
                    if stop_requested():
                        raise KeyboardInterrupt
                    frame_camera, passes = frame_passes(prepared, renderer, posed, k, index)
                    if stop_requested():
                        raise KeyboardInterrupt
                    writer.submit(
                        functools.partial(
                            _write_frame,
                            config,
                            the_rig,
                            job_dir,
                            index,
                            frame_camera,
                            passes,
                            expr,
                            hashes[index],
                            deform_each,
                        )
                    )
                    summary.rendered.append(index)
                    if tick:
                        tick(len(summary.rendered), index)
        seconds["total"] = time.perf_counter() - started
        if shard is None:
            _write_manifest(config, job_dir, the_rig, variant, versions, seconds)
            _write_previews(config, job_dir, log)
        else:
            where = "local" if executor is None else executor.describe()
            shards.write_manifest(job_dir, shard, config, summary, versions, where)
    if shard is not None and not _missing(prepared):
        # This shard completed the job; when another shard still holds the job lock, that
        # one finds the job complete when it ends and finalizes instead.
        try:
            finalize(config, log, prepared)
        except OutputError:
            log(f"{config.job}: all frames done; another shard is still running and finalizes")
    return summary


def _missing(prepared: Plan) -> list[int]:
    """Selected frames without a finished state record matching their inputs."""
    config = prepared.config
    return [
        i
        for i in config.frame_indices
        if not _is_done(prepared.job_dir, i, prepared.hashes[i], frame_files(config, i))
    ]


def finalize(
    config: JobConfig,
    log: Callable[[str], None] = lambda message: print(message, file=sys.stderr),
    prepared: Plan | None = None,
) -> Path:
    """Write the job-wide files (manifest, labels, contact sheet, preview) of a job whose
    frames are all rendered, by shards or otherwise; returns the job folder.

    Raises ``OutputError`` when a frame is missing or a run still holds the job.
    """
    if config.dataset is not None:
        from pipeline.jobs import dataset_parallel

        return dataset_parallel.finalize_dataset(config, log)
    prepared = prepared or plan(config, log)
    config, job_dir = prepared.config, prepared.job_dir
    with files.job_lock(job_dir):
        missing = _missing(prepared)
        if missing:
            raise OutputError(
                f"{job_dir}: {len(missing)} of {len(config.frame_indices)} frame(s) not "
                f"rendered yet (first: frame {missing[0] + 1}); run the missing shards first"
            )
        files.remove_stale_temporaries(job_dir)
        variant, seconds = shards.merged_manifests(job_dir, config)
        if not variant:  # frames rendered without --shard
            from pipeline.render import render

            variant = render.select_variant(config.render.variant)
        _write_manifest(config, job_dir, prepared.rig, variant, prepared.versions, seconds)
        _write_previews(config, job_dir, log)
    log(f"{config.job}: finalized {len(config.frame_indices)} frame(s) in {job_dir}")
    return job_dir


SHEET_MAX_FRAMES = 24
"""The contact sheet shows at most this many frames, evenly spread over the job."""


def _write_previews(config: JobConfig, job_dir: Path, log: Callable[[str], None]) -> None:
    """preview.mp4 and contact_sheet.jpg from every JPG frame of the job on disk."""
    wanted = {"mp4", "sheet"} & set(config.output.kinds)
    if not wanted or "jpg" not in config.output.kinds:
        return
    from PIL import Image

    from pipeline.outputs import media

    indices = [
        i
        for i in range(config.n_frames)
        if (job_dir / "frames" / writers.frame_name(config.job, i, "jpg")).is_file()
    ]
    if not indices:
        return

    def load(i: int) -> np.ndarray:
        with Image.open(job_dir / "frames" / writers.frame_name(config.job, i, "jpg")) as image:
            return np.asarray(image.convert("RGB"))

    if "mp4" in wanted:
        media.write_preview_mp4(job_dir / "preview.mp4", (load(i) for i in indices), config.fps)
    if "sheet" in wanted:
        # An atlas shows every frame, captioned by its AU; a sequence a spread of frames.
        step = 1 if config.is_atlas else max(1, -(-len(indices) // SHEET_MAX_FRAMES))
        picked = indices[::step]
        emotions = {}
        for line in (job_dir / "labels.jsonl").read_text().splitlines():
            record = json.loads(line)
            emotions[record["frame"] - 1] = record["emotion"]
        if config.is_atlas:
            captions = [f"{i + 1:02d} {emotions.get(i, '')}" for i in picked]
        else:
            captions = [
                f"{media.frame_caption(i, config.fps)} {emotions.get(i, '')}" for i in picked
            ]
        media.write_contact_sheet(
            job_dir / "contact_sheet.jpg",
            [load(i) for i in picked],
            captions,
            columns=8 if config.is_atlas else None,
            title=f"{config.job}  ({len(indices)} frames, {config.fps:g} fps, {config.mapping})",
        )


def write_images(
    config: JobConfig,
    job_dir: Path,
    names: dict[str, str],
    frame: render.Frame,
    extra_channels: dict[str, np.ndarray] | None = None,
) -> None:
    """Write the JPG and the EXR (with ``extra_channels`` beside the standard layers) that
    ``names`` lists."""
    if "jpg" in names:
        writers.write_jpg(
            files.inside(job_dir, names["jpg"]),
            frame.composited(config.render.background),
            config.output.jpg_quality,
        )
    if "exr" in names:
        channels = writers.exr_channels(
            frame.rgba, frame.albedo, frame.normal, frame.depth, config.output.exr_half, frame.masks
        )
        channels.update(extra_channels or {})
        writers.write_exr(files.inside(job_dir, names["exr"]), channels)


def _write_frame(
    config: JobConfig,
    the_rig: rig.Rig,
    job_dir: Path,
    index: int,
    frame_camera: CameraConfig,
    passes: render.Passes,
    expr: expression.Expression,
    input_hash: str,
    deform_s: float,
) -> dict[str, float]:
    """Finish one rendered frame and write its files, the state record last; returns the
    frame's timings. Runs on the writer thread and touches no Mitsuba state."""
    frame = passes.finish()
    pose = passes.pose
    label = labels.frame_label(
        index,
        index / config.fps,
        expr.au_keys,
        expr.au_values[index],
        expr.emotions[index],
        config.mapping,
        camera.build(frame_camera, config.render.resolution),
        pose,
        the_rig.landmarks,
        frame.depth,
    )
    t0 = time.perf_counter()
    names = frame_files(config, index)
    write_images(config, job_dir, names, frame)
    if "ply" in names:
        writers.write_ply(files.inside(job_dir, names["ply"]), pose, the_rig.skin.faces)
    write_s = time.perf_counter() - t0
    timings = dict(frame.timings, deform=deform_s, write=write_s)
    files.write_json(
        job_dir / "state" / f"{index + 1:04d}.json",
        {
            "frame": index + 1,
            "time": index / config.fps,
            "input_hash": input_hash,
            "files": names,
            "factors": dict(
                zip(the_rig.channel_names, map(float, expr.factors[index]), strict=True)
            ),
            "seconds": timings,
            "label": label,
        },
    )
    return timings


def _write_manifest(config, job_dir, the_rig, variant, versions, seconds) -> None:
    """Manifest and labels.jsonl from every finished frame's state (this run's and earlier)."""
    frames, lines = [], []
    for index in range(config.n_frames):
        state = files.read_state(job_dir / "state" / f"{index + 1:04d}.json")
        if state is not None:
            lines.append(json.dumps(state.pop("label"), sort_keys=True))
            frames.append(state)
    files.write_bytes(job_dir / "labels.jsonl", ("\n".join(lines) + "\n").encode())
    width, height = config.render.resolution
    files.write_json(
        job_dir / "manifest.json",
        {
            "job": config.job,
            "config": str(Path(config.source).resolve()),
            "config_hash": config.config_hash,
            "asset": config.asset,
            "asset_hash": the_rig.asset_hash,
            "versions": versions,
            "variant": variant,
            "resolution": [width, height],
            "spp": config.render.spp,
            "seed": config.render.seed,
            "fps": config.fps,
            "n_frames": config.n_frames,
            "channels": list(the_rig.channel_names),
            "mapping": config.mapping,
            "frames": frames,
            "last_run_seconds": seconds,
        },
    )
