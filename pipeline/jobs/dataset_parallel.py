"""Data sets with ``--shard`` or ``--executor ray``: ``dataset.run``'s counterpart.

The same steps as for a clip's frames (``clip.run``): the shard's block of the selected
samples (``pipeline.jobs.shards``) under the shard's lock, rendered here
(``dataset.render_samples``) or on Ray workers (``pipeline.jobs.ray_executor``), a shard
manifest, and the job-wide files (``dataset_files.write_job_files``) once every selected
sample is on disk, by the shard that completes the data set or by ``run-pipeline
finalize``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline import files
from pipeline.errors import BusyError
from pipeline.face import rig
from pipeline.jobs import dataset, dataset_files, frame, sampling, shards
from pipeline.jobs.summary import Log, Progress, RunSummary, package_versions, stderr_log

if TYPE_CHECKING:
    from pipeline.config import JobConfig
    from pipeline.jobs.ray_executor import RayExecutor


def pending(config: JobConfig, job_dir: Path, indices: tuple[int, ...]) -> list[int]:
    """The samples of ``indices`` without files and a state record matching their inputs."""
    asset_hash = rig.build(config).asset_hash
    versions = package_versions()
    return [
        s.index
        for s in sampling.samples_at(config, indices)
        if not frame.is_done(
            config, job_dir, s.index, dataset.input_hash(config, s, asset_hash, versions)
        )
    ]


def run_dataset(
    config: JobConfig,
    dry_run: bool,
    progress: Callable[[int], Progress] | None,
    log: Log,
    stop_requested: Callable[[], bool],
    shard: shards.Shard | None,
    executor: RayExecutor | None,
) -> RunSummary:
    """Render the shard's samples (all selected ones without a shard), here or on Ray."""
    from pipeline.render import render

    started = time.perf_counter()
    job_dir = files.inside(Path(config.output.root), config.job)
    selected = shards.select(config.frame_indices, shard)
    variant = render.select_variant(config.render.variant)
    summary = RunSummary(job_dir=job_dir, variant=variant)
    if dry_run:
        where = "Ray" if executor is not None else "this process"
        log(
            f"{config.job}: data set of {len(config.frame_indices)} selected sample(s), "
            f"{len(selected)} in {f'shard {shard}' if shard else 'this run'}, "
            f"{len(pending(config, job_dir, selected))} to render on {where}; output {job_dir}"
        )
        return summary
    if executor is not None:
        executor.start(config)  # its workers build their scenes while this process checks
    with shards.lock(job_dir, shard) if shard else files.job_lock(job_dir):
        if shard is None:  # no other process writes the job now
            files.remove_stale_temporaries(job_dir)
        if executor is None:
            samples = dataset.SampleRenderer(config, log)
            tick = progress(len(selected)) if progress else None
            summary.rendered, summary.skipped = dataset.render_samples(
                config, selected, job_dir, samples, log, tick, stop_requested
            )
        else:
            todo = pending(config, job_dir, selected)
            summary.skipped = sorted(set(selected) - set(todo))
            tick = progress(len(todo)) if progress else None
            summary.rendered = executor.render_indices(
                config, job_dir, {}, todo, tick, stop_requested, summary.add_seconds
            )
        if summary.skipped:
            log(f"{config.job}: {len(summary.skipped)} sample(s) already done, skipped them")
        summary.seconds["total"] = time.perf_counter() - started
        if shard is None:
            dataset_files.write_job_files(config, job_dir, variant, summary.seconds, log)
            return summary
        where = "local" if executor is None else executor.describe()
        shards.write_manifest(job_dir, shard, config, summary, package_versions(), where)
    if not pending(config, job_dir, config.frame_indices):
        try:  # this shard completed the data set (see clip.run)
            finalize(config, log, check=False)
        except BusyError:  # a full disk is not a busy job
            log(f"{config.job}: all samples done; another shard is still running and finalizes")
    return summary


def finalize(config: JobConfig, log: Log = stderr_log, check: bool = True) -> Path:
    """A data set's job-wide files once every selected sample is on disk
    (``shards.finalize``; ``check`` False: the caller just found that so)."""
    job_dir = files.inside(Path(config.output.root), config.job)

    def write(variant: str, seconds: dict[str, float]) -> None:
        dataset_files.write_job_files(config, job_dir, variant, seconds, log)

    missing = (lambda: pending(config, job_dir, config.frame_indices)) if check else list
    return shards.finalize(config, job_dir, "sample", missing, write, log)
