"""Shared file helpers: atomic writes, path containment, locks, bounded text reads."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from pipeline import files
from pipeline.errors import OutputError


def test_inside_refuses_escape(tmp_path):
    assert files.inside(tmp_path, "job", "a.jpg") == (tmp_path / "job" / "a.jpg").resolve()
    with pytest.raises(OutputError, match="outside the output folder"):
        files.inside(tmp_path, "..", "elsewhere")


def test_failed_write_leaves_old_file_and_no_temp(tmp_path):
    path = tmp_path / "x.json"
    files.write_json(path, {"a": 1})

    def broken(tmp):
        tmp.write_bytes(b"partial")
        raise OSError(28, "No space left on device")

    with pytest.raises(OutputError) as caught:
        files.atomic_write(path, broken)
    assert str(caught.value) == f"{path}: cannot write: no space left on device"
    assert path.read_text().strip().startswith("{") and len(list(tmp_path.iterdir())) == 1


OPENEXR_FULL = 'Failed to write pixel data to image file "/o/.a.x1.exr". No space left on device.'
"""OpenEXR's words for a full disk, naming the temporary file."""


@pytest.mark.parametrize(
    ("error", "reason"),
    [
        (OSError(errno.EDQUOT, "Disk quota exceeded"),
         "no space left on device (disk quota exceeded)"),
        (RuntimeError(OPENEXR_FULL), "no space left on device"),
        (PermissionError(errno.EACCES, "Permission denied"), "Permission denied"),
        (RuntimeError("an encoder bug"), None),
        (OutputError("/o/a.mp4: ffmpeg failed"), None),
        (KeyboardInterrupt(), None),
    ],
)  # fmt: skip
def test_write_failure_words_a_full_disk_alike_whoever_raised_it(error, reason):
    failure = files.write_failure(Path("/o/a.exr"), error)
    assert (failure and str(failure)) == (reason and f"/o/a.exr: cannot write: {reason}")


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_atomic_write_gives_the_mode_open_gives_under_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        files.write_json(tmp_path / "state" / "0001.json", {"frame": 1})
        with open(tmp_path / "plain", "w"):
            pass
    finally:
        os.umask(old)
    mode = (tmp_path / "state" / "0001.json").stat().st_mode & 0o777
    assert mode == (tmp_path / "plain").stat().st_mode & 0o777 == 0o666 & ~umask


def test_a_lock_file_that_cannot_be_made_is_an_output_error(tmp_path):
    (tmp_path / "job").write_bytes(b"")  # a file where the job folder should be
    with pytest.raises(OutputError, match=r"job/\.lock: cannot write: File exists$"):
        with files.job_lock(tmp_path / "job"):
            pass


def test_job_lock_refuses_second_holder(tmp_path):
    with files.job_lock(tmp_path):
        with pytest.raises(OutputError, match="another run-pipeline process"):
            with files.job_lock(tmp_path):
                pass
    with files.job_lock(tmp_path):  # released again
        pass


def test_shared_lock_admits_shared_holders_and_refuses_exclusive(tmp_path):
    path = tmp_path / "sub" / ".lock"
    with files.locked(path, "busy", shared=True), files.locked(path, "busy", shared=True):
        with pytest.raises(OutputError, match="^busy$"):
            with files.locked(path, "busy"):
                pass


def test_remove_stale_temporaries_keeps_the_lock(tmp_path):
    (tmp_path / "frames").mkdir()
    stale = [tmp_path / ".manifest.abc.json", tmp_path / "frames" / ".a.0001.x.jpg"]
    for path in [*stale, tmp_path / ".lock", tmp_path / "frames" / "a.0001.jpg"]:
        path.write_bytes(b"")
    assert sorted(files.remove_stale_temporaries(tmp_path)) == sorted(stale)
    assert (tmp_path / ".lock").is_file() and (tmp_path / "frames" / "a.0001.jpg").is_file()


def test_read_state_is_none_for_absent_or_broken_records(tmp_path):
    assert files.read_state(tmp_path / "absent.json") is None
    (tmp_path / "broken.json").write_text("{")
    assert files.read_state(tmp_path / "broken.json") is None


@pytest.mark.parametrize(
    ("content", "problem", "line", "col"),
    [
        (b"a: 1\nb: \xff\n", "not UTF-8", 2, 4),
        (b"a: 1\n\n  \x00", "NUL", 3, 3),
        (b"x" * 11, "too large", 1, 1),
    ],
)
def test_read_text_bounded_locates_what_it_refuses(tmp_path, content, problem, line, col):
    path = tmp_path / "f.txt"
    path.write_bytes(content)
    with pytest.raises(files.UnreadableText) as caught:
        files.read_text_bounded(path, 10)
    assert (caught.value.problem, caught.value.line, caught.value.col) == (problem, line, col)
    if problem == "not UTF-8":
        assert caught.value.byte == 0xFF


def test_read_text_bounded_drops_a_byte_order_mark_and_refuses_odd_files(tmp_path):
    path = tmp_path / "f.txt"
    path.write_bytes("\ufeffé\n".encode())
    assert files.read_text_bounded(path, 10) == "é\n"
    with pytest.raises(files.UnreadableText) as caught:
        files.read_text_bounded(tmp_path / "absent", 10)
    assert caught.value.problem == "missing"
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(files.UnreadableText) as caught:
        files.read_text_bounded(fifo, 10)
    assert (caught.value.problem, caught.value.reason) == ("unreadable", "not a regular file")
