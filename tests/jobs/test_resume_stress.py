"""SIGKILL a real rendering subprocess at many random moments (start-up, rig build,
mid-render, mid-write), resuming each time: no file under a final name is
ever truncated, and the finished job equals an uninterrupted run byte for byte."""

from __future__ import annotations

import json
import random
import signal
import subprocess
import time
from pathlib import Path

from helpers import REPO, done_states, make_toy_asset, start_long_job
from PIL import Image

from pipeline.outputs import writers

FRAMES = 100
KILLS = 12
RENDER = {"frames": FRAMES, "size": "32x32", "spp": 4}


def assert_complete(job: Path) -> int:
    """Parse every file under a final name in the job folder; returns how many."""
    checked = 0
    for path in sorted(job.rglob("*")):
        if not path.is_file() or path.name.startswith("."):  # temporaries, the lock
            continue
        if path.suffix == ".jpg":
            with Image.open(path) as image:
                image.load()  # a truncated JPG raises here
        elif path.suffix == ".exr":
            assert writers.read_exr(path)["R"].shape == (32, 32), path
        elif path.suffix == ".json":
            json.loads(path.read_text())
        elif path.suffix == ".jsonl":
            assert all(json.loads(line) for line in path.read_text().splitlines())
        elif path.suffix == ".mp4":
            import imageio_ffmpeg

            assert imageio_ffmpeg.count_frames_and_secs(str(path))[0] > 0, path
        checked += 1
    return checked


def finished_files(job: Path) -> dict[str, bytes]:
    files = {
        str(p.relative_to(job)): p.read_bytes()
        for d in ("frames", "exr")
        for p in sorted((job / d).glob("toy.*"))
    }
    files["labels.jsonl"] = (job / "labels.jsonl").read_bytes()
    return files


def test_random_sigkills_never_leave_a_truncated_file_and_resume_exactly(tmp_path):
    rng = random.Random(13)
    asset = str(make_toy_asset(tmp_path / "asset"))
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    t0 = time.monotonic()
    _, process, reference = start_long_job(
        tmp_path / "a", {"asset": asset, "root": str(tmp_path / "a" / "out")}, 1, **RENDER
    )
    startup = time.monotonic() - t0  # a fresh process's seconds to its first frame
    assert process.wait(timeout=300) == 0, process.stderr.read()
    per_frame = (time.monotonic() - t0 - startup) / FRAMES  # an upper bound: previews too
    started = time.monotonic()
    args, process, job = start_long_job(
        tmp_path / "b", {"asset": asset, "root": str(tmp_path / "b" / "out")}, 0, **RENDER
    )
    kills, mid_frame, checked, at = 0, 0, 0, []
    while kills < KILLS:
        done_before = len(done_states(job))
        if kills % 2:
            # Right after a frame's state appears the next frame is being rendered or
            # written: kill within a frame's time of it.
            t0 = time.monotonic()
            while len(done_states(job)) == done_before:
                if process.poll() is not None or time.monotonic() - t0 > 60:
                    break
                time.sleep(0.005)
            time.sleep(rng.uniform(0.0, per_frame))
            mid_frame += 1
        else:  # anywhere from interpreter start-up to some 10 frames in
            time.sleep(rng.uniform(0.1, startup + 10 * per_frame))
        if process.poll() is not None:
            break  # the job finished before this kill: the remaining ones are moot
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
        kills += 1
        at.append(len(done_states(job)) - done_before)
        checked += assert_complete(job)
        process = subprocess.Popen(args, cwd=REPO, stderr=subprocess.DEVNULL)
    assert process.wait(timeout=300) == 0
    assert kills >= 10, f"only {kills} kills before the job finished"
    leftovers = [p.name for p in job.rglob(".*") if p.name != ".lock"]
    assert leftovers == []
    assert_complete(job)
    assert finished_files(job) == finished_files(reference)
    assert (job / "preview.mp4").is_file() and (job / "contact_sheet.jpg").is_file()
    print(f"{kills} kills ({mid_frame} just after a frame; frames done per killed run {at}), "
          f"{checked} files parsed, 0 truncated, {time.monotonic() - started:.0f} s")  # fmt: skip
