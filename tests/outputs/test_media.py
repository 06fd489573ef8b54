"""Preview MP4 and contact sheet writers (bundled ffmpeg, Pillow)."""

from __future__ import annotations

import io
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from pipeline.errors import OutputError
from pipeline.outputs import media


def synthetic_frames(n: int, height: int, width: int) -> list[np.ndarray]:
    """A bar sweeping left to right over a gradient: every frame differs."""
    rows = np.linspace(0, 255, height, dtype=np.float64)[:, None]
    frames = []
    for i in range(n):
        frame = np.zeros((height, width, 3), np.uint8)
        frame[..., 1] = rows.astype(np.uint8)
        frame[:, (i * width) // n, :] = 255
        frames.append(frame)
    return frames


def decode_first_frame(path: Path) -> np.ndarray:
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    frame = np.frombuffer(next(reader), np.uint8).reshape(height, width, 3)
    reader.close()
    return frame


# --------------------------------------------------------------------------- mp4


def test_preview_mp4_has_every_frame_and_is_h264(tmp_path):
    path = tmp_path / "preview.mp4"
    media.write_preview_mp4(path, iter(synthetic_frames(12, 48, 64)), fps=24)
    assert media.probe_frame_count(path) == 12
    info = media.probe_video(path)
    assert info.codec.startswith("h264")
    assert info.pix_fmt.startswith("yuv420p")
    assert "bt709" in info.pix_fmt  # tagged, so players pick the right matrix
    assert (info.width, info.height, info.fps) == (64, 48, 24.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["preview.mp4"]


def test_preview_mp4_odd_size_is_padded_by_one_pixel(tmp_path):
    path = tmp_path / "odd.mp4"
    media.write_preview_mp4(path, synthetic_frames(5, 17, 33), fps=30)
    info = media.probe_video(path)
    assert (info.width, info.height) == (34, 18)
    assert media.probe_frame_count(path) == 5


def test_pad_even_repeats_the_edge():
    frame = np.arange(3 * 5 * 3, dtype=np.uint8).reshape(3, 5, 3)
    padded = media.pad_even(frame)
    assert padded.shape == (4, 6, 3)
    np.testing.assert_array_equal(padded[:3, :5], frame)
    np.testing.assert_array_equal(padded[3, :5], frame[2])
    np.testing.assert_array_equal(padded[:3, 5], frame[:, 4])
    np.testing.assert_array_equal(media.pad_even(padded), padded)  # even sizes untouched


def test_preview_mp4_keeps_colours(tmp_path):
    frame = np.zeros((32, 48, 3), np.uint8)
    frame[:, :16] = (200, 40, 40)
    frame[:, 16:32] = (128, 128, 128)
    frame[:, 32:] = (30, 160, 90)
    path = tmp_path / "colour.mp4"
    media.write_preview_mp4(path, [frame] * 3, fps=24)
    decoded = decode_first_frame(path).astype(int)
    # Patch centres, away from chroma blur at the borders; a BT.601/709 mix-up moves
    # the red and green patches by ~10 levels.
    for x in (8, 24, 40):
        np.testing.assert_allclose(decoded[16, x], frame[16, x], atol=5)


def test_preview_mp4_failure_leaves_no_file(tmp_path):
    def frames():
        yield from synthetic_frames(3, 16, 16)
        yield np.zeros((8, 8, 3), np.uint8)  # the renderer changed resolution mid-clip

    with pytest.raises(ValueError, match="frame 3: shape"):
        media.write_preview_mp4(tmp_path / "broken.mp4", frames(), fps=24)
    with pytest.raises(ValueError, match="no frames"):
        media.write_preview_mp4(tmp_path / "empty.mp4", [], fps=24)
    with pytest.raises(ValueError, match="uint8"):
        media.write_preview_mp4(tmp_path / "float.mp4", [np.zeros((8, 8, 3))], fps=24)
    assert list(tmp_path.iterdir()) == []


def test_preview_mp4_ffmpeg_error_is_an_output_error(tmp_path, monkeypatch):
    # An ffmpeg build without libx264 exits at once; its message must reach the user.
    fake = tmp_path / "bin" / "ffmpeg"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\necho \"Unknown encoder 'libx264'\" >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setattr(media, "_ffmpeg_exe", lambda: str(fake))
    out = tmp_path / "out"
    frames = synthetic_frames(50, 256, 256)  # more than a pipe buffer: ffmpeg is gone mid-way
    with pytest.raises(OutputError, match=r"out/bad\.mp4: ffmpeg failed .*Unknown encoder"):
        media.write_preview_mp4(out / "bad.mp4", frames, fps=24)
    assert list(out.iterdir()) == []
    with pytest.raises(ValueError, match="crf"):
        media.write_preview_mp4(out / "bad.mp4", frames, fps=24, crf=99)


# --------------------------------------------------------------------------- contact sheet

SOLIDS = [(200, 30, 30), (30, 200, 30), (30, 30, 200), (220, 220, 40), (40, 220, 220)]


def solid_images(n: int, height: int = 90, width: int = 160) -> list[np.ndarray]:
    return [np.full((height, width, 3), SOLIDS[i % len(SOLIDS)], np.uint8) for i in range(n)]


@pytest.mark.parametrize(("n", "columns", "grid"), [(1, None, (1, 1)), (5, None, (3, 2)),
                                                    (9, None, (3, 3)), (7, 2, (2, 4))])  # fmt: skip
def test_contact_sheet_grid_size(n, columns, grid):
    images = solid_images(n)
    sheet = media.contact_sheet(images, [media.frame_caption(i, 24) for i in range(n)], columns)
    layout = media.sheet_layout(n, (90, 160), columns)
    assert (layout.columns, layout.rows) == grid
    assert sheet.shape == (layout.height, layout.width, 3) and sheet.dtype == np.uint8
    gap, cell_h = media.GAP, layout.thumb_height + layout.caption_height
    assert layout.width == grid[0] * 160 + (grid[0] + 1) * gap
    assert layout.height == gap + grid[1] * (cell_h + gap)
    for i in range(n):  # each thumbnail sits in its cell, in reading order
        y, x = layout.thumb_origin(i)
        centre = sheet[y + layout.thumb_height // 2, x + layout.thumb_width // 2]
        np.testing.assert_array_equal(centre, SOLIDS[i % len(SOLIDS)])
    if n % grid[0]:  # unused cells stay background
        y, x = layout.thumb_origin(n)
        np.testing.assert_array_equal(sheet[y + 10, x + 10], media.BACKGROUND)


def test_contact_sheet_captions_and_title_are_drawn():
    images = solid_images(4)
    captions = [media.frame_caption(i * 11, 24) for i in range(3)] + [""]
    assert captions[1] == "0012  t=0.46 s"
    sheet = media.contact_sheet(images, captions, title="happy-01 / happiness").astype(int)
    layout = media.sheet_layout(4, (90, 160), has_title=True)
    assert layout.title_height > 0

    def strip(index: int) -> np.ndarray:
        y, x = layout.caption_origin(index)
        return sheet[y : y + layout.caption_height, x : x + layout.thumb_width]

    background = np.array(media.BACKGROUND)
    for i in range(3):
        ink = np.abs(strip(i) - background).sum(axis=-1) > 100
        assert ink.sum() > 40, f"caption {i} is not visible"
        rows = np.flatnonzero(ink.any(axis=1))
        assert rows.max() - rows.min() + 1 >= 9  # digits at a size one can read
    assert np.all(strip(3) == background)  # an empty caption draws nothing
    title = sheet[media.GAP : media.GAP + layout.title_height - media.GAP, : layout.width]
    assert (np.abs(title - background).sum(axis=-1) > 100).sum() > 40


def test_contact_sheet_respects_max_width_and_mixed_sizes():
    images = solid_images(8, 480, 640) + [np.full((300, 100, 3), 250, np.uint8)]
    captions = [f"frame {i} with a caption far too long to fit under a thumbnail" for i in range(9)]
    sheet = media.contact_sheet(images, captions, columns=4, max_width=1024)
    layout = media.sheet_layout(9, (480, 640), columns=4, max_width=1024)
    assert sheet.shape[1] <= 1024 and layout.thumb_width < 640
    assert layout.thumb_height == round(480 * layout.thumb_width / 640)
    # The tall image is letterboxed: centred, background beside it.
    y, x = layout.thumb_origin(8)
    assert (sheet[y + layout.thumb_height // 2, x + layout.thumb_width // 2] == 250).all()
    np.testing.assert_array_equal(sheet[y + layout.thumb_height // 2, x + 2], media.BACKGROUND)
    with pytest.raises(ValueError, match="captions"):
        media.contact_sheet(images, captions[:-1])


def test_write_contact_sheet_is_a_jpg_with_no_leftovers(tmp_path):
    path = tmp_path / "sheet.jpg"
    images = solid_images(6)
    media.write_contact_sheet(path, images, [media.frame_caption(i, 24) for i in range(6)],
                              title="job")  # fmt: skip
    with Image.open(io.BytesIO(path.read_bytes())) as jpg:
        assert jpg.format == "JPEG"
        layout = media.sheet_layout(6, (90, 160), has_title=True)
        assert jpg.size == (layout.width, layout.height)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sheet.jpg"]
