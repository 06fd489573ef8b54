"""A clip: a job's frames, config -> rig -> timeline -> deform -> render -> outputs.

Frames are independent (posed from rest), so any subset renders in any order; a frame
whose state record matches its input hash and whose files exist is skipped, which makes
a re-run resume.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from pipeline import files, jit
from pipeline.config import CameraConfig, JobConfig
from pipeline.deform import deform
from pipeline.errors import BusyError
from pipeline.face import rig
from pipeline.jobs import frame, shards
from pipeline.jobs.summary import Log, Progress, RunSummary, package_versions, stderr_log
from pipeline.motion import expression
from pipeline.outputs import labels, writers
from pipeline.render import camera

if TYPE_CHECKING:
    from pipeline.render import render


def job_expression(
    config: JobConfig, the_rig: rig.Rig, log: Log = lambda message: None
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

    def split_done(self, indices: tuple[int, ...]) -> tuple[list[int], list[int]]:
        """``indices`` as (to render, already done with matching inputs)."""
        todo, done = [], []
        for i in indices:
            finished = frame.is_done(self.config, self.job_dir, i, self.hashes[i])
            (done if finished else todo).append(i)
        return todo, done

    def missing(self) -> list[int]:
        """Selected frames without a finished state record matching their inputs."""
        return self.split_done(self.config.frame_indices)[0]


def plan(config: JobConfig, log: Log = lambda message: None) -> Plan:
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


def scene(prepared: Plan, variant: str) -> render.Renderer:
    """The clip's renderer: its scene, with channel masks when the job writes EXRs."""
    from pipeline.render import render

    config = prepared.config
    with_masks = "exr" in config.output.kinds
    return render.Renderer(prepared.rig, config.camera, config.render, variant, with_masks)


def frame_record(
    prepared: Plan, index: int, frame_camera: CameraConfig, passes: render.Passes, deform_s: float
) -> frame.FrameRecord:
    """Frame ``index`` rendered into ``passes``, as ``frame.write_frame`` and
    ``frame.clip_label`` take it (a frame the job did not select has no input hash)."""
    return frame.FrameRecord(
        config=prepared.config,
        rig=prepared.rig,
        job_dir=prepared.job_dir,
        index=index,
        camera=frame_camera,
        passes=passes,
        expr=prepared.expr,
        input_hash=prepared.hashes.get(index, ""),
        deform_s=deform_s,
    )


class Executor(Protocol):
    """Renders a plan's frames elsewhere (``pipeline.jobs.ray_executor.RayExecutor``)."""

    def start(self, config: JobConfig) -> None: ...

    def render(
        self,
        prepared: Plan,
        todo: list[int],
        tick: Progress | None,
        stop_requested: Callable[[], bool],
        add_seconds: Callable[[dict[str, float]], None],
    ) -> list[int]: ...

    def describe(self) -> str: ...


def render_here(
    prepared: Plan,
    variant: str,
    todo: list[int],
    summary: RunSummary,
    tick: Progress | None,
    stop_requested: Callable[[], bool],
) -> None:
    """Pose ``todo`` in chunks, render each frame in this process and write it on the
    writer thread; appends each index to ``summary.rendered`` once queued."""
    seconds = summary.seconds
    backend = jit.backend(prefer_cuda=variant.startswith("cuda"))
    renderer = None
    # Files of frame n are written while frame n + 1 renders; the queue holds one
    # frame in flight plus one waiting, so memory stays at two frames' buffers.
    with writers.BackgroundWriter(frame.WRITE_QUEUE, on_done=summary.add_seconds) as writer:
        for start in range(0, len(todo), frame.DEFORM_CHUNK):
            chunk = todo[start : start + frame.DEFORM_CHUNK]
            t0 = time.perf_counter()
            posed = frame.pose_frames(prepared.rig, prepared.expr.factors[chunk], backend)
            deform_each = (time.perf_counter() - t0) / len(chunk)
            if renderer is None:
                t0 = time.perf_counter()
                renderer = scene(prepared, variant)
                seconds["scene"] = time.perf_counter() - t0
            for k, index in enumerate(chunk):
                if stop_requested():
                    raise KeyboardInterrupt
                frame_camera, passes = frame_passes(prepared, renderer, posed, k, index)
                if stop_requested():
                    raise KeyboardInterrupt
                record = frame_record(prepared, index, frame_camera, passes, deform_each)
                writer.submit(functools.partial(frame.write_frame, record))
                summary.rendered.append(index)
                if tick:
                    tick(len(summary.rendered), index)


def describe(
    prepared: Plan,
    variant: str,
    selected: tuple[int, ...],
    shard: shards.Shard | None,
    todo: list[int],
) -> str:
    """The dry run's one line: frames selected and to render, size, variant, rig, output."""
    config, the_rig = prepared.config, prepared.rig
    in_shard = f" (shard {shard}: {len(selected)})" if shard else ""
    return (
        f"{config.job}: {len(config.frame_indices)} frame(s) selected{in_shard}, "
        f"{len(todo)} to render, "
        f"{config.render.resolution[0]}x{config.render.resolution[1]} "
        f"at {config.render.spp} spp, variant {variant}, {the_rig.n_vertices} skin "
        f"vertices, {len(the_rig.channel_names)} channels ({the_rig.n_zones} zones); "
        f"output {prepared.job_dir}"
    )


def run(
    config: JobConfig,
    dry_run: bool = False,
    progress: Callable[[int], Progress] | None = None,
    log: Log = stderr_log,
    stop_requested: Callable[[], bool] = lambda: False,
    shard: shards.Shard | None = None,
    executor: Executor | None = None,
) -> RunSummary:
    """Render the clip's selected frames (the options are ``runner.run``'s)."""
    # Not pipeline.render.render: its scene modules are for rendering (render_here), and
    # a dry run only reports the variant.
    from pipeline.render.variant import select_variant

    started = time.perf_counter()
    variant = select_variant(config.render.variant)
    if executor is not None and not dry_run:
        executor.start(config)  # its workers build rig and scene while this process plans
    prepared = plan(config, log)
    config, job_dir = prepared.config, prepared.job_dir
    summary = RunSummary(job_dir=job_dir, variant=variant, expression=prepared.expr)
    summary.seconds["rig"] = time.perf_counter() - started
    selected = shards.select(config.frame_indices, shard)
    if dry_run:
        todo, summary.skipped = prepared.split_done(selected)
        log(describe(prepared, variant, selected, shard, todo))
        return summary

    with shards.lock(job_dir, shard) if shard else files.job_lock(job_dir):
        # Other shards may be writing temporaries now; finalize removes a dead one's.
        stale = [] if shard else files.remove_stale_temporaries(job_dir)
        if stale:
            log(f"{config.job}: removed {len(stale)} partial file(s) of an interrupted run")
        todo, summary.skipped = prepared.split_done(selected)
        if summary.skipped:
            log(f"{config.job}: {len(summary.skipped)} frame(s) already done, skipping them")
        tick = progress(len(todo)) if progress else None
        if executor is not None:
            summary.rendered = executor.render(
                prepared, todo, tick, stop_requested, summary.add_seconds
            )
        else:
            render_here(prepared, variant, todo, summary, tick, stop_requested)
        summary.seconds["total"] = time.perf_counter() - started
        if shard is None:
            write_job_files(prepared, variant, summary.seconds, log)
        else:
            where = "local" if executor is None else executor.describe()
            shards.write_manifest(job_dir, shard, config, summary, prepared.versions, where)
    if shard is not None and not prepared.missing():
        # This shard completed the job; when another shard still holds the job lock, that
        # one finds the job complete when it ends and finalizes instead.
        try:
            finalize(config, log, prepared)
        except BusyError:  # a full disk is not a busy job
            log(f"{config.job}: all frames done; another shard is still running and finalizes")
    return summary


def finalize(config: JobConfig, log: Log = stderr_log, prepared: Plan | None = None) -> Path:
    """Write the job-wide files of a clip whose frames are all rendered, by shards or
    otherwise (``shards.finalize``); returns the job folder."""
    prepared = prepared or plan(config, log)
    return shards.finalize(
        prepared.config,
        prepared.job_dir,
        "frame",
        prepared.missing,
        lambda variant, seconds: write_job_files(prepared, variant, seconds, log),
        log,
    )


def write_job_files(prepared: Plan, variant: str, seconds: dict[str, float], log: Log) -> None:
    """Manifest, labels.jsonl, contact sheet and preview from every finished frame's state
    on disk (this run's and earlier)."""
    config, job_dir, the_rig = prepared.config, prepared.job_dir, prepared.rig
    states, lines = [], []
    for index in range(config.n_frames):
        state = files.read_state(frame.state_path(config, job_dir, index))
        if state is not None:
            lines.append(json.dumps(state.pop("label"), sort_keys=True))
            states.append(state)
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
            "versions": prepared.versions,
            "variant": variant,
            "resolution": [width, height],
            "spp": config.render.spp,
            "seed": config.render.seed,
            "fps": config.fps,
            "n_frames": config.n_frames,
            "channels": list(the_rig.channel_names),
            "mapping": config.mapping,
            "frames": states,
            "last_run_seconds": seconds,
        },
    )
    write_previews(config, job_dir)


SHEET_MAX_FRAMES = 24
"""The contact sheet shows at most this many frames, evenly spread over the job."""


def write_previews(config: JobConfig, job_dir: Path) -> None:
    """preview.mp4 and contact_sheet.jpg from every JPG frame of the job on disk."""
    wanted = {"mp4", "sheet"} & set(config.output.kinds)
    if not wanted or "jpg" not in config.output.kinds:
        return
    from PIL import Image

    from pipeline.outputs import media

    def jpg(i: int) -> Path:
        return job_dir / frame.output_files(config, i)["jpg"]

    indices = [i for i in range(config.n_frames) if jpg(i).is_file()]
    if not indices:
        return

    def load(i: int) -> np.ndarray:
        with Image.open(jpg(i)) as image:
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
