"""Writers: atomic files, EXR layers that reopen with OpenEXR, sRGB JPG, path containment."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import rng

from pipeline.errors import OutputError
from pipeline.outputs import writers


def test_exr_round_trip_has_every_channel(tmp_path):
    r = rng()
    h, w = 6, 5
    rgba, albedo, normal = r.random((h, w, 4)), r.random((h, w, 3)), r.random((h, w, 3)) - 0.5
    depth = r.random((h, w)).astype(np.float32)
    depth[0, 0] = np.inf
    path = tmp_path / "f.exr"
    writers.write_exr(path, writers.exr_channels(rgba, albedo, normal, depth, half=True))
    back = writers.read_exr(path)
    assert set(back) == set(writers.EXR_LAYERS)
    assert back["R"].dtype == np.float16 and back["depth.Z"].dtype == np.float32
    np.testing.assert_allclose(back["G"], rgba[..., 1], atol=1e-3)
    np.testing.assert_array_equal(back["depth.Z"], depth)
    assert list(tmp_path.iterdir()) == [path]  # no temporary left behind


def test_srgb_transfer_endpoints_and_midpoint():
    out = writers.srgb_from_linear(np.array([0.0, 0.0031308, 0.21586, 1.0, 2.0]))
    np.testing.assert_array_equal(out, [0, 10, 128, 255, 255])


def test_display_transform_is_srgb_below_the_knee_and_rolls_highlights_off_smoothly():
    k = writers.HIGHLIGHT_KNEE
    below = np.linspace(0.0, k, 50)
    np.testing.assert_array_equal(
        writers.display_from_linear(below), writers.srgb_from_linear(below)
    )
    x = np.linspace(k, 4.0, 2000)
    out = writers.display_from_linear(x).astype(int)
    assert np.all(np.diff(out) >= 0)  # monotone
    assert out[x <= 1.7].max() < 254 and out[-1] == 255  # 1.7: the studio preset's skin
    # C1 at the knee: the slope just above it is the identity's 1 (a kinked curve such
    # as k + (x - k) / 2 would give 0.5), and it falls off toward 1 above.
    h = 1e-6
    slope = (writers.roll_off_highlights(k + h) - writers.roll_off_highlights(k)) / h
    assert abs(slope - 1.0) < 1e-4
    assert 0.99 < writers.roll_off_highlights(3.0) < 1.0


def test_jpg_is_deterministic():
    image = rng().random((16, 16, 3)).astype(np.float32)
    assert writers.jpg_bytes(image) == writers.jpg_bytes(image)


def test_background_writer_keeps_order_bounds_queue_and_reraises():
    import threading

    done, running = [], []
    gate = threading.Event()

    def job(i):
        def run():
            running.append(i)
            if i == 0:
                gate.wait(5)
            return i

        return run

    writer = writers.BackgroundWriter(depth=2, on_done=done.append)
    writer.submit(job(0))
    writer.submit(job(1))
    # The queue is full: a third submit must wait for job 0, which waits for the gate.
    timer = threading.Timer(0.2, gate.set)
    timer.start()
    writer.submit(job(2))
    assert gate.is_set() and done == [0]
    writer.close()
    assert done == [0, 1, 2] and running == [0, 1, 2]

    def fail():
        raise OutputError("disk full")

    writer = writers.BackgroundWriter(depth=2)
    writer.submit(fail)
    with pytest.raises(OutputError, match="disk full"):
        writer.close()
