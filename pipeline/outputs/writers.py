"""Writers for everything a job leaves on disk; they take numpy arrays, never Mitsuba objects.

Layout under ``<root>/<job>/`` (file numbers are 1-based, frame indices 0-based)::

    frames/<job>.0001.jpg   display JPG (``display_from_linear``: highlights rolled off,
                            then sRGB) composited over the background colour
    exr/<job>.0001.exr      linear EXR: R G B A (premultiplied, no background),
                            albedo.R/G/B, normal.X/Y/Z (head space), depth.Z (camera z, m;
                            +inf where nothing was hit; always float32), mask.<channel>
                            (each zone/muscle channel's influence seen through the pixel)
    meshes/<job>.0001.ply   posed skin (with --export-meshes)
    state/0001.json         a frame's input hash and timings, written last: a frame
                            is done when this file matches (resume skips it)
    manifest.json           config hash, versions, variant, resolution, spp, timings

Every file goes through ``pipeline.files.atomic_write``, so a killed job never leaves a
half-written frame behind.
"""

from __future__ import annotations

import collections
import errno
import io
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.files import atomic_write, write_bytes


def frame_name(job: str, index: int, ext: str, digits: int = 4) -> str:
    """``<job>.0001.<ext>`` for 0-based frame ``index`` (``digits`` wide, 1-based)."""
    return f"{job}.{index + 1:0{digits}d}.{ext}"


def srgb_from_linear(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB transfer, ``(..., 3) float`` -> ``(..., 3) uint8``."""
    c = np.clip(linear, 0.0, 1.0)
    encoded = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return np.round(encoded * 255.0).astype(np.uint8)


HIGHLIGHT_KNEE = 0.6
"""Linear value above which ``display_from_linear`` rolls a channel off instead of
clipping it at 1. Lit skin reaches 1.5 in red under the three-point key and 1.7 under
the studio soft box, where a plain clip flattened 30 % and 44 % of a frontal head's
pixels; below the knee (sRGB 203) the display image is the plain sRGB transfer."""


def roll_off_highlights(linear: np.ndarray) -> np.ndarray:
    """Each channel of scene-linear colour above ``HIGHLIGHT_KNEE`` k mapped to
    ``k + (1 - k) (1 - exp(-(x - k) / (1 - k)))``: C1 at the knee and approaching 1, as a
    film shoulder does; values at or below k are returned unchanged (float64)."""
    x = np.asarray(linear, np.float64)
    k = HIGHLIGHT_KNEE
    rolled = k + (1.0 - k) * -np.expm1(-(np.maximum(x, k) - k) / (1.0 - k))
    return np.where(x > k, rolled, x)


def display_from_linear(linear: np.ndarray) -> np.ndarray:
    """Scene-linear ``(..., 3) float`` -> display ``(..., 3) uint8``: highlights rolled off
    (``roll_off_highlights``), then the sRGB transfer. The EXR layers stay scene-linear;
    the JPG, the preview video and the live view are display images."""
    return srgb_from_linear(roll_off_highlights(linear))


def jpg_bytes(linear_rgb: np.ndarray, quality: int = 95) -> bytes:
    """Encode ``(H, W, 3)`` scene-linear colour as a display JPG (``display_from_linear``)."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(display_from_linear(linear_rgb), "RGB").save(
        buffer, format="JPEG", quality=quality, subsampling=0, optimize=False
    )
    return buffer.getvalue()


def write_jpg(path: Path, linear_rgb: np.ndarray, quality: int = 95) -> None:
    write_bytes(path, jpg_bytes(linear_rgb, quality))


EXR_LAYERS = (
    "R",
    "G",
    "B",
    "A",
    "albedo.R",
    "albedo.G",
    "albedo.B",
    "normal.X",
    "normal.Y",
    "normal.Z",
    "depth.Z",
)
"""Channels every frame's EXR holds, before the ``mask.<channel>`` layers."""


def exr_channels(
    rgba: np.ndarray,
    albedo: np.ndarray,
    normal: np.ndarray,
    depth: np.ndarray,
    half: bool,
    masks: dict[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """The EXR layer set as ``name -> (H, W)`` arrays (layers named ``layer.X``);
    each mask becomes ``mask.<channel>``."""
    dtype = np.float16 if half else np.float32
    channels = {name: rgba[..., i].astype(dtype) for i, name in enumerate("RGBA")}
    channels.update({f"albedo.{c}": albedo[..., i].astype(dtype) for i, c in enumerate("RGB")})
    channels.update({f"normal.{c}": normal[..., i].astype(dtype) for i, c in enumerate("XYZ")})
    channels["depth.Z"] = depth.astype(np.float32)
    for name, mask in (masks or {}).items():
        channels[f"mask.{name}"] = mask.astype(dtype)
    return {k: np.ascontiguousarray(v) for k, v in channels.items()}


def write_exr(path: Path, channels: dict[str, np.ndarray]) -> None:
    """One scanline EXR with RLE compression holding every channel."""
    import OpenEXR

    # RLE, not ZIP: most layers are masks, zero off their zone, which RLE packs nearly as
    # well (demo frame, 512^2 float32 with 51 masks: 9.2 MB against 7.7 MB) in under half
    # the CPU time (0.13 s against 0.30 s), time the writer thread takes from the renderer.
    header = {"compression": OpenEXR.RLE_COMPRESSION, "type": OpenEXR.scanlineimage}
    # Encoded in memory and written by Python, whose writes report a full disk: writing to
    # a path, OpenEXR drops the error of its last buffered write (up to 8 kB, so a small
    # EXR comes out empty or cut short without an exception).
    buffer = io.BytesIO()
    with OpenEXR.File(header, channels) as exr:
        try:
            exr.write(buffer)
        except TypeError:  # an older OpenEXR writes only to a path
            atomic_write(path, lambda tmp: _write_exr_checked(exr, tmp))
            return
    write_bytes(path, buffer.getvalue())


def _write_exr_checked(exr: Any, tmp: Path) -> None:
    """Write ``exr`` to ``tmp`` and read it back: an error of the last write is lost."""
    exr.write(str(tmp))
    try:
        read_exr(tmp)
    except (OSError, RuntimeError, ValueError):
        raise OSError(errno.EIO, "the file written does not read back (disk full?)") from None


def read_exr(path: Path) -> dict[str, np.ndarray]:
    """All channels of an EXR as ``name -> (H, W)`` arrays."""
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as exr:
        return {name: np.array(ch.pixels) for name, ch in exr.channels().items()}


def write_ply(path: Path, positions: np.ndarray, faces: np.ndarray) -> None:
    """Posed mesh as binary PLY via trimesh, vertex order kept."""
    import trimesh

    mesh = trimesh.Trimesh(positions, faces, process=False)
    write_bytes(path, mesh.export(file_type="ply"))


class BackgroundWriter:
    """Runs write jobs one at a time, in submission order, on a worker thread.

    At most ``depth`` jobs wait or run at once: ``submit`` blocks on the oldest when
    the queue is full, so memory stays bounded and a slow disk slows the renderer
    instead of piling up frames. A job's exception is raised again by the ``submit``
    or ``close`` that collects it. Each job's return value is passed to ``on_done`` in
    the caller's thread.
    """

    def __init__(self, depth: int = 2, on_done: Callable[[Any], None] = lambda result: None):
        self.depth = depth
        self.on_done = on_done
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mimika-writer")
        self._pending: collections.deque[Future] = collections.deque()

    def submit(self, job: Callable[[], Any]) -> None:
        """Queue ``job``; first waits for (and collects) the oldest when ``depth`` are queued."""
        while len(self._pending) >= self.depth:
            self._collect()
        self._pending.append(self._pool.submit(job))

    def _collect(self) -> None:
        future = self._pending[0]
        result = future.result()  # re-raises the job's exception here
        self._pending.popleft()
        self.on_done(result)

    def close(self) -> None:
        """Wait for every queued job (raising the first failure), then stop the thread.
        If a job fails or the wait is interrupted (a second Ctrl-C), jobs not yet started
        are dropped: their frames have no state record, so a re-run renders them."""
        try:
            while self._pending:
                self._collect()
        finally:
            self._pending.clear()
            self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> BackgroundWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
