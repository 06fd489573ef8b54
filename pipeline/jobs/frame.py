"""One frame (or data-set sample) on disk: its files, its pose, and ``write_frame``.

A frame is done when its state record, written last, matches its input hash and its
files exist; a re-run skips it (``is_done``). Clips number files ``0001``, data sets
``000001``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pipeline import files
from pipeline.config import CameraConfig, JobConfig
from pipeline.deform import deform, headpose
from pipeline.face import attach, hair, rig
from pipeline.motion import expression
from pipeline.outputs import labels, writers
from pipeline.render import camera

if TYPE_CHECKING:
    from pipeline.render import render

DEFORM_CHUNK = 64
"""Frames posed per Dr.Jit launch: bounds memory at T x V x 3 floats per launch."""
WRITE_QUEUE = 2
"""Rendered frames that may wait for (or be in) the background writer at once."""


def pose_frames(the_rig: rig.Rig, factors: np.ndarray, backend=None) -> deform.Poses:
    """Deformation then head pose and gaze: the posed skin and parts of ``(T, K)`` factors."""
    posed = headpose.apply(the_rig, deform.apply(the_rig, factors, backend=backend), factors)
    posed = attach.apply(the_rig.bindings, posed)  # lashes follow the posed skin
    return hair.apply(the_rig, posed)


def digits(config: JobConfig) -> int:
    """Width of the file numbers: 6 for a data set's samples, 4 for a clip's frames."""
    return 4 if config.dataset is None else 6


def state_path(config: JobConfig, job_dir: Path, index: int) -> Path:
    """The state record of frame or sample ``index`` (written last: it is done)."""
    return job_dir / "state" / f"{index + 1:0{digits(config)}d}.json"


def output_files(config: JobConfig, index: int) -> dict[str, str]:
    """Files (relative to the job folder) that frame or sample ``index`` produces."""
    width = digits(config)
    wanted = [("jpg", "frames", "jpg"), ("exr", "exr", "exr")]
    wanted = [entry for entry in wanted if entry[0] in config.output.kinds]
    if config.dataset is None and config.output.export_meshes:
        wanted.append(("ply", "meshes", "ply"))
    if config.dataset is not None and config.dataset.segmentation:
        wanted.append(("segmentation", "segmentation", "png"))
    return {
        key: f"{folder}/{writers.frame_name(config.job, index, ext, width)}"
        for key, folder, ext in wanted
    }


def is_done(config: JobConfig, job_dir: Path, index: int, input_hash: str) -> bool:
    """Whether ``index``'s state record matches ``input_hash`` and its files exist."""
    state = files.read_state(state_path(config, job_dir, index))
    if state is None or state.get("input_hash") != input_hash:
        return False
    return all((job_dir / rel).is_file() for rel in output_files(config, index).values())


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


@dataclass(frozen=True)
class FrameRecord:
    """A clip's frame rendered but not yet finished: everything ``write_frame`` needs."""

    config: JobConfig
    rig: rig.Rig
    job_dir: Path
    index: int
    camera: CameraConfig
    passes: render.Passes
    expr: expression.Expression
    input_hash: str
    deform_s: float
    """Seconds of the frame's share of its chunk's deformation."""


def clip_label(record: FrameRecord, frame: render.Frame) -> dict[str, Any]:
    """A clip frame's line of ``labels.jsonl``, from its record and finished ``frame``."""
    config, index, expr = record.config, record.index, record.expr
    return labels.frame_label(
        labels.LabelInput(
            index=index,
            time=index / config.fps,
            au_keys=expr.au_keys,
            au_values=expr.au_values[index],
            emotion=expr.emotions[index],
            mapping=config.mapping,
            camera=camera.build(record.camera, config.render.resolution),
            pose=record.passes.pose,
            landmarks=record.rig.landmarks,
            depth=frame.depth,
        )
    )


def write_frame(record: FrameRecord) -> dict[str, float]:
    """Finish one rendered frame and write its files, the state record last; returns the
    frame's timings. Runs on the writer thread and touches no Mitsuba state."""
    config, index, expr, job_dir = record.config, record.index, record.expr, record.job_dir
    frame = record.passes.finish()
    pose = record.passes.pose
    label = clip_label(record, frame)
    t0 = time.perf_counter()
    names = output_files(config, index)
    write_images(config, job_dir, names, frame)
    if "ply" in names:
        writers.write_ply(files.inside(job_dir, names["ply"]), pose, record.rig.skin.faces)
    timings = dict(frame.timings, deform=record.deform_s, write=time.perf_counter() - t0)
    factors = map(float, expr.factors[index])
    files.write_json(
        state_path(config, job_dir, index),
        {
            "frame": index + 1,
            "time": index / config.fps,
            "input_hash": record.input_hash,
            "files": names,
            "factors": dict(zip(record.rig.channel_names, factors, strict=True)),
            "seconds": timings,
            "label": label,
        },
    )
    return timings
