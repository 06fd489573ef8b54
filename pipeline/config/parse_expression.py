"""The ``expression`` section: poses, keyframes, AU envelopes, an AU atlas, life, or a
track imported from another tool's file (read here, once)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from pipeline.config.checker import Checker, exists, is_file
from pipeline.config.messages import KeyPath, hint, kind
from pipeline.config.sections import (
    ATLAS,
    AU_KEY,
    BLEND,
    ENVELOPE,
    ENVELOPE_KEYS,
    EXPRESSION,
    KEYFRAME,
    LIFE,
    MAX_FRAMES,
    POSE,
    POSE_KEYS,
    SOURCE_OPTIONS,
    TIMELINE,
    UNIT,
)
from pipeline.config.spec import keys_of
from pipeline.config.types import NEUTRAL_POSE, ExpressionSource
from pipeline.errors import excerpt
from pipeline.motion import facs
from pipeline.motion.records import Envelope, Keyframe, LifeConfig, Pose

AU_KEY_TEXT = re.compile(AU_KEY.options[1].pattern)
"""An AU key written as text, matched whole (``fullmatch``: ``$`` alone allows a line
break at the end)."""


def still() -> tuple[Keyframe, ...]:
    """The keys of a neutral face that holds still (under envelopes, life or a data set)."""
    return (Keyframe(0.0, Pose(), NEUTRAL_POSE),)


def expression(
    ck: Checker, value: Any, channels: tuple[str, ...]
) -> tuple[str, dict[str, Pose], tuple[Keyframe, ...]]:
    """``expression``: its mapping, its named poses and its keys (none for ``from``)."""
    expr = ck.section(EXPRESSION, value, ("expression",))
    mapping = ck.get(EXPRESSION, expr, "mapping", ("expression",)) or facs.DEFAULT_MAPPING
    poses: dict[str, Pose] = {NEUTRAL_POSE: Pose()}
    for pose_name, raw in ck.mapping(expr.get("poses"), ("expression", "poses")).items():
        path: KeyPath = ("expression", "poses", pose_name)
        if ck.name(pose_name, path) is None:
            continue
        if pose_name == NEUTRAL_POSE:
            ck.fail(path, f"'{NEUTRAL_POSE}' is built in (every channel at 0)")
            continue
        poses[pose_name] = pose(ck, ck.section(POSE, raw, path), path, channels, mapping)
    raw_keys = expr.get("keyframes")
    if "atlas" in expr:
        if raw_keys is not None or "from" in expr or "envelopes" in expr:
            ck.fail(("expression", "atlas"), "'atlas' replaces 'keyframes', 'envelopes' and 'from'")
        return mapping, poses, atlas(ck, expr["atlas"], ("expression", "atlas"))
    if "from" in expr and raw_keys is None:
        return mapping, poses, ()
    if ("envelopes" in expr or "life" in expr) and raw_keys is None:  # over a neutral face
        return mapping, poses, still()
    if "from" in expr:
        ck.fail(("expression", "keyframes"), "give 'keyframes' or 'from', not both")
    return mapping, poses, keyframes(ck, raw_keys, channels, poses, mapping)


def keyframes(
    ck: Checker, value: Any, channels: tuple[str, ...], poses: dict[str, Pose], mapping: str
) -> tuple[Keyframe, ...]:
    """``expression.keyframes``: each a time, a named pose with inline keys on top, and
    the curve of the segment that leaves it; times increase."""
    kpath: KeyPath = ("expression", "keyframes")
    if not ck.shape((EXPRESSION.fields or {})["keyframes"], value, kpath):
        return ()
    out: list[Keyframe] = []
    for i, raw in enumerate(value):
        path = kpath + (i,)
        key = ck.section(KEYFRAME, raw, path)
        time = ck.get(KEYFRAME, key, "time", path) if "time" in key else None
        if "time" not in key:
            ck.fail(path, "missing required key 'time' (seconds)")
        curve = ck.get(KEYFRAME, key, "curve", path) or Keyframe.curve
        pose_name = key.get("pose")
        if pose_name is not None and not isinstance(pose_name, str):
            ck.fail(path + ("pose",), f"expected a pose name, got {kind(pose_name)}")
            pose_name = None
        inline = {k: v for k, v in key.items() if k in POSE_KEYS}
        face = pose(ck, inline, path, channels, mapping)
        if pose_name is not None:
            face = _on_named(ck, face, pose_name, poses, path)
        elif not inline:
            ck.fail(path, "a keyframe needs a 'pose' or pose keys (emotion, aus, channels)")
        if time is not None:
            if out and time <= out[-1].time:
                ck.fail(path + ("time",), f"times must increase (previous key at {out[-1].time})")
            out.append(Keyframe(time, face, pose_name, curve, where=ck.where(path)))
    return tuple(out)


def _on_named(ck: Checker, inline: Pose, name: str, poses: dict[str, Pose], path: KeyPath) -> Pose:
    """The named pose with a key's inline pose keys on top."""
    if name not in poses:
        ck.fail(
            path + ("pose",),
            f"unknown pose {excerpt(name)}{hint(name, poses)}; defined: {', '.join(poses)}",
        )
        return inline
    base = poses[name]
    return Pose(
        {**base.aus, **inline.aus},
        {**base.channels, **inline.channels},
        inline.emotion or base.emotion or (None if name == NEUTRAL_POSE else name),
    )


def one_sided_zones(
    ck: Checker,
    poses: dict[str, Pose],
    keys: tuple[Keyframe, ...],
    zones: tuple[str, ...],
    channels: tuple[str, ...],
) -> None:
    """An AU that no muscle of the rig shows moves the seed's zones that stand in for it
    (``facs.au_matrix``). Where it would move a zone of a pair whose twin is missing (one
    mouth corner of two), it is a problem, once, at the first pose or key using it."""
    places = [(ck.where(("expression", "poses", name)), pose) for name, pose in poses.items()]
    places += [(key.where, key.pose) for key in keys]
    reported: set[tuple[str, str]] = set()
    for where, face in places:
        for au, level in face.aus.items():
            for zone, twin in _missing_twins(au, zones, channels) if level else ():
                if (au, twin) not in reported:
                    reported.add((au, twin))
                    ck.problems.append(
                        f"{where}: {au} moves zone '{zone}' (no muscle of it here) and would "
                        f"move '{twin}', which is not a zone: define it, or give {au} a side"
                    )


def _missing_twins(
    au: str, zones: tuple[str, ...], channels: tuple[str, ...]
) -> list[tuple[str, str]]:
    """(zone, its missing twin) for each zone ``au`` moves on the rig of ``channels``
    whose other side ``au`` drives too but the rig lacks."""
    row = facs.au_matrix([au], channels)[0].tolist()
    driven = {name for name, weight in zip(channels, row, strict=True) if weight > 0}
    wanted = facs.au_channels(facs.parse_au(au))
    out = []
    for zone in sorted(driven.intersection(zones)):
        base, side = zone.rsplit("_", 1) if "_" in zone else (zone, "")
        twin = f"{base}_{'right' if side == 'left' else 'left'}"
        if side in ("left", "right") and twin in wanted and twin not in channels:
            out.append((zone, twin))
    return out


def envelopes(ck: Checker, value: Any) -> tuple[Envelope, ...]:
    """``expression.envelopes``: onset-apex-offset AU events, their times in order."""
    expr = value if isinstance(value, dict) else {}
    path: KeyPath = ("expression", "envelopes")
    raw = expr.get("envelopes")
    if raw is None or not ck.shape((EXPRESSION.fields or {})["envelopes"], raw, path):
        return ()
    out = []
    for i, item in enumerate(raw):
        epath = path + (i,)
        spec = ck.section(ENVELOPE, item, epath)
        missing = [k for k in ENVELOPE_KEYS[:5] if k not in spec]
        if missing:
            ck.fail(epath, f"missing {', '.join(missing)}")
            continue
        key = au_key(ck, spec["au"], epath)
        peak = amount(ck, spec.get("peak", Envelope.peak), epath)
        if key is None or peak is None:
            continue
        times = [ck.get(ENVELOPE, spec, k, epath) for k in ENVELOPE_KEYS[1:5]]
        if any(t is None for t in times):
            continue
        if any(b < a for a, b in zip(times, times[1:], strict=False)):
            ck.fail(epath, "need onset <= apex_start <= apex_end <= offset")
            continue
        curve = ck.get(ENVELOPE, spec, "curve", epath) or Envelope.curve
        out.append(Envelope(str(key), *times, peak, curve, where=ck.where(epath)))
    return tuple(out)


def atlas(ck: Checker, value: Any, path: KeyPath) -> tuple[Keyframe, ...]:
    """An AU atlas: frame 1 neutral, then one frame per Action Unit at ``intensity``.

    ``aus`` (default: the whole catalogue) lists AU keys; an AU that needs a side
    (Wink) is shown on the subject's left. Keys sit one second apart with ``step``
    curves and the job runs at 1 fps with one frame per key, whatever ``timeline`` says.
    """
    spec = ck.section(ATLAS, value if value is not True else {}, path)
    level = ck.get(ATLAS, spec, "intensity", path) or 0.0
    raw = spec.get("aus")
    if "aus" not in spec:
        raw = [f"L{n}" if facs.ACTION_UNITS[n].needs_side else str(n) for n in facs.AU_NUMBERS]
    elif not ck.shape((ATLAS.fields or {})["aus"], raw, path + ("aus",)):
        return ()
    keys = [Keyframe(0.0, Pose(emotion="neutral"), NEUTRAL_POSE, "step")]
    for i, item in enumerate(raw):
        key = au_key(ck, item, path + ("aus", i))
        if key is None:
            continue
        face = Pose(aus={str(key): level}, emotion=f"{key} {key.unit.name}")
        keys.append(
            Keyframe(float(len(keys)), face, None, "step", where=ck.where(path + ("aus", i)))
        )
    return tuple(keys)


def life(ck: Checker, value: Any) -> LifeConfig | None:
    """``expression.life``: ``true`` (every part) or a mapping of parts and a seed."""
    expr = value if isinstance(value, dict) else {}
    if "life" not in expr:
        return None
    path: KeyPath = ("expression", "life")
    if "atlas" in expr:
        ck.fail(path, "'life' does not go with 'atlas' (one still frame per AU)")
        return None
    if expr["life"] is True:
        return LifeConfig()
    spec = ck.section(LIFE, expr["life"], path)
    parts = ck.attrs(LIFE, spec, path)
    return LifeConfig(**parts) if len(parts) == len(LIFE.fields or {}) else None


def source(ck: Checker, value: Any, base_dir: Path) -> ExpressionSource | None:
    """``expression.from``: the file is read here, so that a bad one is a config error
    found before any work, and the track it holds travels with the config."""
    expr = value if isinstance(value, dict) else {}
    if "from" not in expr:
        if "options" in expr:
            ck.fail(("expression", "options"), "'options' goes with 'from'")
        return None
    path: KeyPath = ("expression", "from")
    resolved = ck.path(expr["from"], path, ck.folder(path, base_dir))
    if resolved is None:
        return None
    suffix = resolved.suffix.lower()
    if suffix not in SOURCE_OPTIONS:
        known = ", ".join(SOURCE_OPTIONS)
        ck.fail(path, f"unknown expression source {excerpt(suffix)} (known: {known})")
        return None
    if not is_file(resolved):
        missing = "not a regular file" if exists(resolved) else "no such file"
        ck.fail(path, f"{missing}: {excerpt(str(resolved))}")
        return None
    opath: KeyPath = ("expression", "options")
    n_problems = len(ck.problems)  # an option the importer does not take is one of them
    options = dict(ck.mapping(expr.get("options"), opath, SOURCE_OPTIONS[suffix]))
    if suffix == ".fani" and "clip_seconds" not in options:
        ck.fail(opath, "a .fani source needs 'clip_seconds' (the clip length)")
    table = (EXPRESSION.fields or {})["options"]
    for key in options:
        if key in keys_of(table):  # an option of another kind of file: also its value
            ck.get(table, options, key, opath)
    track = None
    if len(ck.problems) == n_problems:
        from pipeline.motion import importers

        try:
            track = importers.load_track(resolved, modelled=facs.AU_NUMBERS, **options)
        except ValueError as exc:  # a TrackFileError, or an option the importer refuses
            ck.fail(path, str(exc))
    return ExpressionSource(str(resolved), options, where=ck.where(path), track=track)


def au_key(ck: Checker, value: Any, path: KeyPath) -> facs.AUKey | None:
    """An Action Unit key (``12``, ``AU12``, ``L12``), or None and a problem."""
    if isinstance(value, str) and not AU_KEY_TEXT.fullmatch(value):
        # parse_au strips any whitespace: 'AU12\n' would be a second, hidden AU12.
        ck.fail(path, f"{excerpt(value)} is not an AU key: write 12, AU12, L12 or R12")
        return None
    try:
        return facs.parse_au(value)
    except (ValueError, OverflowError) as exc:
        ck.fail(path, str(exc))
        return None


def amount(ck: Checker, value: Any, path: KeyPath) -> float | None:
    """An AU intensity: a number in [0, 1] or a FACS letter."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return ck.check(UNIT, value, path)
    try:
        return facs.intensity(value)
    except ValueError as exc:
        ck.fail(path, str(exc))
        return None


def au_amounts(ck: Checker, value: Any, path: KeyPath) -> dict[str, float]:
    """An ``aus:`` mapping checked: canonical AU key -> intensity; bad entries are problems."""
    out: dict[str, float] = {}
    for raw_key, raw in ck.mapping(value, path).items():
        key = au_key(ck, raw_key, path + (raw_key,))
        number = amount(ck, raw, path + (raw_key,)) if key is not None else None
        if key is not None and number is not None:
            out[str(key)] = number
    return out


def _emotion(ck: Checker, value: Any, path: KeyPath) -> str | None:
    if not isinstance(value, str) or value not in facs.EMOTIONS:
        close = hint(value.lower() if isinstance(value, str) else value, facs.EMOTIONS)
        ck.fail(path, f"unknown emotion {excerpt(value)}{close}; valid: {', '.join(facs.EMOTIONS)}")
        return None
    return value


def pose(
    ck: Checker, spec: dict[str, Any], path: KeyPath, channels: tuple[str, ...], mapping: str
) -> Pose:
    """Validate one pose's keys: emotion (+ intensity, blend), aus, channels."""
    aus: dict[str, float] = {}
    label = None
    if "emotion" in spec:
        aus, label = _preset(ck, spec, path, mapping)
    else:
        for key in ("intensity", "blend"):
            if key in spec:
                ck.fail(path + (key,), f"'{key}' goes with 'emotion'")
    aus.update(au_amounts(ck, spec.get("aus"), path + ("aus",)))
    values: dict[str, float] = {}
    for channel, raw in ck.mapping(spec.get("channels"), path + ("channels",), channels).items():
        number = ck.check(UNIT, raw, path + ("channels", channel))
        if channel in channels and number is not None:
            values[channel] = number
    return Pose(aus, values, label)


def _preset(
    ck: Checker, spec: dict[str, Any], path: KeyPath, mapping: str
) -> tuple[dict[str, float], str | None]:
    """A pose's emotion preset, scaled by ``intensity`` and blended: its AUs and label."""
    emotion = _emotion(ck, spec["emotion"], path + ("emotion",))
    scale = ck.get(POSE, spec, "intensity", path)
    if emotion is None or scale is None:
        return {}, None
    preset = facs.emotion_aus(emotion, mapping, scale)
    label = emotion
    if "blend" in spec:
        blend = ck.section(BLEND, spec["blend"], path + ("blend",))
        other = _emotion(ck, blend.get("with"), path + ("blend", "with"))
        weight = ck.get(BLEND, blend, "weight", path + ("blend",))
        if other is not None and weight is not None:
            preset = facs.blend(preset, facs.emotion_aus(other, mapping, scale), weight)
            label = f"{emotion}+{other}"
    return {str(k): float(v) for k, v in preset.items()}, label


def timeline(
    ck: Checker, value: Any, keys: tuple[Keyframe, ...], source: ExpressionSource | None
) -> tuple[float, int]:
    """``timeline``: frames per second and the frame count (from ``frames``, a
    ``duration``, the last key's time or an imported clip's length)."""
    path: KeyPath = ("timeline",)
    spec = ck.section(TIMELINE, value, path)
    fps = ck.get(TIMELINE, spec, "fps", path) or float((TIMELINE.fields or {})["fps"].default)
    if "frames" in spec and "duration" in spec:
        ck.fail(path, "give 'frames' or 'duration', not both")
    if source is not None and "frames" not in spec and "duration" not in spec:
        seconds = source.options.get("clip_seconds")
        if isinstance(seconds, int | float) and not isinstance(seconds, bool):
            return fps, _frame_count(ck, seconds, fps, path)
        ck.fail(path, "an imported expression needs 'frames' or 'duration'")
        return fps, 1
    if "frames" in spec:
        n_frames = ck.get(TIMELINE, spec, "frames", path)
    else:
        end = keys[-1].time if keys else 0.0
        duration = ck.get(TIMELINE, {"duration": end, **spec}, "duration", path)
        n_frames = None if duration is None else _frame_count(ck, duration, fps, path)
    return fps, n_frames or 1


def _frame_count(ck: Checker, seconds: float, fps: float, path: KeyPath) -> int:
    """Frames of ``seconds`` at ``fps``, both ends included; at most ``MAX_FRAMES``."""
    n_frames = int(round(min(seconds * fps, MAX_FRAMES))) + 1
    if n_frames > MAX_FRAMES:
        ck.fail(
            path,
            f"{seconds:g} s at {fps:g} fps is more than {MAX_FRAMES} frames; split the job",
        )
        return 1
    return n_frames
