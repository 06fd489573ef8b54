"""Expression stage: keyframed poses (AUs + direct channels) -> per-frame AU intensities
and contraction factors.

Takes the config's keyframes and the rig's channel names; gives an ``Expression``.
AU intensities are interpolated per AU along the timeline (so labels report what
the frame shows), then turned into channel factors through the FACS matrix:
``factors = clip(au_values (T, A) @ au_matrix (A, K) + direct (T, K), 0, 1)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pipeline.motion import facs, timeline, tracks
from pipeline.motion.records import Envelope, Keyframe


@dataclass(frozen=True)
class Expression:
    """Per-frame expression state.

    Attributes
    ----------
    au_keys : (A,) tuple of str
        Canonical AU keys used anywhere in the keyframes (``AU12``, ``L12``, ...).
    au_values : (T, A) float32
        AU intensities per frame, in [0, 1].
    factors : (T, K) float32
        Contraction factor of each rig channel per frame, in [0, 1].
    emotions : (T,) tuple of str
        Label of the key each frame is nearest to in time (``neutral`` if none).
    """

    au_keys: tuple[str, ...]
    au_values: np.ndarray
    factors: np.ndarray
    emotions: tuple[str, ...]

    @property
    def apex_frame(self) -> int:
        """0-based frame where the summed contraction peaks (first such frame)."""
        return int(np.argmax(self.factors.sum(axis=1)))


def evaluate(
    keyframes: Sequence[Keyframe],
    channel_names: Sequence[str],
    n_frames: int,
    fps: float,
    envelopes: Sequence[Envelope] = (),
) -> Expression:
    """Interpolate the keyframes at every frame, lay the AU envelopes over them (an AU
    takes the larger of its keyframed and enveloped value) and map AUs onto channels."""
    times = timeline.frame_times(n_frames, fps)
    key_times = np.array([k.time for k in keyframes], np.float64)
    curves = [k.curve for k in keyframes]
    used = {au for k in keyframes for au in k.pose.aus} | {e.au for e in envelopes}
    au_keys = tuple(sorted(used, key=au_order))
    key_aus = np.array(
        [[k.pose.aus.get(au, 0.0) for au in au_keys] for k in keyframes], np.float64
    ).reshape(len(keyframes), len(au_keys))
    au_values = timeline.sample(key_times, key_aus, curves, times)
    for e in envelopes:
        j = au_keys.index(e.au)
        shape = timeline.envelope(
            times, e.onset, e.apex_start, e.apex_end, e.offset, e.peak, e.curve
        )
        au_values[:, j] = np.maximum(au_values[:, j], shape)
    au_values = np.clip(au_values, 0.0, 1.0)
    matrix = facs.au_matrix([facs.parse_au(au) for au in au_keys], channel_names)
    direct = timeline.factors(keyframes, channel_names, n_frames, fps)
    factors = np.clip(au_values @ matrix + direct, 0.0, 1.0).astype(np.float32)
    nearest, _ = timeline.key_weights(key_times, times)
    emotions = tuple(keyframes[i].pose.emotion or "neutral" for i in nearest)
    return Expression(au_keys, au_values.astype(np.float32), factors, emotions)


def from_track(
    track: tracks.AUTrack, channel_names: Sequence[str], n_frames: int, fps: float, emotion: str
) -> Expression:
    """An imported AU track resampled to the job's frames, mapped like keyframed AUs."""
    times = timeline.frame_times(n_frames, fps)
    keep = [i for i, key in enumerate(track.keys) if _is_au(key)]
    au_keys = tuple(str(facs.parse_au(track.keys[i])) for i in keep)
    au_values = np.clip(tracks.resample(track, times)[:, keep], 0.0, 1.0).astype(np.float64)
    matrix = facs.au_matrix([facs.parse_au(au) for au in au_keys], channel_names)
    factors = np.clip(au_values @ matrix, 0.0, 1.0).astype(np.float32)
    return Expression(au_keys, au_values.astype(np.float32), factors, (emotion,) * n_frames)


def _is_au(key: str) -> bool:
    """Whether the catalogue knows ``key`` (importers also pass sides FACS does not allow)."""
    try:
        facs.parse_au(key)
    except ValueError:
        return False
    return True


def au_order(key: str) -> tuple[int, str]:
    """Sort key of an AU key such as ``"12"`` or ``"R12"``: AU number, then side."""
    parsed = facs.parse_au(key)
    return parsed.number, parsed.side or ""
