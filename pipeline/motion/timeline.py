"""Keyframes -> per-frame contraction factors ``(T, K)``.

Frame ``i`` (0-based) is at time ``i / fps`` seconds. Between two keys the
channel value blends from the earlier key ``A`` to the later ``B`` with a weight
``w = curve(f)``, ``f`` the fraction of the segment elapsed: ``(1 - w) A + w B``.
The curve is the one named on the earlier key (``curve: quadratic``). Before the
first key and after the last, values hold. A channel a key does not mention is 0
there (a key is a whole pose).

Curves (seed eqs. 1.1-1.3 and common additions), each maps [0, 1] onto [0, 1]:
``linear`` w = f (eq. 1.1/1.2), ``quadratic`` w = f^2 (eq. 1.3), ``smoothstep``
w = 3f^2 - 2f^3, ``step`` w = 0 until the next key, ``cubic`` monotone cubic
Hermite through the neighbouring keys (Fritsch-Carlson slopes, so no overshoot).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from pipeline.motion.records import Keyframe


def linear(f: np.ndarray) -> np.ndarray:
    """Seed eq. 1.1/1.2: constant rate."""
    return f


def quadratic(f: np.ndarray) -> np.ndarray:
    """Seed eq. 1.3: ``(1 - f^2) A + f^2 B``, slow start, accelerating."""
    return f * f


def smoothstep(f: np.ndarray) -> np.ndarray:
    """Ease in and out, zero slope at both keys."""
    return f * f * (3.0 - 2.0 * f)


def step(f: np.ndarray) -> np.ndarray:
    """Hold the earlier key's value for the whole segment."""
    return np.zeros_like(f)


CURVES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "linear": linear,
    "quadratic": quadratic,
    "smoothstep": smoothstep,
    "step": step,
}
"""Segment curves by the name used in YAML; ``cubic`` is handled per channel."""


def envelope(
    times: np.ndarray,
    onset: float,
    apex_start: float,
    apex_end: float,
    offset: float,
    peak: float,
    curve: str = "linear",
) -> np.ndarray:
    """FACS onset-apex-offset envelope at ``times (T,)`` seconds: 0 before ``onset``,
    ``curve`` up to ``peak`` at ``apex_start``, ``peak`` until ``apex_end``, ``curve``
    down to 0 at ``offset``. Returns ``(T,) float64``."""
    shape = CURVES[curve]
    rise = np.clip((times - onset) / max(apex_start - onset, 1e-12), 0.0, 1.0)
    fall = np.clip((offset - times) / max(offset - apex_end, 1e-12), 0.0, 1.0)
    up = np.where(times >= apex_start, 1.0, shape(rise))
    down = np.where(times <= apex_end, 1.0, shape(fall))
    inside = (times >= onset) & (times <= offset)
    return np.where(inside, peak * np.minimum(up, down), 0.0)


def frame_times(n_frames: int, fps: float) -> np.ndarray:
    """Times of frames 0..n_frames-1 in seconds: ``(T,) float64``."""
    return np.arange(n_frames, dtype=np.float64) / fps


def _monotone_slopes(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson slopes at each key, so the Hermite spline never overshoots."""
    n = len(times)
    slopes = np.zeros(n)
    if n < 2:
        return slopes
    secants = np.diff(values) / np.diff(times)
    for i in range(1, n - 1):
        left, right = secants[i - 1], secants[i]
        if left * right > 0:
            h0, h1 = times[i] - times[i - 1], times[i + 1] - times[i]
            w0, w1 = 2 * h1 + h0, h1 + 2 * h0
            slopes[i] = (w0 + w1) / (w0 / left + w1 / right)
    # Ends keep zero slope: an expression settles into its first and last key.
    return slopes


def channel_curve(
    times: np.ndarray, key_times: np.ndarray, key_values: np.ndarray, curves: Sequence[str]
) -> np.ndarray:
    """Evaluate one channel at ``times``.

    Parameters
    ----------
    times : (T,) float64
        Seconds.
    key_times : (N,) float64
        Strictly increasing key times, seconds.
    key_values : (N,) float64
        The channel at each key.
    curves : (N,) str
        Curve of the segment leaving each key (the last is unused).

    Returns
    -------
    (T,) float64
    """
    out = np.empty_like(times)
    segment = np.clip(np.searchsorted(key_times, times, side="right") - 1, 0, len(key_times) - 1)
    slopes = None
    for i, t in enumerate(times):
        k = segment[i]
        if t <= key_times[0]:
            out[i] = key_values[0]
            continue
        if k >= len(key_times) - 1:
            out[i] = key_values[-1]
            continue
        t0, t1 = key_times[k], key_times[k + 1]
        a, b = key_values[k], key_values[k + 1]
        f = np.array((t - t0) / (t1 - t0))
        if curves[k] == "cubic":
            if slopes is None:
                slopes = _monotone_slopes(key_times, key_values)
            h = t1 - t0
            h00, h10 = 2 * f**3 - 3 * f**2 + 1, f**3 - 2 * f**2 + f
            h01, h11 = -2 * f**3 + 3 * f**2, f**3 - f**2
            out[i] = h00 * a + h10 * h * slopes[k] + h01 * b + h11 * h * slopes[k + 1]
        else:
            w = CURVES[curves[k]](f)
            out[i] = (1.0 - w) * a + w * b
    return out


def sample(
    key_times: np.ndarray, key_values: np.ndarray, curves: Sequence[str], times: np.ndarray
) -> np.ndarray:
    """Evaluate several tracks that share keys.

    Parameters
    ----------
    key_times : (N,) float64
        Strictly increasing, seconds.
    key_values : (N, C) float64
        Track values at each key.
    curves : (N,) str
        Curve of the segment leaving each key.
    times : (T,) float64
        Seconds.

    Returns
    -------
    (T, C) float64
    """
    out = np.zeros((len(times), key_values.shape[1]), np.float64)
    for j in range(key_values.shape[1]):
        out[:, j] = channel_curve(times, key_times, key_values[:, j], curves)
    return out


def key_weights(key_times: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each time, the index of the key it is closest to in time (``(T,) int``) and
    the linear fraction of its segment elapsed (``(T,) float64``); used for labels."""
    segment = np.clip(np.searchsorted(key_times, times, side="right") - 1, 0, len(key_times) - 1)
    nxt = np.minimum(segment + 1, len(key_times) - 1)
    span = np.where(nxt > segment, key_times[nxt] - key_times[segment], 1.0)
    fraction = np.clip((times - key_times[segment]) / span, 0.0, 1.0)
    nearest = np.where(fraction >= 0.5, nxt, segment)
    return nearest, fraction


def factors(
    keyframes: Sequence[Keyframe], channel_names: Sequence[str], n_frames: int, fps: float
) -> np.ndarray:
    """Per-frame direct channel values (``pose.channels``) from the keyframes.

    Returns
    -------
    (T, K) float32
        ``T = n_frames``, ``K = len(channel_names)``, values in [0, 1].
    """
    key_times = np.array([k.time for k in keyframes], np.float64)
    values = np.array(
        [[k.pose.channels.get(name, 0.0) for name in channel_names] for k in keyframes], np.float64
    ).reshape(len(keyframes), len(channel_names))
    out = sample(key_times, values, [k.curve for k in keyframes], frame_times(n_frames, fps))
    return np.clip(out, 0.0, 1.0).astype(np.float32)
