"""Shards: a deterministic split of a job's selected frames over independent processes.

``--shard i/n`` (1-based) renders the i-th of n contiguous, near-equal blocks of the
selected frames (a data set's samples are its frames). Shards of one job may run at the
same time, on one machine or on several sharing the output folder: each holds the job
folder's lock *shared* and its own shard lock exclusively, so two processes of the same
shard are refused and an unsharded run or ``finalize`` (which hold the job lock
exclusively) waits for none of them but is refused while any runs. Each shard writes its
frames and ``shards/<i>-of-<n>.json``; the job-wide files (manifest, labels, contact
sheet, preview) come from ``finalize``, which the shard that completes the job runs itself.
"""

from __future__ import annotations

import contextlib
import platform
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline import files
from pipeline.errors import OutputError

if TYPE_CHECKING:
    from pipeline.config import JobConfig
    from pipeline.jobs.summary import RunSummary

SHARD_FOLDER = "shards"
"""Shard locks and manifests, under the job folder (no leading dot: a run's clean-up of
temporary files removes dot files)."""


@dataclass(frozen=True)
class Shard:
    """Shard ``index`` of ``count``, both 1-based."""

    index: int
    count: int

    def __post_init__(self) -> None:
        if not 1 <= self.index <= self.count:
            raise ValueError(f"shard {self.index}/{self.count}: expected 1 <= i <= n")

    @property
    def name(self) -> str:
        """``<i>-of-<n>``, the stem of the shard's lock and manifest."""
        return f"{self.index}-of-{self.count}"

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"


def parse(text: str) -> Shard:
    """``"i/n"`` -> ``Shard``; raises ``ValueError`` with a one-line reason."""
    match = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if match is None:
        raise ValueError(f"expected i/n such as 1/4, got {text!r}")
    return Shard(int(match[1]), int(match[2]))


def select(indices: Sequence[int], shard: Shard | None) -> tuple[int, ...]:
    """The shard's block of ``indices``: the i-th of n contiguous blocks whose sizes differ
    by at most one; every index is in exactly one shard, in the original order."""
    if shard is None:
        return tuple(indices)
    n = len(indices)
    start = (shard.index - 1) * n // shard.count
    stop = shard.index * n // shard.count
    return tuple(indices[start:stop])


def manifest_path(job_dir: Path, shard: Shard) -> Path:
    """Where shard ``shard`` of the job in ``job_dir`` writes its manifest."""
    return job_dir / SHARD_FOLDER / f"{shard.name}.json"


@contextlib.contextmanager
def lock(job_dir: Path, shard: Shard) -> Iterator[None]:
    """Hold the job lock shared and the shard's own lock exclusively.

    Raises ``OutputError`` when the same shard is running elsewhere, or when an unsharded
    run or ``finalize`` holds the job (``files.job_lock``).
    """
    busy = f"{job_dir}: an unsharded run or finalize is writing this job"
    with files.locked(job_dir / files.LOCK_NAME, busy, shared=True):
        own = job_dir / SHARD_FOLDER / f"{shard.name}.lock"
        with files.locked(own, f"{job_dir}: shard {shard} is already running"):
            yield


def write_manifest(
    job_dir: Path,
    shard: Shard,
    config: JobConfig,
    summary: RunSummary,
    versions: dict[str, str],
    executor: str,
) -> None:
    """``shards/<i>-of-<n>.json``: what this shard rendered, where, with what, how long."""
    files.write_json(
        manifest_path(job_dir, shard),
        {
            "job": config.job,
            "shard": str(shard),
            "config_hash": config.config_hash,
            "frames": [i + 1 for i in select(config.frame_indices, shard)],
            "rendered": [i + 1 for i in summary.rendered],
            "skipped": [i + 1 for i in summary.skipped],
            "variant": summary.variant,
            "executor": executor,
            "host": platform.node(),
            "versions": versions,
            "seconds": summary.seconds,
        },
    )


def merged_manifests(job_dir: Path, config: JobConfig) -> tuple[str, dict[str, float]]:
    """The variants (joined by ``, ``; empty when none) and summed seconds of the job's
    shard manifests, leaving out those of another version of the config."""
    seconds: dict[str, float] = {}
    variants = set()
    for path in sorted((job_dir / SHARD_FOLDER).glob("*.json")):
        record = files.read_state(path) or {}
        if record.get("config_hash") != config.config_hash:
            continue
        variants.add(record.get("variant", ""))
        for key, value in record.get("seconds", {}).items():
            seconds[key] = seconds.get(key, 0.0) + value
    return ", ".join(sorted(variants)), seconds


def finalize(
    config: JobConfig,
    job_dir: Path,
    unit: str,
    missing: Callable[[], list[int]],
    write: Callable[[str, dict[str, float]], None],
    log: Callable[[str], None],
) -> Path:
    """Under the exclusive job lock, refuse while ``missing()`` names a selected ``unit``
    (``frame`` or ``sample``) not yet on disk, remove dead runs' temporaries, then
    ``write(variant, seconds)`` the job-wide files from the merged shard manifests.

    Raises ``OutputError`` when one is missing or a run still holds the job.
    """
    from pipeline.render import render

    with files.job_lock(job_dir):
        left = missing()
        if left:
            raise OutputError(
                f"{job_dir}: {len(left)} of {len(config.frame_indices)} {unit}(s) not "
                f"rendered yet (first: {unit} {left[0] + 1}); run the missing shards first"
            )
        files.remove_stale_temporaries(job_dir)
        variant, seconds = merged_manifests(job_dir, config)
        write(variant or render.select_variant(config.render.variant), seconds)  # unsharded
    log(f"{config.job}: finalized {len(config.frame_indices)} {unit}(s) in {job_dir}")
    return job_dir
