"""What a job leaves on disk when the disk fills (exit 5, one line, nothing corrupt, a
re-run resumes) and the modes its files get (those of ``open()`` under the umask)."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from helpers import REPO, TOY_CONFIG, done_states, make_toy_asset, rng, write_config
from PIL import Image

from pipeline import errors, files
from pipeline.app import cli
from pipeline.errors import OutputError
from pipeline.outputs import media, writers
from pipeline.render import segmentation

FRAMES = 12


def toy_job(tmp_path: Path, root: Path, frames: int = FRAMES) -> Path:
    """A toy job of ``frames`` frames at 32x32 and 1 spp writing under ``root``."""
    text = TOY_CONFIG.format(asset=make_toy_asset(tmp_path / "asset"), root=root)
    text = text.replace("frames: 5", f"frames: {frames}").replace("spp: 4", "spp: 1")
    return write_config(tmp_path, text)


def run_job(path: Path, umask: int = 0o022) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pipeline.app.cli", str(path), "--quiet"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
        umask=umask,
    )


# --------------------------------------------------------------------------- fault injection


@pytest.fixture
def full_disk(monkeypatch, tmp_path) -> Callable[..., None]:
    """``fill(only=".")`` fills the disk: from then on each temporary file that
    ``atomic_write`` makes under ``tmp_path`` with a name starting with ``only`` is a link
    to ``/dev/full``, so every writer (Python, OpenEXR, the ffmpeg subprocess) gets the
    kernel's real ENOSPC."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    real_open = os.open
    prefix = "."

    def open_on_full_disk(path, flags, mode=0o777, *, dir_fd=None):
        name = os.fspath(path)
        exclusive = flags & os.O_CREAT and flags & os.O_EXCL
        if exclusive and name.startswith(str(tmp_path)) and Path(name).name.startswith(prefix):
            os.symlink("/dev/full", name)
            return real_open("/dev/full", os.O_WRONLY)
        return real_open(path, flags, mode, dir_fd=dir_fd)

    def fill(only: str = ".") -> None:
        nonlocal prefix
        prefix = only
        monkeypatch.setattr(os, "open", open_on_full_disk)

    return fill


def frames_srgb(n: int = 8) -> list[np.ndarray]:
    return [(rng(i).random((32, 32, 3)) * 255).astype(np.uint8) for i in range(n)]


def exr_layers(size: int = 32) -> dict[str, np.ndarray]:
    r = rng()
    depth = r.random((size, size)).astype(np.float32)
    rgba, albedo, normal = (r.random((size, size, n)) for n in (4, 3, 3))
    return writers.exr_channels(rgba, albedo, normal, depth, half=True)


WRITERS: dict[str, tuple[str, Callable[[Path], None]]] = {
    "jpg": ("frames/toy.0001.jpg", lambda p: writers.write_jpg(p, rng().random((32, 32, 3)))),
    "exr": ("exr/toy.0001.exr", lambda p: writers.write_exr(p, exr_layers())),
    # Smaller than OpenEXR's write buffer: writing to a path, it lost this error.
    "exr-small": ("exr/toy.0001.exr", lambda p: writers.write_exr(p, exr_layers(4))),
    "png": (
        "segmentation/faces.000001.png",
        lambda p: files.write_bytes(p, segmentation.png_bytes(np.ones((32, 32), np.uint8))),
    ),
    "state": ("state/0001.json", lambda p: files.write_json(p, {"frame": 1})),
    "labels": ("labels.jsonl", lambda p: files.write_bytes(p, b'{"frame": 1}\n')),
    "manifest": ("manifest.json", lambda p: files.write_json(p, {"job": "toy"})),
    "ply": (
        "meshes/toy.0001.ply",
        lambda p: writers.write_ply(p, rng().random((3, 3)), [[0, 1, 2]]),
    ),
    "mp4": ("preview.mp4", lambda p: media.write_preview_mp4(p, frames_srgb(), fps=24)),
    "sheet": (
        "contact_sheet.jpg",
        lambda p: media.write_contact_sheet(p, frames_srgb(4), ["a", "b", "c", "d"]),
    ),
}


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_every_writer_on_a_full_disk_raises_one_line_naming_the_file(tmp_path, full_disk, kind):
    name, write = WRITERS[kind]
    path = tmp_path / "toy" / name
    write(path)  # an earlier run's good file
    before = path.read_bytes()
    full_disk()
    with pytest.raises(OutputError) as caught:
        write(path)
    assert str(caught.value) == f"{path}: cannot write: no space left on device"
    assert errors.exit_code(caught.value) == 5
    assert path.read_bytes() == before  # untouched, and no temporary left beside it
    assert [p.name for p in path.parent.iterdir()] == [path.name]


@pytest.fixture
def path_only_openexr(monkeypatch) -> None:
    """OpenEXR as versions before stream support: ``File.write`` takes only a path."""
    import OpenEXR

    real_write = OpenEXR.File.write

    def write(exr, target):
        if not isinstance(target, str):
            raise TypeError("write(): incompatible function arguments")
        return real_write(exr, target)

    monkeypatch.setattr(OpenEXR.File, "write", write)


@pytest.mark.parametrize("size", [4, 32])
def test_an_openexr_that_writes_only_to_paths_still_reports_a_full_disk(
    tmp_path, full_disk, path_only_openexr, size
):
    path = tmp_path / "exr" / "toy.0001.exr"
    writers.write_exr(path, exr_layers(size))
    assert writers.read_exr(path)["R"].shape == (size, size)
    full_disk()
    with pytest.raises(OutputError, match=re.escape(f"{path}: cannot write: ")):
        writers.write_exr(tmp_path / "exr" / "toy.0001.exr", exr_layers(size))
    assert [p.name for p in path.parent.iterdir()] == [path.name]


def test_background_writer_raises_a_full_disk_in_the_caller(tmp_path, full_disk):
    full_disk()
    path = tmp_path / "exr" / "toy.0001.exr"
    writer = writers.BackgroundWriter(depth=2)
    writer.submit(lambda: writers.write_exr(path, exr_layers()))
    with pytest.raises(OutputError, match=re.escape(f"{path}: cannot write: no space left")):
        writer.close()
    assert list(path.parent.iterdir()) == []


def test_a_shard_that_fills_the_disk_finalizing_exits_5_not_as_a_busy_job(
    tmp_path, full_disk, capsys
):
    path = toy_job(tmp_path, tmp_path / "out", frames=2)
    full_disk(".preview.")  # the frames fit; the job-wide preview does not
    assert cli.main([str(path), "--quiet", "--shard", "1/1"]) == 5
    err = capsys.readouterr().err
    assert "toy/preview.mp4: cannot write: no space left on device" in err
    assert "another shard" not in err


# --------------------------------------------------------------------------- a real small disk


@contextlib.contextmanager
def small_tmpfs(folder: Path, size: str) -> Iterator[None]:
    """A tmpfs of ``size`` mounted on ``folder``; skips the test where none can be made."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root and mount(8)")
    folder.mkdir(parents=True, exist_ok=True)
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def assert_readable(job: Path) -> None:
    """Every file under a final name parses; no temporary is left."""
    for path in job.rglob("*"):
        if path.is_dir() or path.name == files.LOCK_NAME:
            continue
        assert not path.name.startswith("."), f"temporary left behind: {path}"
        if path.suffix == ".jpg":
            with Image.open(path) as image:
                image.load()
        elif path.suffix == ".exr":
            assert writers.read_exr(path)["R"].shape == (32, 32), path
        elif path.suffix == ".json":
            json.loads(path.read_text())
        elif path.suffix == ".jsonl":
            assert all(json.loads(line) for line in path.read_text().splitlines()), path


def test_a_job_on_a_full_tmpfs_exits_5_with_one_line_and_resumes(tmp_path):
    root = tmp_path / "out"
    path = toy_job(tmp_path, root)
    job = root / "toy"
    with small_tmpfs(root, "128k"):
        failed = run_job(path)
        lines = failed.stderr.strip().splitlines()
        assert failed.returncode == 5, failed.stderr
        assert len(lines) == 1 and lines[0].endswith(": cannot write: no space left on device")
        named = Path(lines[0].removeprefix("run-pipeline: ").split(": ")[0])
        assert named.is_relative_to(job) and not named.name.startswith("."), named
        assert not named.exists()  # the file that did not fit is not there half-written
        assert_readable(job)
        done = len(done_states(job))
        assert done < FRAMES
        subprocess.run(["mount", "-o", "remount,size=8m", str(root)], check=True)
        resumed = run_job(path)
        assert resumed.returncode == 0, resumed.stderr
        assert f"skipped {done} already done" in resumed.stderr
        assert len(done_states(job)) == FRAMES and (job / "preview.mp4").is_file()
        assert_readable(job)


# --------------------------------------------------------------------------- permissions


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_every_file_of_a_job_has_the_mode_open_gives_under_the_umask(tmp_path, umask):
    root = tmp_path / "out"
    result = run_job(toy_job(tmp_path, root, frames=3), umask)
    assert result.returncode == 0, result.stderr
    job = root / "toy"
    modes = {p.relative_to(job).as_posix(): p.stat().st_mode & 0o777 for p in job.rglob("*")}
    kinds = {"frames/toy.0001.jpg", "exr/toy.0001.exr", "state/0001.json", "labels.jsonl",
             "manifest.json", "contact_sheet.jpg", "preview.mp4"}  # fmt: skip
    assert kinds <= set(modes)
    wanted = {name: 0o777 & ~umask if (job / name).is_dir() else 0o666 & ~umask for name in modes}
    assert modes == wanted
