"""File helpers shared by every room: atomic writes, path containment, locks, bounded reads.

Every file is written to a temporary name in its folder and renamed into place, so a
killed job never leaves a half-written file behind.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import secrets
import stat
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import BusyError, OutputError

LOCK_NAME = ".lock"
"""The job folder's lock file (kept by ``remove_stale_temporaries``)."""


def inside(root: Path, *parts: str) -> Path:
    """``root/parts...``, refusing anything that would resolve outside ``root``."""
    root = Path(root).resolve()
    path = root.joinpath(*parts).resolve()
    if not path.is_relative_to(root):
        raise OutputError(f"{path}: refusing to write outside the output folder {root}")
    return path


NO_SPACE_ERRNOS = {errno.ENOSPC: "", errno.EDQUOT: " (disk quota exceeded)"}
"""Errnos of a full disk or quota, and what ``write_failure`` adds to its reason."""

NO_SPACE_TEXTS = ("No space left on device", "Disk quota exceeded")
"""How libc's ``strerror`` words those errnos inside other tools' messages (OpenEXR
raises ``RuntimeError``, ffmpeg logs), which carry no errno."""


def says_no_space(text: str) -> bool:
    """Whether an error message of OpenEXR or ffmpeg reports a full disk or quota."""
    return any(words.lower() in text.lower() for words in NO_SPACE_TEXTS)


def write_failure(path: Path, error: BaseException) -> OutputError | None:
    """The one-line ``OutputError`` for ``error`` raised while writing ``path``, or None
    when ``error`` is no write failure (a bug, Ctrl-C, or already an ``OutputError``).

    A full disk reads ``<path>: cannot write: no space left on device``, whichever
    library raised it; another ``OSError`` gives its ``strerror``.
    """
    if isinstance(error, OSError) and error.errno in NO_SPACE_ERRNOS:
        reason = "no space left on device" + NO_SPACE_ERRNOS[error.errno]
    elif isinstance(error, OSError):
        reason = error.strerror or str(error)
    elif isinstance(error, RuntimeError) and says_no_space(str(error)):
        reason = "no space left on device"
    else:
        return None
    return OutputError(f"{path}: cannot write: {reason}")


def _new_temporary(path: Path) -> Path:
    """A new empty file ``.<stem>.<random><suffix>`` beside ``path``.

    Made by ``os.open`` with mode 0o666, as ``open()`` makes files, so the kernel applies
    the umask (or the folder's default ACL); ``tempfile.mkstemp`` would make it 0o600
    and the rename would keep that.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC
    for _ in range(100):
        tmp = path.with_name(f".{path.stem}.{secrets.token_hex(4)}{path.suffix}")
        try:
            os.close(os.open(tmp, flags, 0o666))
        except FileExistsError:
            continue
        return tmp
    raise FileExistsError(errno.EEXIST, "no unused temporary name", str(path.parent))


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Run ``write(tmp)`` on a temporary file beside ``path``, then rename it into place.

    The file gets the mode ``open()`` would give it (0o666 less the umask). Raises
    ``write_failure``'s ``OutputError`` on a full disk or another OS error; the
    temporary file is removed and an existing ``path`` is left untouched.
    """
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _new_temporary(path)
        write(tmp)
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        failure = write_failure(path, exc)
        if failure is None:
            raise
        raise failure from None


def remove_stale_temporaries(job_dir: Path) -> list[Path]:
    """Delete the temporary files a killed run left behind (``atomic_write`` names them
    ``.<stem>.<random><suffix>`` beside their target); call with the job lock held."""
    removed = []
    for folder in (
        [job_dir, *(p for p in job_dir.iterdir() if p.is_dir())] if job_dir.is_dir() else []
    ):
        for path in folder.glob(".*"):
            if path.is_file() and path.name != LOCK_NAME:
                path.unlink(missing_ok=True)
                removed.append(path)
    return removed


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    atomic_write(path, lambda tmp: tmp.write_bytes(data))


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as indented JSON with sorted keys, atomically."""
    write_bytes(path, (json.dumps(data, indent=2, sort_keys=True) + "\n").encode())


def read_state(path: Path) -> dict[str, Any] | None:
    """A JSON record, or None if absent or unreadable (then the frame reruns)."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


@contextlib.contextmanager
def locked(path: Path, busy: str, shared: bool = False) -> Iterator[None]:
    """Hold an ``flock`` on ``path`` (exclusive, or shared) without waiting.

    Raises ``BusyError(busy)`` when another process holds a conflicting lock, and
    ``write_failure``'s when the lock file cannot be made.
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(path, "w")  # closed by the with below
    except OSError as exc:
        raise write_failure(path, exc) from None
    with handle:
        try:
            fcntl.flock(handle, (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BusyError(busy) from None
        yield


def job_lock(job_dir: Path) -> contextlib.AbstractContextManager[None]:
    """Hold an exclusive lock on the job folder; a second process is refused."""
    return locked(
        job_dir / LOCK_NAME, f"{job_dir}: another run-pipeline process is writing this job"
    )


@dataclass(eq=False)
class UnreadableText(Exception):
    """Why ``read_text_bounded`` refused a file; callers word the message.

    ``problem`` is ``missing``, ``unreadable``, ``too large``, ``not UTF-8`` or ``NUL``;
    ``reason`` the OS or decoder's words; ``line`` and ``col`` (1-based) locate a bad
    byte or a NUL; ``byte`` is the first byte that is not UTF-8.
    """

    problem: str
    reason: str = ""
    line: int = 1
    col: int = 1
    byte: int = 0


def line_col(text: str, index: int) -> tuple[int, int]:
    """1-based ``(line, column)`` of character ``index`` in ``text``."""
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1


def read_text_bounded(path: Path, limit: int) -> str:
    """A regular file's text: at most ``limit`` bytes of UTF-8 (a leading byte-order mark
    dropped) without NUL bytes; raises ``UnreadableText`` otherwise."""
    try:
        if not stat.S_ISREG(path.stat().st_mode):  # a FIFO or a device would block or never end
            raise OSError(0, "not a regular file")
        with path.open("rb") as stream:
            raw = stream.read(limit + 1)
    except FileNotFoundError as exc:
        raise UnreadableText("missing", exc.strerror or str(exc)) from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        raise UnreadableText("unreadable", getattr(exc, "strerror", None) or str(exc)) from None
    if len(raw) > limit:
        raise UnreadableText("too large")
    try:
        # utf-8-sig: files saved by Windows tools often start with a byte-order mark.
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line, col = line_col(raw.decode("latin-1"), exc.start)
        raise UnreadableText("not UTF-8", exc.reason, line, col, raw[exc.start]) from None
    if "\0" in text:
        line, col = line_col(text, text.index("\0"))
        raise UnreadableText("NUL", "", line, col)
    return text
