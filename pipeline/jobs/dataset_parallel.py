"""Data sets with ``--shard`` or ``--executor ray``: ``dataset.run``'s counterpart.

The same steps as for a job's frames (``runner.run``): the shard's block of the selected
samples (``pipeline.jobs.shards``) under the shard's lock, rendered here
(``dataset.render_samples``) or on Ray workers (``pipeline.jobs.ray_executor``), a shard manifest,
and ``dataset.finalize`` (labels, split, datasheet, manifest, sheet) once every selected
sample is on disk, by the shard that completes the data set or by ``run-pipeline finalize``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline import files
from pipeline.errors import OutputError
from pipeline.face import rig
from pipeline.jobs import runner, shards

if TYPE_CHECKING:
    from pipeline.config import JobConfig
    from pipeline.jobs.ray_executor import RayExecutor


def pending(config: JobConfig, job_dir: Path, indices: tuple[int, ...]) -> list[int]:
    """The samples of ``indices`` without files and a state record matching their inputs."""
    from pipeline.jobs import dataset

    asset_hash = rig.build(config).asset_hash
    versions = runner.package_versions()
    return [
        s.index
        for s in dataset.samples_at(config, indices)
        if not dataset._is_done(
            config, job_dir, s.index, dataset.input_hash(config, s, asset_hash, versions)
        )
    ]


def run_dataset(
    config: JobConfig,
    dry_run: bool,
    progress: Callable[[int], runner.Progress] | None,
    log: Callable[[str], None],
    stop_requested: Callable[[], bool],
    shard: shards.Shard | None,
    executor: RayExecutor | None,
) -> runner.RunSummary:
    """Render the shard's samples (all selected ones without a shard), here or on Ray."""
    from pipeline.jobs import dataset
    from pipeline.render import render

    started = time.perf_counter()
    job_dir = files.inside(Path(config.output.root), config.job)
    selected = shards.select(config.frame_indices, shard)
    variant = render.select_variant(config.render.variant)
    summary = runner.RunSummary(job_dir=job_dir, variant=variant)
    if dry_run:
        where = "Ray" if executor is not None else "this process"
        log(
            f"{config.job}: data set of {len(config.frame_indices)} selected sample(s), "
            f"{len(selected)} in {f'shard {shard}' if shard else 'this run'}, "
            f"{len(pending(config, job_dir, selected))} to render on {where}; output {job_dir}"
        )
        return summary
    seconds = summary.seconds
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

            def add_seconds(timings: dict[str, float]) -> None:
                for key, value in timings.items():
                    seconds[key] = seconds.get(key, 0.0) + value

            summary.rendered = executor.render_indices(
                config, job_dir, {}, todo, tick, stop_requested, add_seconds
            )
        if summary.skipped:
            log(f"{config.job}: {len(summary.skipped)} sample(s) already done, skipped them")
        seconds["total"] = time.perf_counter() - started
        versions = runner.package_versions()
        if shard is None:
            dataset.finalize(config, job_dir, variant, seconds, log)
            return summary
        where = "local" if executor is None else executor.describe()
        shards.write_manifest(job_dir, shard, config, summary, versions, where)
    if not pending(config, job_dir, config.frame_indices):
        try:  # this shard completed the data set (see runner.run)
            finalize_dataset(config, log, check=False)
        except OutputError:
            log(f"{config.job}: all samples done; another shard is still running and finalizes")
    return summary


def finalize_dataset(
    config: JobConfig,
    log: Callable[[str], None] = lambda message: print(message, file=sys.stderr),
    check: bool = True,
) -> Path:
    """``runner.finalize`` for a data set: its job-wide files once every selected sample
    is on disk (``check`` False: the caller just found that so)."""
    from pipeline.jobs import dataset
    from pipeline.render import render

    job_dir = files.inside(Path(config.output.root), config.job)
    with files.job_lock(job_dir):
        missing = pending(config, job_dir, config.frame_indices) if check else []
        if missing:
            raise OutputError(
                f"{job_dir}: {len(missing)} of {len(config.frame_indices)} sample(s) not "
                f"rendered yet (first: sample {missing[0] + 1}); run the missing shards first"
            )
        files.remove_stale_temporaries(job_dir)
        variant, seconds = shards.merged_manifests(job_dir, config)
        dataset.finalize(
            config, job_dir, variant or render.select_variant(config.render.variant), seconds, log
        )
    log(f"{config.job}: finalized {len(config.frame_indices)} sample(s) in {job_dir}")
    return job_dir
