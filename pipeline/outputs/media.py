"""Preview video and contact sheet from rendered frames; takes sRGB arrays, never renderer objects.

Input frames are ``(H, W, 3) uint8`` sRGB, row 0 on top (``writers.display_from_linear``
makes them from linear colour). Both writers go through ``files.atomic_write``,
so a killed job never leaves a half-written file under the final name::

    outputs: [jpg, mp4, sheet]    # preview.mp4 (H.264) and sheet.jpg beside frames/

The MP4 is H.264 (libx264), yuv420p, tagged BT.709 so players do not shift the
colours, encoded by the ffmpeg binary that ships with ``imageio-ffmpeg`` (no system
ffmpeg needed). yuv420p needs even sizes: an odd width or height is padded by one
pixel that repeats the last column/row.
"""

from __future__ import annotations

import contextlib
import errno
import io
import itertools
import math
import os
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from pipeline import files
from pipeline.errors import OutputError

BACKGROUND = (24, 24, 24)
"""Contact sheet background, sRGB: dark so renders on light backgrounds stand out."""

CAPTION_COLOUR = (220, 220, 220)
TITLE_COLOUR = (255, 255, 255)
CAPTION_PX = 14
"""Caption font size in pixels (PIL's bundled font; 12 px is the legibility floor)."""

TITLE_PX = 18
GAP = 8
"""Pixels between thumbnails and around the sheet's edge."""


# --------------------------------------------------------------------------- video


def _ffmpeg_exe() -> str:
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


def _check_frame(frame: np.ndarray, shape: tuple[int, ...] | None, index: int) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
        raise ValueError(
            f"frame {index}: expected (H, W, 3) uint8 sRGB, got {frame.shape} {frame.dtype}"
        )
    if shape is not None and frame.shape != shape:
        raise ValueError(f"frame {index}: shape {frame.shape} differs from frame 0's {shape}")
    return frame


def pad_even(frame: np.ndarray) -> np.ndarray:
    """``frame`` with its last row/column repeated where H or W is odd.

    Parameters
    ----------
    frame : (H, W, 3) uint8

    Returns
    -------
    (H + H % 2, W + W % 2, 3) uint8
        C-contiguous, ready to stream to ffmpeg.
    """
    height, width = frame.shape[:2]
    # Edge repeat, not black: a dark line on the border would show in every player.
    padded = np.pad(frame, ((0, height % 2), (0, width % 2), (0, 0)), mode="edge")
    return np.ascontiguousarray(padded)


def _encode_mp4(
    tmp: Path, frames: Iterable[np.ndarray], shape: tuple[int, ...], fps: float, crf: int
) -> None:
    height, width = shape[0] + shape[0] % 2, shape[1] + shape[1] % 2
    rate = Fraction(fps).limit_denominator(100_000)
    cmd = [
        _ffmpeg_exe(), "-y", "-nostdin", "-loglevel", "error",
        "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}",
        "-r", str(rate), "-i", "-", "-an",
        "-c:v", "libx264", "-preset", "fast", "-crf", str(crf),
        # Convert with the BT.709 matrix and say so; untagged yuv is read as BT.601
        # by some players and BT.709 by others, which tints skin differently.
        "-vf", "scale=out_color_matrix=bt709:out_range=tv,setparams=colorspace=bt709"
        ":color_primaries=bt709:color_trc=iec61966-2-1:range=tv", "-pix_fmt", "yuv420p",
        "-movflags", "+faststart", "-f", "mp4", str(tmp),
    ]  # fmt: skip
    # ffmpeg's log goes to a file, not a pipe: a full stderr pipe would block ffmpeg
    # while we block writing frames to it.
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=log)
        assert proc.stdin is not None
        sent = 0
        try:
            for index, frame in enumerate(frames):
                proc.stdin.write(pad_even(_check_frame(frame, shape, index)).tobytes())
                sent += 1
        except BrokenPipeError:
            pass  # ffmpeg stopped early; its log below says why
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        finally:
            with contextlib.suppress(BrokenPipeError):
                proc.stdin.close()
        code = proc.wait()
        if code != 0:
            log.seek(0)
            raise _ffmpeg_failure(log.read().decode(errors="replace"), code, sent)


def _ffmpeg_failure(log: str, code: int, sent: int) -> Exception:
    """What ffmpeg's exit ``code`` and ``log`` mean: a full disk as the ``OSError`` that
    ``files.atomic_write`` words for every writer, else ffmpeg's last log line."""
    if files.says_no_space(log):
        # ffmpeg logs "No space left on device" on a line of its own muxer's; the last
        # line is often only "Conversion failed!" or a close error.
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    lines = log.strip().splitlines()
    reason = lines[-1] if lines else "no message"
    return OutputError(f"ffmpeg failed (exit {code}) after {sent} frame(s): {reason}")


def write_preview_mp4(
    path: str | Path, frames: Iterable[np.ndarray], fps: float, crf: int = 20
) -> None:
    """Encode ``frames`` as an H.264 MP4 at ``path``, atomically.

    Parameters
    ----------
    path : str or Path
        Destination; the video appears under this name only once it is complete.
    frames : iterable of (H, W, 3) uint8
        sRGB frames, all the same shape; consumed lazily, so a generator over
        rendered frames never holds the whole clip in memory.
    fps : float
        Frames per second (``29.97`` and ``30000/1001`` style rates are kept exact
        enough as a fraction).
    crf : int
        libx264 constant rate factor; 20 is visually clean for previews.

    Raises
    ------
    ValueError
        No frames, or a frame of the wrong shape or dtype (no file is left).
    OutputError
        ffmpeg or the disk failed.
    """
    path = Path(path)
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    if not 0 <= crf <= 51:
        raise ValueError(f"crf must be in 0..51 (libx264, 8-bit), got {crf}")
    iterator = iter(frames)
    first = next(iterator, None)
    if first is None:
        raise ValueError(f"{path}: no frames to encode")
    first = _check_frame(first, None, 0)
    stream = itertools.chain([first], iterator)
    try:
        files.atomic_write(path, lambda tmp: _encode_mp4(tmp, stream, first.shape, fps, crf))
    except OutputError as exc:
        message = str(exc)
        raise OutputError(
            message if message.startswith(str(path)) else f"{path}: {message}"
        ) from None


@dataclass(frozen=True)
class VideoInfo:
    """What ffmpeg reports about a video's first stream.

    Parameters
    ----------
    codec : str
        ffmpeg's codec description, e.g. ``"h264 (High) (avc1 / 0x31637661)"``.
    pix_fmt : str
        Pixel format, e.g. ``"yuv420p(tv, bt709, progressive)"``.
    width, height : int
        Frame size in pixels.
    fps : float
        Frame rate.
    """

    codec: str
    pix_fmt: str
    width: int
    height: int
    fps: float


def probe_video(path: str | Path) -> VideoInfo:
    """Codec, pixel format, size and rate of a video, read with the bundled ffmpeg."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    try:
        meta = next(reader)
    except (OSError, RuntimeError, StopIteration) as exc:
        raise OutputError(f"{path}: cannot probe video: {exc}") from None
    finally:
        reader.close()
    width, height = meta["size"]
    return VideoInfo(meta["codec"], meta["pix_fmt"], int(width), int(height), float(meta["fps"]))


def probe_frame_count(path: str | Path) -> int:
    """Number of frames in a video, counted by decoding it with the bundled ffmpeg."""
    import imageio_ffmpeg

    try:
        n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    except (OSError, RuntimeError) as exc:
        raise OutputError(f"{path}: cannot count frames: {exc}") from None
    return int(n_frames)


# --------------------------------------------------------------------------- contact sheet


def frame_caption(index: int, fps: float) -> str:
    """Caption for 0-based frame ``index``: 1-based number and time, ``"0012  t=0.46 s"``."""
    return f"{index + 1:04d}  t={index / fps:.2f} s"


def _font(size: int):  # -> PIL.ImageFont.FreeTypeFont | ImageFont
    from PIL import ImageFont

    try:
        # Pillow >= 10.1 scales its bundled font when FreeType is present; older or
        # FreeType-less builds only have the ~11 px bitmap font.
        return ImageFont.load_default(size=size)
    except (TypeError, ImportError, OSError):
        return ImageFont.load_default()


def _line_height(font) -> int:
    left, top, right, bottom = font.getbbox("Ag0|")
    return int(bottom) + 2


def _fit(text: str, font, width: int) -> str:
    """``text``, shortened with an ellipsis until it fits ``width`` pixels."""
    if font.getlength(text) <= width:
        return text
    while text and font.getlength(text + "…") > width:
        text = text[:-1]
    return text + "…"


@dataclass(frozen=True)
class SheetLayout:
    """Pixel geometry of a contact sheet: a grid of thumbnails, each with a caption strip.

    Parameters
    ----------
    columns, rows : int
        Grid size.
    thumb_width, thumb_height : int
        Thumbnail size in pixels.
    caption_height, title_height : int
        Height of the strip under each thumbnail and of the header (0 without title).
    width, height : int
        Size of the whole sheet.
    """

    columns: int
    rows: int
    thumb_width: int
    thumb_height: int
    caption_height: int
    title_height: int
    width: int
    height: int

    def thumb_origin(self, index: int) -> tuple[int, int]:
        """``(row, col)`` pixel of the top-left corner of thumbnail ``index``."""
        r, c = divmod(index, self.columns)
        y = GAP + self.title_height + r * (self.thumb_height + self.caption_height + GAP)
        return y, GAP + c * (self.thumb_width + GAP)

    def caption_origin(self, index: int) -> tuple[int, int]:
        """``(row, col)`` pixel of the top-left corner of caption strip ``index``."""
        y, x = self.thumb_origin(index)
        return y + self.thumb_height, x


def sheet_layout(
    n_images: int,
    image_size: tuple[int, int],
    columns: int | None = None,
    max_width: int = 2048,
    has_title: bool = False,
) -> SheetLayout:
    """The grid for ``n_images`` thumbnails of images of ``image_size`` = ``(H, W)``.

    ``columns`` defaults to ``ceil(sqrt(n_images))``. Thumbnails keep the images'
    aspect ratio and are never enlarged; they shrink so the sheet fits ``max_width``.
    """
    if n_images < 1:
        raise ValueError("a contact sheet needs at least one image")
    height, width = image_size
    columns = min(columns or math.ceil(math.sqrt(n_images)), n_images)
    if columns < 1:
        raise ValueError(f"columns must be >= 1, got {columns}")
    rows = math.ceil(n_images / columns)
    thumb_width = min(width, (max_width - (columns + 1) * GAP) // columns)
    if thumb_width < 1:
        raise ValueError(f"max_width {max_width} is too small for {columns} columns")
    thumb_height = max(1, round(height * thumb_width / width))
    caption_height = _line_height(_font(CAPTION_PX)) + 4
    title_height = _line_height(_font(TITLE_PX)) + GAP if has_title else 0
    return SheetLayout(
        columns=columns,
        rows=rows,
        thumb_width=thumb_width,
        thumb_height=thumb_height,
        caption_height=caption_height,
        title_height=title_height,
        width=columns * thumb_width + (columns + 1) * GAP,
        height=GAP + title_height + rows * (thumb_height + caption_height + GAP),
    )


def contact_sheet(
    images: Sequence[np.ndarray],
    captions: Sequence[str],
    columns: int | None = None,
    max_width: int = 2048,
    title: str | None = None,
) -> np.ndarray:
    """A grid of thumbnails, each captioned, on a dark background.

    Parameters
    ----------
    images : (N,) sequence of (H, W, 3) uint8
        sRGB frames; the first one's size sets the grid, others are fitted into it.
    captions : (N,) sequence of str
        One line under each thumbnail, e.g. ``frame_caption(i, fps)``; cut with an
        ellipsis if wider than the thumbnail.
    columns : int, optional
        Grid columns; default ``ceil(sqrt(N))``.
    max_width : int
        Upper bound on the sheet width in pixels.
    title : str, optional
        A header line (job name, emotion).

    Returns
    -------
    (H', W', 3) uint8
        ``H', W'`` = ``sheet_layout(...).height, .width``.
    """
    from PIL import Image, ImageDraw

    if len(images) != len(captions):
        raise ValueError(f"{len(images)} images but {len(captions)} captions")
    if len(images) == 0:
        raise ValueError("a contact sheet needs at least one image")
    checked = [_check_frame(image, None, i) for i, image in enumerate(images)]
    layout = sheet_layout(len(checked), checked[0].shape[:2], columns, max_width, bool(title))
    sheet = Image.new("RGB", (layout.width, layout.height), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    caption_font, title_font = _font(CAPTION_PX), _font(TITLE_PX)
    if title:
        draw.text((GAP, GAP), _fit(title, title_font, layout.width - 2 * GAP),
                  font=title_font, fill=TITLE_COLOUR)  # fmt: skip
    box = (layout.thumb_width, layout.thumb_height)
    for index, (image, caption) in enumerate(zip(checked, captions, strict=True)):
        thumb = Image.fromarray(image, "RGB")
        # Fit inside the cell keeping aspect (a differently sized image is letterboxed).
        scale = min(box[0] / thumb.width, box[1] / thumb.height, 1.0)
        size = (max(1, round(thumb.width * scale)), max(1, round(thumb.height * scale)))
        if size != thumb.size:
            thumb = thumb.resize(size, Image.Resampling.LANCZOS)
        y, x = layout.thumb_origin(index)
        sheet.paste(thumb, (x + (box[0] - size[0]) // 2, y + (box[1] - size[1]) // 2))
        cy, cx = layout.caption_origin(index)
        draw.text((cx + 2, cy + 2), _fit(caption, caption_font, layout.thumb_width - 4),
                  font=caption_font, fill=CAPTION_COLOUR)  # fmt: skip
    return np.asarray(sheet, dtype=np.uint8).copy()


def write_contact_sheet(
    path: str | Path,
    images: Sequence[np.ndarray],
    captions: Sequence[str],
    columns: int | None = None,
    max_width: int = 2048,
    title: str | None = None,
    quality: int = 90,
) -> None:
    """``contact_sheet(...)`` saved as a JPG (sRGB, ``quality``) at ``path``, atomically.

    Parameters
    ----------
    path : str or Path
        Destination ``.jpg``.
    images, captions, columns, max_width, title
        As for ``contact_sheet``.
    quality : int
        JPEG quality, 1-95.
    """
    from PIL import Image

    sheet = contact_sheet(images, captions, columns=columns, max_width=max_width, title=title)
    buffer = io.BytesIO()
    Image.fromarray(sheet, "RGB").save(buffer, format="JPEG", quality=quality)
    files.write_bytes(Path(path), buffer.getvalue())
