"""ARKit's 52 face blendshapes <-> Mimika's Action Units, and Live Link Face CSV text.

Apple's ARKit (``ARFaceAnchor.BlendShapeLocation``), Epic's Live Link Face app (which
records ARKit's coefficients) and Google's MediaPipe FaceLandmarker (the same names,
less ``tongueOut``, plus ``_neutral``) describe a face as 52 weights in [0, 1].
``to_aus`` turns such weights into AU intensities (``curves_track``: an importer's
curves into an ``AUTrack``), ``from_aus`` turns AU intensities back into weights, and
``export_csv`` writes them as Live Link Face does. Left and right are the subject's
own, as in ARKit (and in Mimika: ``L`` is +X, ``pipeline.conventions``).

The table (``EXPORT``): each blendshape is a weighted sum of AU intensities on its side,
``weight = clip(sum(c * AU))``, and the import inverts it:

=============================================  =======================================
blendshape                                     AU (import)
=============================================  =======================================
browDownLeft / Right                           L4 / R4
browInnerUp                                    1
browOuterUpLeft / Right                        L2 / R2
cheekSquintLeft / Right                        L6 / R6
eyeBlinkLeft / Right                           45 (the part both eyes share), the rest
                                               L43 / R43; export also counts 41 (0.6),
                                               42 (0.7) and 46 as lid closure
eyeLookOutLeft + eyeLookInRight                61 Eyes Left (mean of the two eyes)
eyeLookInLeft + eyeLookOutRight                62 Eyes Right
eyeLookUpLeft + eyeLookUpRight                 63 Eyes Up
eyeLookDownLeft + eyeLookDownRight             64 Eyes Down
eyeSquintLeft / Right                          L7 / R7
eyeWideLeft / Right                            L5 / R5
jawOpen                                        26 = min(2 w, 1) and 27 = max(w - 0.5, 0):
                                               the rig's jaw opens by w (26 drives half
                                               of its range, 27 all of it)
mouthDimpleLeft / Right                        L14 / R14
mouthFrownLeft / Right                         L15 / R15
mouthFunnel                                    22
mouthLowerDownLeft / Right                     L16 / R16
mouthPressLeft / Right                         24 (no side in the catalogue): the larger
mouthPucker                                    18
mouthRollLower, mouthRollUpper                 28 (the rig rolls both lips): the larger
mouthShrugLower                                17
mouthSmileLeft / Right                         L12 / R12
mouthStretchLeft / Right                       L20 / R20
mouthUpperUpLeft / Right                       L10 / R10
noseSneerLeft / Right                          L9 / R9
=============================================  =======================================

Not mapped (no AU of the catalogue moves them; ``UNMAPPED`` says why): cheekPuff,
jawForward, jawLeft, jawRight, mouthClose, mouthLeft, mouthRight, mouthShrugUpper,
tongueOut. Head rotation columns (Live Link Face's HeadYaw/HeadPitch/HeadRoll, radians,
ARKit's face frame: +x the face's left, +y up, +z out of the face, the same axes as
Mimika's head space) become AUs 51-56: +yaw turns the face to the subject's left (51),
+pitch tips it down (54), +roll moves the crown to the subject's right (56).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.motion import channels, facs
from pipeline.motion.tracks import AUTrack, TrackFileError, key_order, parse_key

ARKIT_NAMES: tuple[str, ...] = (
    # Left eye, right eye (ARFaceAnchor.BlendShapeLocation, Apple's documented order).
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft",
    "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight",
    # Mouth and jaw.
    "jawForward", "jawLeft", "jawRight", "jawOpen",
    "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft", "mouthUpperUpRight",
    # Eyebrows, cheeks, nose; tongue.
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft", "noseSneerRight",
    "tongueOut",
)  # fmt: skip
"""The 52 ARKit blendshape names, in ``ARFaceAnchor.BlendShapeLocation``'s order."""

HEAD_COLUMNS = (
    "HeadYaw", "HeadPitch", "HeadRoll",
    "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw", "RightEyePitch", "RightEyeRoll",
)  # fmt: skip
"""Live Link Face's nine rotation columns after the 52 blendshapes (radians)."""

LIVE_LINK_COLUMNS: tuple[str, ...] = tuple(
    name[0].upper() + name[1:]
    for name in ARKIT_NAMES[:15] + ("jawRight", "jawLeft") + ARKIT_NAMES[17:21]
    + ("mouthRight", "mouthLeft") + ARKIT_NAMES[23:]
) + HEAD_COLUMNS  # fmt: skip
"""The 61 curve columns of a Live Link Face recording, after ``Timecode`` and
``BlendShapeCount``: ARKit's names capitalised, in the app's order (which lists
JawRight before JawLeft and MouthRight before MouthLeft), then ``HEAD_COLUMNS``."""

MEDIAPIPE_NAMES: tuple[str, ...] = ("_neutral",) + tuple(
    sorted(n for n in ARKIT_NAMES if n != "tongueOut")
)
"""MediaPipe FaceLandmarker's 52 blendshape categories, in its output order
(``face_blendshapes_graph.cc``): ``_neutral``, then ARKit's names alphabetically,
without ``tongueOut``."""

_SIDED = {
    "browDown": 4, "browOuterUp": 2, "cheekSquint": 6, "eyeSquint": 7, "eyeWide": 5,
    "mouthDimple": 14, "mouthFrown": 15, "mouthLowerDown": 16, "mouthSmile": 12,
    "mouthStretch": 20, "mouthUpperUp": 10, "noseSneer": 9,
}  # fmt: skip


def _channel_weights(channel: str, numbers: tuple[int, ...]) -> dict[int, float]:
    """``{AU: weight}`` of one rig channel in the catalogue's AUs ``numbers`` (facs.py)."""
    return {n: dict(facs.ACTION_UNITS[n].channels)[channel] for n in numbers}


_LID_CLOSURE = _channel_weights("eyelid_close", (45, 43, 46, 42, 41))

EXPORT: dict[str, dict[int, float]] = {
    **{f"{base}{side}": {n: 1.0} for base, n in _SIDED.items() for side in ("Left", "Right")},
    "browInnerUp": {1: 1.0},
    "eyeBlinkLeft": dict(_LID_CLOSURE),
    "eyeBlinkRight": dict(_LID_CLOSURE),
    "eyeLookOutLeft": {61: 1.0}, "eyeLookInRight": {61: 1.0},
    "eyeLookInLeft": {62: 1.0}, "eyeLookOutRight": {62: 1.0},
    "eyeLookUpLeft": {63: 1.0}, "eyeLookUpRight": {63: 1.0},
    "eyeLookDownLeft": {64: 1.0}, "eyeLookDownRight": {64: 1.0},
    "jawOpen": _channel_weights("jaw_open", (26, 27, 25)),
    "mouthFunnel": {22: 1.0},
    "mouthPressLeft": {24: 1.0}, "mouthPressRight": {24: 1.0},
    "mouthPucker": {18: 1.0},
    "mouthRollLower": {28: 1.0}, "mouthRollUpper": {28: 1.0},
    "mouthShrugLower": {17: 1.0},
}  # fmt: skip
"""Blendshape -> ``{AU number: coefficient}``: its weight is ``clip(sum(c * AU), 0, 1)``,
each AU taken on the blendshape's side (a bilateral key counts on both sides)."""

UNMAPPED: dict[str, str] = {
    "cheekPuff": "AU 34 (Puff) is not modelled",
    "jawForward": "AU 29 (Jaw Thrust) is not modelled",
    "jawLeft": "AU 30 (Jaw Sideways) is not modelled",
    "jawRight": "AU 30 (Jaw Sideways) is not modelled",
    "mouthClose": "lips closed over an open jaw: no AU of the catalogue",
    "mouthLeft": "the whole mouth sideways: no AU of the catalogue",
    "mouthRight": "the whole mouth sideways: no AU of the catalogue",
    "mouthShrugUpper": "upper-lip shrug: no AU of the catalogue",
    "tongueOut": "AU 19 (Tongue Show) is not modelled",
}
"""ARKit names no AU reproduces, with the reason an importer warns about."""

HEAD_AUS = (("HeadYaw", 51, 52), ("HeadPitch", 54, 53), ("HeadRoll", 56, 55))
"""Head rotation column -> (AU for a positive angle, AU for a negative angle)."""

_PAIRS_MEAN = {  # an AU fed by one shape of each eye: the eyes' mean (conjugate gaze)
    61: ("eyeLookOutLeft", "eyeLookInRight"),
    62: ("eyeLookInLeft", "eyeLookOutRight"),
    63: ("eyeLookUpLeft", "eyeLookUpRight"),
    64: ("eyeLookDownLeft", "eyeLookDownRight"),
}
_PAIRS_MAX = {24: ("mouthPressLeft", "mouthPressRight"), 28: ("mouthRollLower", "mouthRollUpper")}


def _side(name: str) -> str:
    return "L" if name.endswith("Left") else "R" if name.endswith("Right") else ""


def to_aus(weights: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """AU intensities from blendshape weights.

    Parameters
    ----------
    weights : mapping of ARKit name -> (N,) float
        Weights in [0, 1]; names not in ``EXPORT`` are ignored (the caller warns), a
        missing name counts as 0.

    Returns
    -------
    dict of AU key (``"12"``, ``"L12"``, ``importers`` style) -> (N,) float64
        Only AUs some given name feeds; values in [0, 1].
    """
    arrays = {k: np.clip(np.asarray(v, np.float64), 0.0, 1.0) for k, v in weights.items()}
    if not arrays:
        return {}
    zero = np.zeros_like(next(iter(arrays.values())))

    def get(name: str) -> np.ndarray:
        return arrays.get(name, zero)

    out: dict[str, np.ndarray] = {}
    for base, number in _SIDED.items():
        for side in ("Left", "Right"):
            if base + side in arrays:
                out[f"{side[0]}{number}"] = arrays[base + side]
    if "browInnerUp" in arrays:
        out["1"] = arrays["browInnerUp"]
    if "eyeBlinkLeft" in arrays or "eyeBlinkRight" in arrays:
        left, right = get("eyeBlinkLeft"), get("eyeBlinkRight")
        both = np.minimum(left, right)  # a blink of both eyes is AU 45; the rest one-sided
        out["45"], out["L43"], out["R43"] = both, left - both, right - both
    for number, names in _PAIRS_MEAN.items():
        if any(n in arrays for n in names):
            out[str(number)] = (get(names[0]) + get(names[1])) / 2.0
    for number, names in _PAIRS_MAX.items():
        if any(n in arrays for n in names):
            out[str(number)] = np.maximum(get(names[0]), get(names[1]))
    if "jawOpen" in arrays:
        jaw = arrays["jawOpen"]
        out["26"] = np.minimum(2.0 * jaw, 1.0)
        out["27"] = np.maximum(jaw - 0.5, 0.0)
    for name, number in (("mouthFunnel", 22), ("mouthPucker", 18), ("mouthShrugLower", 17)):
        if name in arrays:
            out[str(number)] = arrays[name]
    return out


ARKIT_BY_LOWER = {name.lower(): name for name in ARKIT_NAMES}
"""ARKit name by its lower-case spelling (files capitalise the names their own way)."""
HEAD_BY_LOWER = {name.lower(): name for name in HEAD_COLUMNS}
"""Live Link Face rotation column by its lower-case spelling."""


@dataclass(frozen=True)
class Curves:
    """Blendshape curves (and head angles) as an importer read them from one file."""

    times: np.ndarray
    """(N,) float64 seconds, increasing."""
    lines: Sequence[int]
    """Each row's line in the file, for messages."""
    weights: dict[str, np.ndarray]
    """ARKit name -> (N,) weights, nominally in [0, 1]."""
    spelled: dict[str, str]
    """ARKit or head column name -> the file's spelling of it, for messages."""
    head: dict[str, np.ndarray] | None = None
    """``HEAD_AUS`` column name -> (N,) radians, or None to leave AUs 51-56 out."""


def _checked_weights(path: Path, curves: Curves, warnings: list[str]) -> None:
    """A weight that is not finite is an error; one outside [0, 1] or one of an
    ``UNMAPPED`` shape that moves is warned about."""
    for key, column in curves.weights.items():
        name = curves.spelled.get(key, key)
        bad = np.flatnonzero(~np.isfinite(column))
        if len(bad):
            raise TrackFileError(f"{path}:{curves.lines[bad[0]]}: {name}: weight is not finite")
        outside = (column < 0.0) | (column > 1.0)
        if outside.any():
            first = int(np.flatnonzero(outside)[0])
            warnings.append(
                f"{name}: {int(outside.sum())} weight(s) outside [0, 1] clipped"
                f" (first at line {curves.lines[first]}: {column[first]:g})"
            )
    for name, column in curves.weights.items():
        if name in UNMAPPED and np.any(column > 0):
            warnings.append(f"{curves.spelled.get(name, name)}: {UNMAPPED[name]}, ignored")


def _head_aus(
    path: Path, curves: Curves, full_angle_deg: float | None, warnings: list[str]
) -> dict[str, np.ndarray]:
    """AU key -> (N,) intensity of the head AUs 51-56 from ``curves.head``'s angles."""
    limits = {
        "HeadYaw": channels.HEAD_TURN,
        "HeadPitch": channels.HEAD_NOD,
        "HeadRoll": channels.HEAD_TILT,
    }
    out: dict[str, np.ndarray] = {}
    head = curves.head or {}
    for name, plus, minus in HEAD_AUS:
        if name not in head:
            warnings.append(f"{name}: no such column, AUs {plus}/{minus} left out")
            continue
        bad = np.flatnonzero(~np.isfinite(head[name]))
        if len(bad):
            raise TrackFileError(f"{path}:{curves.lines[bad[0]]}: {name}: angle is not finite")
        full = limits[name] if full_angle_deg is None else math.radians(full_angle_deg)
        out[str(plus)] = head[name] / full
        out[str(minus)] = -head[name] / full
    return out


def curves_track(
    path: Path,
    curves: Curves,
    modelled: Collection[int],
    warnings: list[str],
    source: str,
    full_angle_deg: float | None = None,
) -> AUTrack:
    """An importer's blendshape curves -> an AU track (``to_aus``).

    ``modelled`` are the AU numbers to keep (others are warned about), ``warnings`` the
    importer's so far, ``source`` the track's. Head angles (``curves.head``) become AUs
    51-56, ``full_angle_deg`` giving intensity 1 (None: ``pipeline.motion.channels``'s
    angles at 1.0, so the rendered head turns as far as the recorded one).
    """
    _checked_weights(path, curves, warnings)
    columns = to_aus(curves.weights)
    if curves.head is not None:
        columns.update(_head_aus(path, curves, full_angle_deg, warnings))
    keys = []
    for key in sorted(columns, key=key_order):
        number = parse_key(key)[0]
        if number not in modelled:
            warnings.append(f"AU {number} (from the blendshapes): not modelled, ignored")
            continue
        keys.append(key)
    if not keys:
        raise TrackFileError(f"{path}:1: no blendshape column that maps to an AU")
    values = np.stack([np.clip(columns[k], 0.0, 1.0) for k in keys], axis=1)
    return AUTrack(
        times=curves.times,
        keys=tuple(keys),
        values=values.astype(np.float32),
        warnings=tuple(dict.fromkeys(warnings)),
        source=source,
    )


def from_aus(au_keys: Sequence[str], au_values: np.ndarray) -> np.ndarray:
    """Blendshape weights ``(T, 52)`` in ``ARKIT_NAMES`` order from AU intensities.

    Parameters
    ----------
    au_keys : (A,) str
        AU keys, ``"12"``, ``"AU12"``, ``"L12"`` or ``"R12"``.
    au_values : (T, A) float
        Intensities in [0, 1].
    """
    values = np.asarray(au_values, np.float64).reshape(-1, len(au_keys))
    by_side: dict[tuple[int, str], np.ndarray] = {}
    for key, column in zip(au_keys, values.T, strict=True):
        text = str(key).upper().removeprefix("AU")
        side = text[0] if text[0] in "LR" else ""
        slot = (int(text[len(side) :]), side)
        by_side[slot] = by_side.get(slot, 0.0) + column
    zero = np.zeros(len(values))

    def amount(number: int, side: str) -> np.ndarray:
        both = by_side.get((number, ""), zero)
        if side:
            return both + by_side.get((number, side), zero)
        return both + (by_side.get((number, "L"), zero) + by_side.get((number, "R"), zero)) / 2

    out = np.zeros((len(values), len(ARKIT_NAMES)))
    for b, name in enumerate(ARKIT_NAMES):
        for number, coefficient in EXPORT.get(name, {}).items():
            out[:, b] += coefficient * amount(number, _side(name))
    return np.clip(out, 0.0, 1.0)


def head_angles(au_keys: Sequence[str], au_values: np.ndarray) -> np.ndarray:
    """Head yaw, pitch, roll ``(T, 3)`` radians (``HEAD_AUS`` signs) from AUs 51-56,
    at the angles of ``pipeline.motion.channels``."""
    values = np.asarray(au_values, np.float64).reshape(-1, len(au_keys))
    column = {str(k).upper().removeprefix("AU"): values[:, i] for i, k in enumerate(au_keys)}
    zero = np.zeros(len(values))
    limits = (channels.HEAD_TURN, channels.HEAD_NOD, channels.HEAD_TILT)
    return np.stack(
        [
            limit * (column.get(str(plus), zero) - column.get(str(minus), zero))
            for (_, plus, minus), limit in zip(HEAD_AUS, limits, strict=True)
        ],
        axis=1,
    )


def timecode(seconds: float, fps: float = 60.0) -> str:
    """Live Link Face's ``HH:MM:SS:FF.mmm``: ``FF`` whole frames at ``fps`` within the
    second, ``.mmm`` thousandths of the next frame."""
    whole_seconds = math.floor(seconds)
    millis = round((seconds - whole_seconds) * fps * 1000.0)
    if millis >= round(fps * 1000.0):  # rounding reached the next second
        whole_seconds, millis = whole_seconds + 1, 0
    frame, fraction = divmod(millis, 1000)
    hours, rest = divmod(whole_seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours % 24:02d}:{minutes:02d}:{secs:02d}:{frame:02d}.{fraction:03d}"


def live_link_csv(
    times: np.ndarray, weights: np.ndarray, head: np.ndarray | None = None, fps: float = 60.0
) -> str:
    """A Live Link Face-style CSV: header ``Timecode,BlendShapeCount,`` + ``LIVE_LINK_COLUMNS``.

    Parameters
    ----------
    times : (T,) float
        Seconds from the first row.
    weights : (T, 52) float
        Blendshape weights in ``ARKIT_NAMES`` order.
    head : (T, 3) float, optional
        Head yaw, pitch, roll in radians (eye rotations are written as 0).
    fps : float
        Frame rate of the timecode's frame field.
    """
    weights = np.asarray(weights, np.float64)
    index = {name: i for i, name in enumerate(ARKIT_NAMES)}
    order = [index[c[0].lower() + c[1:]] for c in LIVE_LINK_COLUMNS[: len(ARKIT_NAMES)]]
    rotations = np.zeros((len(weights), len(HEAD_COLUMNS)))
    if head is not None:
        rotations[:, :3] = head
    lines = [",".join(("Timecode", "BlendShapeCount") + LIVE_LINK_COLUMNS)]
    for t, row, rotation in zip(times, weights[:, order], rotations, strict=True):
        cells = [f"{v:.6f}" for v in row] + [f"{v:.6f}" for v in rotation]
        lines.append(",".join([timecode(float(t), fps), str(len(LIVE_LINK_COLUMNS)), *cells]))
    return "\n".join(lines) + "\n"


def export_csv(times: np.ndarray, au_keys: Sequence[str], au_values: np.ndarray) -> str:
    """The Live Link Face-style CSV (``live_link_csv``) of AU intensities ``(T, A)`` at
    ``times``: their blendshape weights (``from_aus``) and head angles (``head_angles``)."""
    return live_link_csv(times, from_aus(au_keys, au_values), head_angles(au_keys, au_values))
