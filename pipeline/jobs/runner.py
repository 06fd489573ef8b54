"""A job's entry points: ``run`` and ``finalize`` hand it to its mode's module.

A clip's frames go to ``pipeline.jobs.clip``; a data set to ``pipeline.jobs.dataset``, or
with ``--shard`` or ``--executor ray`` to ``pipeline.jobs.dataset_parallel``. Nothing in
``pipeline.jobs`` imports this module; the names below are re-exported for the callers
(``pipeline.app``, tests, benchmarks).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.config import JobConfig
from pipeline.jobs import clip, shards
from pipeline.jobs.clip import Plan, job_expression, plan
from pipeline.jobs.frame import pose_frames
from pipeline.jobs.summary import Log, Progress, RunSummary, package_versions, stderr_log

if TYPE_CHECKING:
    from pipeline.jobs import dataset, ray_executor

__all__ = [
    "Plan",
    "RunSummary",
    "finalize",
    "job_expression",
    "package_versions",
    "plan",
    "pose_frames",
    "run",
]


def run(
    config: JobConfig,
    dry_run: bool = False,
    progress: Callable[[int], Progress] | None = None,
    log: Log = stderr_log,
    stop_requested: Callable[[], bool] = lambda: False,
    shard: shards.Shard | None = None,
    executor: ray_executor.RayExecutor | None = None,
    sample_renderer: dataset.SampleRenderer | None = None,
) -> RunSummary:
    """Render the job's selected frames (a data set's selected samples).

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
    sample_renderer
        A data set's renderer built earlier for this config, reused when the samples
        render in this process (``pipeline.api.Job`` keeps one between renders).
    """
    if config.dataset is None:
        return clip.run(config, dry_run, progress, log, stop_requested, shard, executor)
    # Imported here: a data set's modules pull in the renderer's (segmentation, wrinkle
    # maps), which a clip's dry run never needs.
    from pipeline.jobs import dataset, dataset_parallel

    if shard is not None or executor is not None:
        return dataset_parallel.run_dataset(
            config, dry_run, progress, log, stop_requested, shard, executor
        )
    return dataset.run(config, dry_run, progress, log, stop_requested, sample_renderer)


def finalize(config: JobConfig, log: Log = stderr_log) -> Path:
    """Write the job-wide files (manifest, labels, contact sheet, preview) of a job whose
    frames are all rendered, by shards or otherwise; returns the job folder.

    Raises ``OutputError`` when a frame is missing or a run still holds the job.
    """
    if config.dataset is not None:
        from pipeline.jobs import dataset_parallel

        return dataset_parallel.finalize(config, log)
    return clip.finalize(config, log)
