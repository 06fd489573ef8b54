"""Expression sources from other tools -> ``AUTrack``: the importer a file's suffix (and a
CSV's header) selects, and a cache so that each file is parsed once.

Formats (one module each)::

    expression: {from: poses/smile.facs}                      # FACSHuman pose, facshuman
    expression: {from: clips/blink.fani, clip_seconds: 2.0}   # FACSHuman animation
    expression: {from: video_openface.csv, head_pose: true}   # OpenFace, openface
    expression: {from: take.csv, options: {head_pose: true}}  # Live Link Face, livelink
    expression: {from: scores.csv}                            # MediaPipe, mediapipe
    expression: {from: result.json}                           # MediaPipe

Nothing here knows the rig: the caller passes ``modelled`` (the AU numbers the rig can
show) and gets a warning for every key it had to drop, never an exception. Only a file
that cannot be read as its format at all raises ``TrackFileError`` (a ``ValueError``) as
``path:line: reason``; ``AUTrack`` and ``TrackFileError`` live in ``pipeline.motion.tracks``."""

from __future__ import annotations

import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pipeline.motion import arkit
from pipeline.motion.facshuman import load_facs, load_fani
from pipeline.motion.livelink import load_live_link_csv
from pipeline.motion.mediapipe import load_mediapipe_csv, load_mediapipe_json
from pipeline.motion.openface import load_openface_csv
from pipeline.motion.trackfile import header_names, no_options
from pipeline.motion.tracks import AUTrack, TrackFileError

_LIVE_LINK_OPTIONS = ("head_pose", "full_angle_deg", "source_fps")


def load_csv(path: str | Path, **options: Any) -> AUTrack:
    """A ``.csv`` by its header: Live Link Face (``Timecode`` and ``BlendShapeCount``),
    MediaPipe (ARKit blendshape names) or OpenFace (``load_openface_csv``).

    Options of another format's importer raise ``ValueError`` (e.g. ``scale`` given
    for a Live Link Face file)."""
    path = Path(path)
    try:
        if not stat.S_ISREG(path.stat().st_mode):  # a FIFO would block the peek below
            raise OSError(0, "not a regular file")
        with path.open("rb") as stream:
            head = stream.read(1 << 16).decode("utf-8-sig", errors="replace")
    except (OSError, ValueError):
        return load_openface_csv(path, **options)  # it reports why the file cannot be read
    columns = set(header_names(path, head))
    modelled = options.pop("modelled", None)
    if "timecode" in columns and "blendshapecount" in columns:
        live_link = {k: v for k, v in options.items() if k in _LIVE_LINK_OPTIONS}
        no_options("a Live Link Face CSV", {k: v for k, v in options.items() if k not in live_link})
        return load_live_link_csv(path, modelled=modelled, **live_link)
    if columns & set(arkit.ARKIT_BY_LOWER):
        no_options("a MediaPipe CSV", {k: v for k, v in options.items() if k != "source_fps"})
        return load_mediapipe_csv(path, modelled=modelled, source_fps=options.get("source_fps"))
    no_options("an OpenFace CSV", {k: v for k, v in options.items() if k == "source_fps"})
    return load_openface_csv(path, modelled=modelled, **options)


IMPORTERS: dict[str, Callable[..., AUTrack]] = {
    ".facs": load_facs,
    ".fani": load_fani,
    ".csv": load_csv,
    ".json": load_mediapipe_json,
}
"""Importer by file suffix; adding a format means adding one entry."""


def load_track(path: str | Path, **options: Any) -> AUTrack:
    """Read ``path`` with the importer its suffix selects in ``IMPORTERS``.

    Parameters
    ----------
    path : str or Path
        A ``.facs``, ``.fani``, ``.csv`` or ``.json`` file.
    **options
        Passed to the importer (``clip_seconds`` is required for ``.fani``).

    Returns
    -------
    AUTrack
        The same (immutable) object again while the file's size and modification time
        stay the same: the config check and the run each read the source, and an
        OpenFace CSV of an hour's video takes a minute to parse.
    """
    path = Path(path)
    importer = IMPORTERS.get(path.suffix.lower())
    if importer is None:
        known = ", ".join(sorted(IMPORTERS))
        raise TrackFileError(f"{path}:1: unknown expression source format (known: {known})")
    try:
        stat_ = path.stat()
        key = (str(path.resolve()), stat_.st_size, stat_.st_mtime_ns, repr(sorted(options.items())))
    except (OSError, ValueError, RuntimeError):
        return importer(path, **options)  # the importer reports why it cannot read it
    if key not in _TRACKS:
        _TRACKS.clear()  # one source a job: keep only the latest
        _TRACKS[key] = importer(path, **options)
    return _TRACKS[key]


_TRACKS: dict[tuple, AUTrack] = {}
