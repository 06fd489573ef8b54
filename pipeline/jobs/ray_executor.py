"""Ray executor: a job's frames rendered by Ray actors, results in the usual layout.

Each actor (``RenderWorker``) builds the rig and the Mitsuba scene once, then renders the
chunks of frames the driver hands it. It writes a frame's files into a scratch folder of
its own and returns their bytes; the driver (``clip.run``, holding the job or shard lock)
writes them under the job folder, the state record last. So workers need no shared file
system, a frame is on disk only once it is whole, and output from Ray is byte-identical
to the plain executor's. A worker that dies is restarted by Ray (which rebuilds its scene)
and its unfinished chunk retried (``max_restarts`` / ``max_task_retries``); a worker that
cannot be restarted has its chunk handed to the others.
"""

from __future__ import annotations

import collections
import contextlib
import functools
import json
import os
import re
import shutil
import signal
import socket
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pipeline import files
from pipeline.errors import RenderError
from pipeline.jobs import clip, dataset, frame
from pipeline.outputs import writers

if TYPE_CHECKING:
    from pipeline.config import JobConfig

RESTARTS = 3
"""Times Ray restarts a dead worker and retries its chunk before the driver gives the
chunk to the remaining workers."""
IN_FLIGHT = 2
"""Chunks queued per worker, so that a worker never waits for the driver between chunks."""
MAX_CHUNK = 8
"""Frames per task at most: a dead worker costs at most this many re-rendered frames."""
INSTALL_HINT = "the Ray executor needs the distributed extra: pip install 'mimika[distributed]'"

FrameResult = tuple[int, list[tuple[str, bytes]], dict[str, float]]
"""A rendered frame: index, its files as (path in the job folder, bytes), state record
last, and its timings."""


def import_ray() -> Any:
    """The ``ray`` module; raises ``RenderError`` with the install command if it is absent."""
    try:
        import ray
    except ImportError:
        raise RenderError(INSTALL_HINT) from None
    return ray


class RenderWorker:
    """One Ray actor's state, built once: the job's rig, expression and scene, or for a
    data set its ``dataset.SampleRenderer`` (rig, identities, one scene per lighting/mode)."""

    def __init__(self, config: JobConfig, threads: int):
        from pipeline import jit

        jit.prepare_llvm()
        import drjit as dr

        from pipeline.render import render

        dr.set_thread_count(threads)
        self.scratch = Path(tempfile.mkdtemp(prefix="mimika-ray-"))
        self.config = config
        self.samples = None
        if config.dataset is not None:
            self.samples = dataset.SampleRenderer(config)
            return
        self.variant = render.select_variant(config.render.variant)
        self.prepared = clip.plan(config)
        self.renderer = render.Renderer(
            self.prepared.rig,
            self.prepared.config.camera,
            config.render,
            self.variant,
            with_masks="exr" in config.output.kinds,
        )
        self.backend = jit.backend(prefer_cuda=self.variant.startswith("cuda"))

    def pid(self) -> int:
        """This worker's process id."""
        return os.getpid()

    def _take(self, index: int) -> list[tuple[str, bytes]]:
        """Read and remove frame ``index``'s files from the scratch folder, state record last."""
        state = frame.state_path(self.config, self.scratch, index).relative_to(self.scratch)
        blobs = []
        for name in [*frame.output_files(self.config, index).values(), state.as_posix()]:
            path = self.scratch / name
            blobs.append((name, path.read_bytes()))
            path.unlink()
        return blobs

    def render(self, chunk: list[int], hashes: dict[int, str]) -> list[FrameResult]:
        """Pose ``chunk`` in one Dr.Jit launch, render and encode each frame; ``hashes``
        (the driver's, so that they never depend on this node's versions) go into the
        state records. A data set's samples go through ``dataset.render_samples``."""
        if self.samples is not None:
            return self._render_samples(chunk)

        prepared = self.prepared
        config, the_rig, expr = prepared.config, prepared.rig, prepared.expr
        t0 = time.perf_counter()
        posed = frame.pose_frames(the_rig, expr.factors[chunk], self.backend)
        deform_each = (time.perf_counter() - t0) / len(chunk)
        results: list[FrameResult] = []

        def encode(index: int, frame_camera, passes) -> FrameResult:
            record = frame.FrameRecord(
                config=config,
                rig=the_rig,
                job_dir=self.scratch,
                index=index,
                camera=frame_camera,
                passes=passes,
                expr=expr,
                input_hash=hashes[index],
                deform_s=deform_each,
            )
            timings = frame.write_frame(record)
            return index, self._take(index), timings

        # As in the plain executor, frame n is finished and encoded while n + 1 renders.
        with writers.BackgroundWriter(frame.WRITE_QUEUE, on_done=results.append) as writer:
            for k, index in enumerate(chunk):
                frame_camera, passes = clip.frame_passes(prepared, self.renderer, posed, k, index)
                writer.submit(functools.partial(encode, index, frame_camera, passes))
        return results

    def _render_samples(self, chunk: list[int]) -> list[FrameResult]:
        rendered, _ = dataset.render_samples(
            self.config, chunk, self.scratch, self.samples, log=lambda message: None
        )
        results = []
        for index in rendered:
            state = frame.state_path(self.config, self.scratch, index)
            timings = json.loads(state.read_text())["seconds"]
            results.append((index, self._take(index), timings))
        return results

    def cleanup(self) -> None:
        """Remove the scratch folder (``ray.kill`` would leave it behind)."""
        shutil.rmtree(self.scratch, ignore_errors=True)


@dataclass
class RayExecutor:
    """Render on ``workers`` Ray actors of ``worker_cpus`` CPUs (and render threads) each.

    address
        An existing cluster (``ray://host:10001`` or ``host:6379``); None starts a local
        Ray instance for the run (or uses the one this process already started).
    workers
        Actors to start; None: the cluster's CPUs divided by ``worker_cpus`` (at least 1).
    """

    address: str | None = None
    workers: int | None = None
    worker_cpus: int = 2
    _actors: list[Any] = field(default_factory=list, init=False, repr=False)
    _started_ray: bool = field(default=False, init=False, repr=False)

    def describe(self) -> str:
        """One line for manifests: ``ray (2 workers x 1 CPU, local)``."""
        where = self.address or "local"
        count = self.workers if self.workers is not None else "auto"
        return f"ray ({count} workers x {self.worker_cpus} CPU, {where})"

    def _connect(self, ray: Any) -> bool:
        """Start or join Ray; True when this call started it (and so must stop it)."""
        if self.address is not None:
            _check_reachable(self.address)
        if ray.is_initialized():
            return False
        # ray.init installs a SIGTERM handler that aborts the process (exit 134); keep the
        # caller's, which stops after the frame in flight (exit 130, frames kept).
        previous = signal.getsignal(signal.SIGTERM)
        try:
            return self._init(ray)
        finally:
            with contextlib.suppress(ValueError, TypeError):  # not the main thread / no handler
                signal.signal(signal.SIGTERM, previous)

    def _init(self, ray: Any) -> bool:
        if self.address is not None:
            try:
                ray.init(address=self.address, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise RenderError(f"cannot join the Ray cluster {self.address}: {exc}") from None
            return True
        wanted = (self.workers or 1) * self.worker_cpus
        ray.init(
            address="local",  # a new instance, even where `ray start` left a cluster running
            num_cpus=max(os.cpu_count() or 1, wanted),
            include_dashboard=False,
            log_to_driver=False,
            object_store_memory=512 * 1024**2,
        )
        return True

    def render(
        self,
        prepared: clip.Plan,
        todo: list[int],
        tick: Callable[[int, int], None] | None,
        stop_requested: Callable[[], bool],
        add_seconds: Callable[[dict[str, float]], None],
    ) -> list[int]:
        """Render ``todo`` on the workers and write each frame into the job folder as it
        arrives; returns the indices in the order they were written."""
        return self.render_indices(
            prepared.config, prepared.job_dir, prepared.hashes, todo, tick, stop_requested,
            add_seconds,
        )  # fmt: skip

    def render_indices(
        self,
        config: JobConfig,
        job_dir: Path,
        hashes: dict[int, str],
        todo: list[int],
        tick: Callable[[int, int], None] | None,
        stop_requested: Callable[[], bool],
        add_seconds: Callable[[dict[str, float]], None],
    ) -> list[int]:
        """``render`` for a job's frames or a data set's samples (``hashes`` may be empty
        for samples, whose workers hash them); the indices in the order written."""
        try:
            if not todo:
                return []
            if not self._actors:
                self.start(config)
            ray = import_ray()
            return self._drive(
                ray, self._actors[: len(todo)], job_dir, hashes, todo, tick, stop_requested,
                add_seconds,
            )  # fmt: skip
        finally:
            self.close()

    def start(self, config: JobConfig) -> None:
        """Start or join Ray and create the workers, which then build their rig and scene
        while this process plans the job (``config`` unfitted is fine: fitting the camera
        gives the same camera again)."""
        ray = import_ray()
        self._started_ray = self._connect(ray)
        count = self.workers or max(
            1, int(ray.cluster_resources().get("CPU", 1)) // self.worker_cpus
        )
        actor_class = ray.remote(RenderWorker).options(
            num_cpus=self.worker_cpus, max_restarts=RESTARTS, max_task_retries=RESTARTS
        )
        self._actors = [actor_class.remote(config, self.worker_cpus) for _ in range(count)]

    def close(self) -> None:
        """Stop the workers, and Ray if ``start`` started it; a no-op when not started."""
        if not self._actors and not self._started_ray:
            return
        ray = import_ray()
        with contextlib.suppress(Exception):  # a dead worker has nothing left to clean
            ray.get([actor.cleanup.remote() for actor in self._actors], timeout=10)
        for actor in self._actors:
            ray.kill(actor)
        self._actors = []
        if self._started_ray:
            ray.shutdown()
            self._started_ray = False

    def _drive(
        self, ray, actors, job_dir, hashes, todo, tick, stop_requested, add_seconds
    ) -> list[int]:
        size = max(1, min(MAX_CHUNK, -(-len(todo) // (2 * IN_FLIGHT * len(actors)))))
        queue = collections.deque(todo[i : i + size] for i in range(0, len(todo), size))
        pending: dict[Any, tuple[Any, list[int]]] = {}
        alive = list(actors)
        written: list[int] = []

        def submit(actor) -> None:
            chunk = queue.popleft()
            wanted = {i: hashes[i] for i in chunk if i in hashes}
            pending[actor.render.remote(chunk, wanted)] = (actor, chunk)

        for _ in range(IN_FLIGHT):
            for actor in alive:
                if queue:
                    submit(actor)
        while pending:
            if stop_requested():
                raise KeyboardInterrupt
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
            for ref in ready:
                actor, chunk = pending.pop(ref)
                try:
                    results = ray.get(ref)
                except ray.exceptions.RayActorError as exc:
                    # Ray's restarts are used up, or the actor could not be built: the chunk
                    # goes to the other workers; with none left the job fails.
                    if actor in alive:
                        alive.remove(actor)
                    if not alive:
                        raise RenderError(f"every Ray worker failed: {_reason(exc)}") from None
                    queue.appendleft(chunk)
                    submit(alive[len(written) % len(alive)])
                    continue
                except ray.exceptions.RayTaskError as exc:
                    raise RenderError(
                        f"a Ray worker failed on frames {chunk[0] + 1}-{chunk[-1] + 1}: "
                        f"{_reason(exc)}"
                    ) from None
                for index, blobs, timings in results:
                    t0 = time.perf_counter()
                    for name, data in blobs:  # the state record is last
                        files.write_bytes(files.inside(job_dir, name), data)
                    add_seconds({**timings, "ray_write": time.perf_counter() - t0})
                    written.append(index)
                    if tick:
                        tick(len(written), index)
                if queue:
                    submit(actor)
        return written


CONNECT_TIMEOUT_S = 5.0
"""Seconds to wait for a cluster's port before saying it is unreachable."""


def _check_reachable(address: str) -> None:
    """Raise ``RenderError`` when ``[ray://]host:port`` accepts no connection: ``ray.init``
    would retry an unreachable cluster for minutes, logging a warning every few seconds."""
    match = re.fullmatch(r"(?:ray://)?\[?([^\]]+?)\]?:(\d+)", address.strip())
    if match is None:  # "auto" or another form Ray resolves itself
        return
    try:
        socket.create_connection((match[1], int(match[2])), CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise RenderError(f"cannot reach the Ray cluster at {address}: {reason}") from None


def _reason(exc: BaseException) -> str:
    """The worker-side error of a Ray exception, as one line."""
    cause = getattr(exc, "cause", None) or exc
    return (str(cause).strip().splitlines() or [type(cause).__name__])[-1]
