"""A face that lives: blinks, gaze shifts, head sway and breathing over any expression.

Takes an ``Expression`` and ``expression.life`` (``records.LifeConfig``); gives the same
expression with AU curves added, so the labels show them and the factors move the rig:
``AU' = clip(AU + life)``, ``factors' = clip(factors + (AU' - AU) @ au_matrix)``.
Every part is drawn from its own random stream, ``numpy.random.default_rng((seed,
part))``, as events in seconds and then sampled at the frame times: one seed gives the
same motion at any fps, and switching a part off leaves the others as they were.

Figures and where they come from:

==========  ===================================================================
blink       AU 45. Intervals log-normal, mean 60/17 s (spontaneous rate at rest
            17 +- 13 a minute: Bentivoglio et al. 1997, Mov. Disord. 12(6)
            1028-1034), at least ``BLINK_GAP`` apart. Duration 100-400 ms
            (Schiffman, Sensation and Perception, 2001), drawn uniformly; the lid
            closes in the first third and opens more slowly (the down-phase is
            the faster one: Evinger, Manning & Sibony 1991, IOVS 32(2) 387-400).
            One blink in ``PARTIAL_SHARE`` stops short of full closure.
gaze        AUs 61-64. Fixations last a log-normal time of mean ``FIXATION_S``;
            each shift goes to a new point within ``GAZE_RANGE_DEG`` of where the
            expression looks, taking 2.2 ms a degree + 21 ms (the saccade main
            sequence, Carpenter, Movements of the Eyes, 1988). Micro-saccades
            (Martinez-Conde, Macknik & Hubel 2004, Nat. Rev. Neurosci. 5
            229-240): about 1.5 a second, 0.1-1 degree, 25 ms each.
sway        AUs 51-56. Three sines per axis at 0.05-0.3 Hz with random phases,
            RMS ``SWAY_RMS_DEG`` (yaw, pitch, roll): a modelling choice, small
            enough to keep the face in its framing.
breathing   AU 26 (jaw) and AU 38 (nostrils). ``BREATHS_PER_MIN`` drawn in
            12-18 a minute (an adult at rest breathes 12-20 times a minute),
            inhaling for the first 40 % of a breath; at its deepest the jaw drops
            by ``BREATH_JAW`` of AU 26 and the alae flare by ``BREATH_NOSTRIL``
            of AU 38 (the alar nasalis contracts on each inhalation, more as
            breathing deepens), both in phase with the breath.
==========  ===================================================================

Head and gaze angles convert to AUs at ``pipeline.motion.channels``' angles (AU 51 at 1.0
turns the head 30 degrees, AU 61 the eyes 25).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pipeline.motion import channels, facs, timeline
from pipeline.motion.expression import Expression, au_order
from pipeline.motion.records import LifeConfig

BLINKS_PER_MIN = 17.0
BLINK_GAP = 0.4
"""Seconds between two blinks at least (end of one to start of the next)."""
BLINK_SECONDS = (0.1, 0.4)
PARTIAL_SHARE = 0.15
FIXATION_S = 1.8
GAZE_RANGE_DEG = (6.0, 4.0)
"""Largest shift of a fixation from the expression's own gaze: (sideways, vertical)."""
MICROSACCADES_PER_S = 1.5
MICROSACCADE_DEG = (0.1, 1.0)
MICROSACCADE_S = 0.025
SWAY_RMS_DEG = (1.2, 0.8, 0.6)
SWAY_HZ = (0.05, 0.3)
BREATHS_PER_MIN = (12.0, 18.0)
BREATH_JAW = 0.06
"""AU 26 at the deepest point of a breath (the jaw opens 3 % of its range)."""
BREATH_NOSTRIL = 0.4
"""AU 38 at the deepest point of a breath: the nostril wings widen by about 1.4 mm."""
INHALE_SHARE = 0.4
PARTS = ("blink", "gaze", "sway", "breathing")


def _rng(seed: int, part: str) -> np.random.Generator:
    return np.random.default_rng((seed, PARTS.index(part)))


def _lognormal(rng: np.random.Generator, mean: float, cv: float = 0.5) -> float:
    """A log-normal draw with the given mean and coefficient of variation."""
    sigma = math.sqrt(math.log(1.0 + cv * cv))
    return float(rng.lognormal(math.log(mean) - sigma * sigma / 2.0, sigma))


def _ease(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _window(times: np.ndarray, start: float, stop: float) -> slice:
    """The samples of the sorted ``times`` in ``[start, stop)``: events touch only those."""
    return slice(*np.searchsorted(times, (start, stop)))


def blinks(times: np.ndarray, seed: int) -> np.ndarray:
    """AU 45 ``(T,)`` at ``times`` (seconds, sorted): spontaneous blinks, see the module
    table."""
    rng = _rng(seed, "blink")
    end = float(times[-1]) if len(times) else 0.0
    out = np.zeros(len(times))
    mean_interval = 60.0 / BLINKS_PER_MIN
    # Start part-way into an interval, so that a clip does not open on a blink.
    start = rng.uniform(0.2, 1.0) * _lognormal(rng, mean_interval)
    while start <= end:
        duration = rng.uniform(*BLINK_SECONDS)
        depth = rng.uniform(0.6, 0.9) if rng.uniform() < PARTIAL_SHARE else 1.0
        closing = duration / 3.0
        span = _window(times, start, start + duration)
        t = times[span] - start
        shape = np.where(
            t < closing, _ease(t / closing), 1.0 - _ease((t - closing) / (duration - closing))
        )
        out[span] = np.maximum(out[span], depth * shape)
        start += duration + max(BLINK_GAP, _lognormal(rng, mean_interval) - duration)
    return out


def gaze(times: np.ndarray, seed: int) -> np.ndarray:
    """Gaze offsets ``(T, 2)`` in degrees (sideways toward the subject's left, up) at
    ``times`` (sorted): fixations with saccades between them, plus micro-saccades."""
    rng = _rng(seed, "gaze")
    end = float(times[-1]) if len(times) else 0.0
    out = np.zeros((len(times), 2))
    current = np.zeros(2)
    t = rng.uniform(0.2, 1.0) * _lognormal(rng, FIXATION_S)
    while t <= end:
        target = rng.uniform(-1.0, 1.0, 2) * np.array(GAZE_RANGE_DEG)
        duration = (2.2 * float(np.linalg.norm(target - current)) + 21.0) / 1000.0
        span = _window(times, t, t + duration)
        out[span] += _ease((times[span] - t) / duration)[:, None] * (target - current)
        out[span.stop :] += target - current
        current = target
        t += duration + max(0.3, _lognormal(rng, FIXATION_S))
    t = rng.exponential(1.0 / MICROSACCADES_PER_S)
    while t <= end:
        angle = rng.uniform(0.0, 2.0 * math.pi)
        size = rng.uniform(*MICROSACCADE_DEG)
        # Most micro-saccades return toward the fixation: a small jump out and back.
        back = rng.uniform(0.1, 0.4)
        span = _window(times, t, t + back + MICROSACCADE_S)
        local = times[span] - t
        shape = _ease(local / MICROSACCADE_S) - _ease((local - back) / MICROSACCADE_S)
        out[span] += shape[:, None] * size * np.array([math.cos(angle), math.sin(angle)])
        t += back + rng.exponential(1.0 / MICROSACCADES_PER_S)
    return out


def sway(times: np.ndarray, seed: int) -> np.ndarray:
    """Head angles ``(T, 3)`` in degrees (turn toward the subject's left, up, tilt toward
    the subject's left): a slow sum of sines per axis."""
    rng = _rng(seed, "sway")
    out = np.zeros((len(times), 3))
    for axis, rms in enumerate(SWAY_RMS_DEG):
        hz = rng.uniform(*SWAY_HZ, 3)
        phase = rng.uniform(0.0, 2.0 * math.pi, 3)
        weight = rng.uniform(0.5, 1.0, 3)
        # A sine's RMS is its amplitude / sqrt(2); three independent ones add in squares.
        amplitude = weight * rms * math.sqrt(2.0) / math.sqrt(float((weight**2).sum()))
        out[:, axis] = (amplitude * np.sin(2.0 * math.pi * hz * times[:, None] + phase)).sum(1)
    return out


def breathing(times: np.ndarray, seed: int) -> np.ndarray:
    """Breath depth ``(T,)`` in [0, 1]: rises while inhaling, falls while exhaling."""
    rng = _rng(seed, "breathing")
    period = 60.0 / rng.uniform(*BREATHS_PER_MIN)
    phase = (times / period + rng.uniform()) % 1.0
    inhale = _ease(phase / INHALE_SHARE)
    exhale = 1.0 - _ease((phase - INHALE_SHARE) / (1.0 - INHALE_SHARE))
    return np.where(phase < INHALE_SHARE, inhale, exhale)


def _signed(positive: str, negative: str, value: np.ndarray) -> dict[str, np.ndarray]:
    return {positive: np.maximum(value, 0.0), negative: np.maximum(-value, 0.0)}


def curves(life: LifeConfig, n_frames: int, fps: float) -> dict[str, np.ndarray]:
    """The AU curves life adds: canonical AU key (``AU45``) -> ``(T,)`` intensity."""
    times = timeline.frame_times(n_frames, fps)
    out: dict[str, np.ndarray] = {}
    if life.blink:
        out["AU45"] = blinks(times, life.seed)
    if life.gaze:
        look = gaze(times, life.seed)
        out |= _signed("AU61", "AU62", look[:, 0] / math.degrees(channels.GAZE_SIDE))
        out |= _signed("AU63", "AU64", look[:, 1] / math.degrees(channels.GAZE_VERTICAL))
    if life.sway:
        head = sway(times, life.seed)
        out |= _signed("AU51", "AU52", head[:, 0] / math.degrees(channels.HEAD_TURN))
        out |= _signed("AU53", "AU54", head[:, 1] / math.degrees(channels.HEAD_NOD))
        out |= _signed("AU55", "AU56", head[:, 2] / math.degrees(channels.HEAD_TILT))
    if life.breathing:
        depth = breathing(times, life.seed)
        out["AU26"] = BREATH_JAW * depth
        out["AU38"] = BREATH_NOSTRIL * depth
    return out


def apply(
    expr: Expression, life: LifeConfig | None, channel_names: Sequence[str], fps: float
) -> Expression:
    """``expr`` with life's AU curves added (unchanged when ``life`` is None)."""
    if life is None:
        return expr
    n_frames = len(expr.au_values)
    added = curves(life, n_frames, fps)
    keys = list(expr.au_keys) + [k for k in added if k not in expr.au_keys]
    before = np.zeros((n_frames, len(keys)), np.float64)
    before[:, : len(expr.au_keys)] = expr.au_values
    after = before.copy()
    for key, curve in added.items():
        j = keys.index(key)
        after[:, j] = np.clip(after[:, j] + curve, 0.0, 1.0)
    order = sorted(range(len(keys)), key=lambda j: au_order(keys[j]))
    matrix = facs.au_matrix([facs.parse_au(k) for k in keys], channel_names)
    factors = np.clip(expr.factors + (after - before) @ matrix, 0.0, 1.0)
    return Expression(
        tuple(keys[j] for j in order),
        after[:, order].astype(np.float32),
        factors.astype(np.float32),
        expr.emotions,
    )
