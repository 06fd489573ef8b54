"""A face that lives (pipeline/motion/life.py): rates and durations against the figures its
docstring cites, determinism by seed, parts switched off one by one, and the config key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline import config
from pipeline.motion import facs, life
from pipeline.motion.expression import evaluate
from pipeline.motion.records import LifeConfig
from pipeline.motion.timeline import frame_times

CHANNELS = ("eyelid_close_left", "eyelid_close_right", "jaw_open", "head_turn_left", "eyes_up")


def events(signal: np.ndarray, threshold: float) -> list[tuple[int, int]]:
    """(start, end) sample indices of the runs where ``signal > threshold``."""
    above = np.concatenate([[False], signal > threshold, [False]])
    edges = np.flatnonzero(np.diff(above.astype(int)))
    return list(zip(edges[::2], edges[1::2], strict=True))


def test_blink_rate_and_duration_match_the_cited_figures():
    hz = 1000.0
    times = np.arange(0.0, 20 * 60.0, 1.0 / hz)  # 20 minutes, 1 ms steps
    counts, durations, closing, opening = [], [], [], []
    for seed in range(3):
        curve = life.blinks(times, seed)
        found = events(curve, 0.0)
        counts.append(len(found) / 20.0)
        for start, end in found:
            durations.append((end - start) / hz)
            peak = start + int(np.argmax(curve[start:end]))
            closing.append(peak - start)
            opening.append(end - peak)
    rate = float(np.mean(counts))
    assert 15.0 <= rate <= 19.0, rate  # 17 a minute at rest (Bentivoglio et al. 1997)
    assert min(durations) >= 0.099 and max(durations) <= 0.401  # 100-400 ms
    assert np.mean(closing) < 0.6 * np.mean(opening)  # the lid closes faster than it opens


def test_gaze_shifts_stay_in_range_and_micro_saccades_are_small():
    times = np.arange(0.0, 120.0, 1e-3)
    look = life.gaze(times, 5)
    limit = np.array(life.GAZE_RANGE_DEG) + life.MICROSACCADE_DEG[1]
    assert np.all(np.abs(look) <= limit + 1e-9)
    speed = np.linalg.norm(np.diff(look, axis=0), axis=1) * 1000.0  # degrees a second
    moving = events(speed, 1.0)
    # Big shifts plus micro-saccades out and back: several a second in all.
    assert 1.5 <= len(moving) / 120.0 <= 6.0
    still = np.linalg.norm(np.diff(look[::200], axis=0), axis=1)  # 0.2 s steps
    assert np.median(still) < 0.05  # between movements the eyes hold their fixation


def test_sway_is_small_and_slow():
    times = np.arange(0.0, 600.0, 0.05)
    head = life.sway(times, 2)
    rms = np.sqrt((head**2).mean(axis=0))
    np.testing.assert_allclose(rms, life.SWAY_RMS_DEG, rtol=0.3)
    assert np.abs(head).max() < 4.0
    spectrum = np.abs(np.fft.rfft(head[:, 0]))
    hz = np.fft.rfftfreq(len(times), 0.05)
    assert hz[np.argmax(spectrum)] <= life.SWAY_HZ[1] + 0.01


def test_breathing_rate_is_within_the_resting_range():
    times = np.arange(0.0, 300.0, 0.01)
    for seed in range(4):
        depth = life.breathing(times, seed)
        assert depth.min() >= 0.0 and depth.max() <= 1.0
        per_minute = len(events(depth, 0.5)) / 5.0
        assert 11.5 <= per_minute <= 18.5, per_minute  # 12-20 a minute at rest


def test_same_seed_same_motion_at_any_fps_and_parts_are_independent():
    every = LifeConfig(seed=3)
    a = life.curves(every, 241, 24.0)
    b = life.curves(every, 121, 12.0)
    assert set(a) == set(b)
    for key in a:
        np.testing.assert_array_equal(a[key][::2], b[key])  # the same events, sampled
    other = life.curves(LifeConfig(seed=4), 241, 24.0)
    assert not np.array_equal(a["AU45"], other["AU45"])
    no_gaze = life.curves(LifeConfig(seed=3, gaze=False), 241, 24.0)
    assert "AU61" not in no_gaze and "AU45" in no_gaze
    for key in no_gaze:
        np.testing.assert_array_equal(no_gaze[key], a[key])
    assert life.curves(LifeConfig(blink=False, gaze=False, sway=False, breathing=False), 5, 1) == {}


def test_apply_adds_labelled_aus_and_moves_their_channels(tmp_path):
    pose = "{poses: {p: {aus: {45: 0.2, 12: 0.5}}}, keyframes: [{time: 0, pose: p}]}"
    keyframes = config.load(_job(tmp_path, pose), {}).keyframes
    base = evaluate(keyframes, CHANNELS, 240, 24.0)
    lived = life.apply(base, LifeConfig(seed=1), CHANNELS, 24.0)
    assert life.apply(base, None, CHANNELS, 24.0) is base
    assert {"AU45", "AU26", "AU51", "AU61"} <= set(lived.au_keys)
    assert list(lived.au_keys) == sorted(lived.au_keys, key=lambda k: facs.parse_au(k).number)
    added = life.curves(LifeConfig(seed=1), 240, 24.0)
    blink = lived.au_values[:, lived.au_keys.index("AU45")]
    np.testing.assert_allclose(blink, np.clip(0.2 + added["AU45"], 0, 1), atol=1e-6)
    np.testing.assert_array_equal(
        lived.au_values[:, lived.au_keys.index("AU12")],
        base.au_values[:, base.au_keys.index("AU12")],
    )
    lids = lived.factors[:, CHANNELS.index("eyelid_close_left")]
    np.testing.assert_allclose(lids, np.clip(blink, 0, 1), atol=1e-6)  # AU 45: weight 1
    jaw = lived.factors[:, CHANNELS.index("jaw_open")]
    np.testing.assert_allclose(jaw, 0.5 * added["AU26"], atol=1e-6)  # AU 26: weight 0.5
    assert lived.emotions == base.emotions


def test_breathing_flares_the_nostrils_in_phase_with_the_jaw(tmp_path):
    only = "{life: {blink: false, gaze: false, sway: false, seed: 2}}"
    cfg = config.load(_job(tmp_path, only), {})
    channels = ("dilator_naris_left", "dilator_naris_right", "jaw_open")
    base = evaluate(cfg.keyframes, channels, 480, 24.0)
    lived = life.apply(base, cfg.life, channels, 24.0)
    assert set(lived.au_keys) >= {"AU26", "AU38"}  # the labels carry both
    nostril = lived.au_values[:, lived.au_keys.index("AU38")]
    jaw = lived.au_values[:, lived.au_keys.index("AU26")]
    depth = life.breathing(frame_times(480, 24.0), 2)
    np.testing.assert_allclose(nostril, life.BREATH_NOSTRIL * depth, atol=1e-6)
    np.testing.assert_allclose(jaw, life.BREATH_JAW * depth, atol=1e-6)
    assert 0.3 <= nostril.max() <= 0.5 and nostril.min() < 0.02  # a rhythm, not an offset
    assert len(events(nostril, 0.5 * nostril.max())) >= 3  # 20 s: several breaths
    for side in channels[:2]:  # AU 38 drives dilator naris at weight 1, both sides
        np.testing.assert_allclose(lived.factors[:, channels.index(side)], nostril, atol=1e-6)


def _job(tmp_path: Path, expression: str) -> Path:
    path = tmp_path / "job.yaml"
    path.write_text(f"job: j\nexpression: {expression}\ntimeline: {{fps: 10, frames: 20}}\n")
    return path


def test_config_life_key(tmp_path):
    cfg = config.load(_job(tmp_path, "{life: {blink: true, gaze: false, seed: 3}}"), {})
    assert cfg.life == LifeConfig(blink=True, gaze=False, sway=True, breathing=True, seed=3)
    assert [k.pose.aus for k in cfg.keyframes] == [{}]  # life alone: over a neutral face
    assert config.load(_job(tmp_path, "{life: true}"), {}).life == LifeConfig()
    envelope = "{envelopes: [{au: 12, onset: 0, apex_start: 0.5, apex_end: 1, offset: 1.5}]}"
    assert config.load(_job(tmp_path, envelope), {}).life is None


@pytest.mark.parametrize(
    ("expression", "message"),
    [
        ("{life: {blinks: true}}", r"job\.yaml:2:\d+: expression\.life\.blinks: unknown key"),
        ("{life: {seed: -1}}", r"job\.yaml:2:\d+: expression\.life\.seed: -1 is out of range"),
        ("{life: {sway: 1}}", r"expression\.life\.sway: expected true or false"),
        ("{atlas: true, life: true}", r"expression\.life: 'life' does not go with 'atlas'"),
    ],
)
def test_config_life_errors_are_positioned(tmp_path, expression, message):
    with pytest.raises(config.ConfigError, match=message):
        config.load(_job(tmp_path, expression), {})


def test_gaze_and_sway_convert_at_the_rendered_angles():
    lived = life.curves(LifeConfig(seed=0, blink=False, breathing=False), 2400, 24.0)
    times = frame_times(2400, 24.0)
    look = life.gaze(times, 0)
    sideways = (lived["AU61"] - lived["AU62"]) * 25.0  # AU 61 at 1.0: 25 degrees
    np.testing.assert_allclose(sideways, look[:, 0], atol=1e-9)
    turn = (lived["AU51"] - lived["AU52"]) * 30.0
    np.testing.assert_allclose(turn, life.sway(times, 0)[:, 0], atol=1e-9)
