"""``AUTrack``, AU intensities over time, and its resampling to frame times.

An importer (``pipeline.motion.importers``) reads one file into an ``AUTrack``: ``times
(N,)`` seconds, AU ``keys (A,)`` and ``values (N, A)`` intensities in [0, 1], plus the
warnings it collected. ``resample`` turns a track into per-frame AU values ``(T, A)`` at
the frame times from ``timeline.frame_times``. A file that cannot be read as its format
at all raises ``TrackFileError`` as ``path:line: reason``.

AU keys
    ``"12"`` bilateral, ``"L12"`` / ``"R12"`` one side (the subject's left/right,
    +X / -X in head space, see ``conventions.py``), head and gaze AUs ``"51"`` ...
    ``"64"``. A bilateral key and a sided key of one AU are kept apart; the consumer
    decides how they combine. Keys are ordered by AU number, then ``""``, ``L``, ``R``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from pipeline.errors import MimikaError

AU_NUMBERS = range(1, 65)
"""AU numbers an importer accepts when the caller gives no ``modelled`` set."""

_SIDE_ORDER = {"": 0, "L": 1, "R": 2}
_KEY = re.compile(r"^(?P<side>[LR]?)(?P<number>[1-9][0-9]?)$")


class TrackFileError(MimikaError, ValueError):
    """A source file cannot be parsed; the message starts with ``path:line:``."""

    exit_code = 2


@dataclass(frozen=True)
class AUTrack:
    """AU intensities over time, as read from one source file.

    Parameters
    ----------
    times : (N,) float64
        Seconds from the start of the source, non-decreasing, N >= 1. A time may
        appear twice in a row: that is a step, the first row is the value just
        before that time and the second the value from that time on.
    keys : (A,) str
        Normalised AU keys (``"12"``, ``"L12"``, ``"R12"``, ``"51"``), no repeats.
    values : (N, A) float32
        Intensities in [0, 1]; linear in time between consecutive rows.
    warnings : tuple of str
        Everything the importer dropped, merged, guessed or clipped, one line each.
    source : str
        Format and path, for logs and the manifest.
    """

    times: np.ndarray
    keys: tuple[str, ...]
    values: np.ndarray
    warnings: tuple[str, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=np.float64)
        values = np.array(self.values, dtype=np.float32)
        keys = tuple(self.keys)
        if times.ndim != 1 or len(times) < 1:
            raise ValueError(f"AUTrack.times must be (N,) with N >= 1, got {times.shape}")
        if values.shape != (len(times), len(keys)):
            raise ValueError(
                f"AUTrack.values must be (N, A) = {(len(times), len(keys))}, got {values.shape}"
            )
        if not np.all(np.isfinite(times)):
            raise ValueError("AUTrack.times must be finite")
        steps = np.diff(times)
        if np.any(steps < 0):
            raise ValueError("AUTrack.times must be non-decreasing")
        # A step is two rows at one time; a third row there, or a step on the first
        # row (no "before" exists), would make resampling ambiguous.
        repeated = steps == 0
        if np.any(repeated[1:] & repeated[:-1]) or (len(repeated) > 0 and repeated[0]):
            raise ValueError("AUTrack.times may repeat a time once, and not at the start")
        if not np.all((values >= 0.0) & (values <= 1.0)):
            raise ValueError("AUTrack.values must lie in [0, 1]")
        for key in keys:
            parse_key(key)
        if len(set(keys)) != len(keys):
            raise ValueError(f"AUTrack.keys repeat: {keys}")
        values += np.float32(0.0)  # -0.0 (clipped tracker noise) prints as 0
        times.flags.writeable = False
        values.flags.writeable = False
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "keys", keys)
        object.__setattr__(self, "warnings", tuple(self.warnings))

    def column(self, key: str) -> np.ndarray:
        """The ``(N,) float32`` intensities of one key."""
        return self.values[:, self.keys.index(key)]


def au_key(number: int, side: str = "") -> str:
    """The normalised key of AU ``number`` on ``side`` (``""``, ``"L"`` or ``"R"``)."""
    key = f"{side}{int(number)}"
    parse_key(key)
    return key


def parse_key(key: str) -> tuple[int, str]:
    """``"L12"`` -> ``(12, "L")``; raises ``ValueError`` on anything not a normalised key."""
    match = _KEY.match(key)
    if match is None or int(match["number"]) not in AU_NUMBERS:
        raise ValueError(f"not an AU key: {key!r} (expected e.g. '12', 'L12', 'R12', '51')")
    return int(match["number"]), match["side"]


def key_order(key: str) -> tuple[int, int]:
    """Sort key of an AU key: its AU number, then ``""``, ``L``, ``R``."""
    number, side = parse_key(key)
    return number, _SIDE_ORDER[side]


def resample(track: AUTrack, frame_times: np.ndarray) -> np.ndarray:
    """Intensities at ``frame_times``, linear between track rows, ends held.

    At a step (a time listed twice) the value from that time on is taken.

    Parameters
    ----------
    track : AUTrack
        The source track.
    frame_times : (T,) float64
        Seconds, e.g. ``timeline.frame_times(n_frames, fps)``.

    Returns
    -------
    (T, A) float32
        ``A = len(track.keys)``, values in [0, 1].
    """
    query = np.asarray(frame_times, dtype=np.float64)
    if query.ndim != 1:
        raise ValueError(f"frame_times must be (T,), got {query.shape}")
    values = track.values.astype(np.float64)
    if len(track.times) == 1:
        return np.repeat(values, len(query), axis=0).astype(np.float32)
    times = track.times
    # side="right" picks the segment that starts at a step's second row, so a frame
    # exactly on a step sees the new value (np.interp leaves ties unspecified).
    upper = np.clip(np.searchsorted(times, query, side="right"), 1, len(times) - 1)
    lower = upper - 1
    span = times[upper] - times[lower]
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.where(span > 0, (query - times[lower]) / span, 1.0)
    fraction = np.clip(fraction, 0.0, 1.0)[:, None]
    out = values[lower] + fraction * (values[upper] - values[lower])
    return np.clip(out, 0.0, 1.0).astype(np.float32)
