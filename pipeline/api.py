"""The Python API for scripts and notebooks: a config from a file or a dict, frames and
samples rendered into arrays, a job's files written only when asked, a data set on disk
read lazily. ``run-pipeline`` is a thin layer over ``load_config`` and ``Job.run``.

In a notebook (``docs/python.md``)::

    from pipeline import api

    job = api.load("configs/happiness.yaml", resolution=(128, 128), spp=4)
    face = job.render(12)  # frame 13 (indices are 0-based); nothing is written
    face  # Jupyter shows the image (``Rendered._repr_png_``)

A config validates exactly as on the command line (``pipeline.config``: the same checks
and one-line messages, ``ConfigError``), and the keyword overrides are the command
line's options (``OVERRIDES``). Importing this module loads neither Dr.Jit nor Mitsuba;
the first render does.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pipeline import config as config_module
from pipeline.config import JobConfig
from pipeline.outputs.dataset_reader import DatasetReader

if TYPE_CHECKING:
    from pipeline.jobs import ray_executor, shards
    from pipeline.jobs.summary import Progress, RunSummary

OVERRIDES = (
    "output",
    "frames",
    "resolution",
    "spp",
    "variant",
    "mode",
    "quality",
    "denoise",
    "export_meshes",
)
"""Keyword overrides ``load`` takes: ``run-pipeline``'s options of the same names
(``frames`` a 1-based spec such as ``"1-4"``, ``resolution`` ``(W, H)``)."""

ConfigSource = str | os.PathLike[str] | Mapping[str, Any]
"""A YAML file, or a mapping with the file's keys (``extends`` included)."""


def load_config(
    source: ConfigSource,
    overrides: Mapping[str, Any] | None = None,
    base_dir: str | os.PathLike[str] = ".",
) -> JobConfig:
    """A validated ``JobConfig`` from a YAML file or a mapping.

    Parameters
    ----------
    source
        A config file, or a mapping of the same keys; a mapping's relative paths
        (``extends``, ``head.asset``, ``outputs.root``) start from ``base_dir``.
    overrides
        Values of ``OVERRIDES`` that replace the config's, as the command line's do.

    Raises ``ConfigError`` (``file:line:col: key.path: message``; ``<dict>:1:1: ...``
    for a mapping) listing every problem, and ``TypeError`` for an unknown override.
    """
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    unknown = sorted(set(given) - set(OVERRIDES))
    if unknown:
        raise TypeError(f"unknown override(s) {unknown}: expected some of {', '.join(OVERRIDES)}")
    if "resolution" in given:
        given["resolution"] = tuple(given["resolution"])
    if isinstance(source, Mapping):
        return config_module.load_mapping(_plain(source), base_dir, given)
    return config_module.load(source, given)


def _plain(value: Any) -> Any:
    """A mapping built in Python as YAML would give it: tuples become lists, so that
    ``resolution: (64, 64)`` checks as ``[64, 64]`` does."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def load(source: ConfigSource, base_dir: str | os.PathLike[str] = ".", **overrides: Any) -> Job:
    """A ``Job`` of the config ``source`` (see ``load_config``), e.g.
    ``load("configs/happiness.yaml", resolution=(128, 128), spp=4)``."""
    return Job(load_config(source, overrides, base_dir))


def open_dataset(job_dir: str | os.PathLike[str], split: str | None = None) -> DatasetReader:
    """A rendered data set on disk, its samples read lazily (``DatasetReader``); ``split``
    is ``train``, ``val`` (or ``validation``) or None for all."""
    return DatasetReader(job_dir, split)


@dataclass(frozen=True)
class Rendered:
    """One frame (or data-set sample) in memory.

    image : (H, W, 3) uint8
        The display image over the background colour, as the JPG holds it.
    layers : dict of str to array
        ``rgba`` (H, W, 4), ``albedo`` and ``normal`` (H, W, 3), ``depth`` (H, W), all
        linear float32 as in the EXR; ``mask.<channel>`` (H, W) when the config writes
        EXRs; a data set's ``segmentation`` (H, W) uint8 class ids.
    label : dict
        The frame's ``labels.jsonl`` line (without ``files``).
    """

    index: int
    """0-based frame or sample index."""
    image: np.ndarray
    layers: dict[str, np.ndarray]
    label: dict[str, Any]

    def _repr_png_(self) -> bytes:
        return png_bytes(self.image)


def png_bytes(image: np.ndarray) -> bytes:
    """``(H, W, 3) uint8`` as PNG bytes (what Jupyter shows)."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(image, "RGB").save(buffer, format="PNG")
    return buffer.getvalue()


@dataclass
class Job:
    """A validated job, rendered in memory (``render``, ``frames``) or to its files
    (``run``). The rig and scene are built on the first render and kept for the next."""

    config: JobConfig
    _session: Any = field(default=None, repr=False)
    _preview: Rendered | None = field(default=None, repr=False)

    def __len__(self) -> int:
        """Frames of a clip, samples of a data set."""
        return self.config.n_frames

    @property
    def is_dataset(self) -> bool:
        return self.config.dataset is not None

    @property
    def job_dir(self) -> Path:
        """Where ``run`` writes: ``<outputs.root>/<job>``."""
        from pipeline import files

        return files.inside(Path(self.config.output.root), self.config.job)

    def render(self, index: int = 0) -> Rendered:
        """Frame (sample) ``index``, 0-based, into arrays; nothing is written."""
        return next(self.frames([index]))

    def frames(self, indices: Sequence[int] | None = None) -> Iterator[Rendered]:
        """Render ``indices`` (default: the config's selected frames) lazily, one
        ``Rendered`` at a time, in the order given; nothing is written."""
        chosen = list(self.config.frame_indices if indices is None else indices)
        for i in chosen:
            if not 0 <= i < len(self):
                raise IndexError(f"{self.config.job}: index {i} is not in 0..{len(self) - 1}")
        if self._session is None:
            self._session = (
                _DatasetSession(self.config) if self.is_dataset else _ClipSession(self.config)
            )
        yield from self._session.frames(chosen)

    def run(
        self,
        dry_run: bool = False,
        progress: Callable[[int], Progress] | None = None,
        log: Callable[[str], None] | None = None,
        stop_requested: Callable[[], bool] = lambda: False,
        shard: shards.Shard | None = None,
        executor: ray_executor.RayExecutor | None = None,
    ) -> RunSummary:
        """Render the job to its files under ``job_dir``, as ``run-pipeline CONFIG`` does
        (the options are ``pipeline.jobs.runner.run``'s); re-runs skip finished frames."""
        from pipeline.jobs import runner

        # A data set rendered here reuses the rig and scenes of earlier renders.
        session = self._session if isinstance(self._session, _DatasetSession) else None
        return runner.run(
            self.config,
            dry_run=dry_run,
            progress=progress,
            log=log or runner.stderr_log,
            stop_requested=stop_requested,
            shard=shard,
            executor=executor,
            sample_renderer=session.renderer if session is not None else None,
        )

    def finalize(self, log: Callable[[str], None] | None = None) -> Path:
        """Write the job-wide files of a job rendered by shards (``run-pipeline finalize``)."""
        from pipeline.jobs import runner

        return runner.finalize(self.config, log or runner.stderr_log)

    def dataset(self, split: str | None = None) -> DatasetReader:
        """The data set this job wrote (after ``run``), read lazily."""
        return DatasetReader(self.job_dir, split)

    def _repr_png_(self) -> bytes:
        """Jupyter's preview: the first selected frame, rendered once."""
        if self._preview is None:
            self._preview = self.render(self.config.frame_indices[0])
        return self._preview._repr_png_()


class _ClipSession:
    """A clip's rig, expression and renderer, built once (``pipeline.jobs.clip``)."""

    def __init__(self, config: JobConfig):
        from pipeline import jit
        from pipeline.jobs import clip
        from pipeline.render import render

        jit.prepare_llvm()
        self.variant = render.select_variant(config.render.variant)
        self.prepared = clip.plan(config)
        self.backend = jit.backend(prefer_cuda=self.variant.startswith("cuda"))
        self.renderer = None

    def frames(self, indices: list[int]) -> Iterator[Rendered]:
        from pipeline.jobs import clip, frame

        prepared = self.prepared
        for start in range(0, len(indices), frame.DEFORM_CHUNK):
            chunk = indices[start : start + frame.DEFORM_CHUNK]
            posed = frame.pose_frames(prepared.rig, prepared.expr.factors[chunk], self.backend)
            if self.renderer is None:
                self.renderer = clip.scene(prepared, self.variant)
            for k, index in enumerate(chunk):
                frame_camera, passes = clip.frame_passes(prepared, self.renderer, posed, k, index)
                finished = passes.finish()
                record = clip.frame_record(prepared, index, frame_camera, passes, 0.0)
                label = frame.clip_label(record, finished)
                yield _rendered(prepared.config, index, finished, label)


class _DatasetSession:
    """A data set's sample renderer, built once (``pipeline.jobs.dataset``)."""

    def __init__(self, config: JobConfig):
        from pipeline import jit
        from pipeline.jobs import dataset

        jit.prepare_llvm()
        self.config = config
        self.renderer = dataset.SampleRenderer(config)

    def frames(self, indices: list[int]) -> Iterator[Rendered]:
        from pipeline.jobs import dataset, sampling

        # The renderer poses samples grouped by identity, so they come back in its
        # order; each is handed out in the caller's.
        samples = sampling.samples_at(self.config, indices)
        for sample in samples:
            for done in self.renderer.render([sample]):
                extra = {} if done.class_ids is None else {"segmentation": done.class_ids}
                label = dataset.sample_label(self.config, done)
                yield _rendered(self.config, sample.index, done.frame, label, extra)


def _rendered(
    config: JobConfig,
    index: int,
    finished: Any,
    label: dict[str, Any],
    extra: dict[str, np.ndarray] | None = None,
) -> Rendered:
    """A finished ``render.Frame`` as a ``Rendered``: the JPG's display image and the
    EXR's layers."""
    from pipeline.outputs import writers

    layers = {
        "rgba": finished.rgba,
        "albedo": finished.albedo,
        "normal": finished.normal,
        "depth": finished.depth,
        **{f"mask.{name}": mask for name, mask in finished.masks.items()},
        **(extra or {}),
    }
    image = writers.display_from_linear(finished.composited(config.render.background))
    return Rendered(index=index, image=image, layers=layers, label=label)
