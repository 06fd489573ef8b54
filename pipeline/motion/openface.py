"""OpenFace ``FeatureExtraction`` CSVs (and FACSvatar's re-saves) -> ``AUTrack``.

With ``head_pose``, pose and gaze columns become AUs (``HEAD_POSE``). Signs, for a
subject facing a non-mirrored camera (OpenFace's camera frame: x right in the image,
y down, z away from the camera):

===============  =================================  =================
column           positive means                     AU (+ / -)
===============  =================================  =================
``pose_Ry``      head turns to the subject's right  52 / 51
``pose_Rx``      head tips down                     54 / 53
``pose_Rz``      head tilts to the subject's left   55 / 56
``gaze_angle_x`` eyes turn to the subject's left    61 / 62
``gaze_angle_y`` eyes turn down                     64 / 63
===============  =================================  =================

(Head yaw and horizontal gaze have opposite signs for the same direction in OpenFace's
output; the table follows the file, not symmetry.)
"""

from __future__ import annotations

import csv
import re
from collections.abc import Collection, Sequence
from pathlib import Path

import numpy as np

from pipeline.motion.trackfile import MAX_CSV_BYTES, accepted, csv_table, float_cells, read_text
from pipeline.motion.tracks import AU_NUMBERS, AUTrack, TrackFileError, key_order

HEAD_POSE = (
    # (column, AU for a positive angle, AU for a negative angle, head or gaze)
    # OpenFace's camera frame: x to the image right, y down, z away from the camera;
    # pose_R* rotate the face (which looks along -z at the camera). A non-mirrored
    # video shows the subject's left on the image right.
    ("pose_Ry", "52", "51", "head"),  # +Ry turns the face toward the image left = subject's right
    ("pose_Rx", "54", "53", "head"),  # +Rx tips the face toward +y = down
    ("pose_Rz", "55", "56", "head"),  # +Rz moves the crown toward the image right = subject's left
    ("gaze_angle_x", "61", "62", "gaze"),  # atan2(gx, -gz) > 0: eyes toward the subject's left
    ("gaze_angle_y", "64", "63", "gaze"),  # atan2(gy, -gz) > 0: eyes down (y is down)
)
"""Pose and gaze columns -> (column, AU if positive, AU if negative, ``head`` or ``gaze``)."""

_OPENFACE_AU = re.compile(r"^AU(?P<number>[0-9]+)_(?P<kind>[rc])$")


def _openface_rows(path: Path, text: str) -> tuple[list[str], np.ndarray, list[int], bool]:
    """Header names, the ``(N, C) float64`` cells, each row's line number, padded dialect."""
    table = csv_table(path, text)
    # 2.0/2.1 pad with ", " (and pad cells with spaces); 2.2 does not. Stripping every
    # cell reads both, and FACSvatar's re-saved CSVs too. A ", " inside a quoted name
    # is no padding.
    padded = any(cell.startswith(" ") for cell in next(csv.reader([table.header_text]))[1:])
    if "timestamp" not in table.names:
        raise TrackFileError(
            f"{path}:{table.header_line}: no 'timestamp' column; is this an OpenFace"
            " FeatureExtraction CSV?"
        )
    cells = [float_cells(path, table.names, line, row) for line, row in table.rows]
    return table.names, np.array(cells, dtype=np.float64), table.lines, padded


def _first_face(
    cells: np.ndarray, col: dict[str, int], lines: list[int], warnings: list[str]
) -> tuple[np.ndarray, list[int]]:
    """The rows of face 0 (of the lowest ``face_id`` without one), and their lines."""
    if "face_id" not in col:
        return cells, lines
    faces = np.unique(cells[:, col["face_id"]])
    if len(faces) <= 1:
        return cells, lines
    chosen = 0.0 if 0.0 in faces else float(faces.min())
    listed = ", ".join(f"{f:g}" for f in faces)
    warnings.append(f"{len(faces)} faces (face_id {listed}): using face_id {chosen:g}")
    keep = cells[:, col["face_id"]] == chosen
    return cells[keep], [n for n, k in zip(lines, keep, strict=True) if k]


def _timestamps(path: Path, cells: np.ndarray, col: dict[str, int], lines: list[int]) -> np.ndarray:
    """The ``timestamp`` column, finite and increasing row by row."""
    times = cells[:, col["timestamp"]]
    if not np.all(np.isfinite(times)):
        bad = int(np.flatnonzero(~np.isfinite(times))[0])
        raise TrackFileError(f"{path}:{lines[bad]}: timestamp is not finite")
    backwards = np.flatnonzero(np.diff(times) <= 0)
    if len(backwards):
        k = int(backwards[0]) + 1
        raise TrackFileError(
            f"{path}:{lines[k]}: timestamp {times[k]:g} s is not after the previous"
            f" row's {times[k - 1]:g} s"
        )
    return times


def _good_rows(
    path: Path,
    cells: np.ndarray,
    col: dict[str, int],
    lines: list[int],
    min_confidence: float,
    warnings: list[str],
) -> np.ndarray:
    """``(N,) bool``: the rows the tracker found the face in with enough confidence."""
    good = np.ones(len(cells), dtype=bool)
    if "success" in col:
        good &= cells[:, col["success"]] != 0
    if "confidence" in col:
        good &= cells[:, col["confidence"]] >= min_confidence
    if "success" not in col and "confidence" not in col:
        warnings.append("no success/confidence columns: every row is used")
    if not good.any():
        raise TrackFileError(
            f"{path}:{lines[0]}: no row has success != 0 and confidence >= {min_confidence:g}"
        )
    if not good.all():
        warnings.append(
            f"{int((~good).sum())} of {len(good)} rows skipped (success == 0 or confidence <"
            f" {min_confidence:g}): values interpolated over them"
        )
    return good


def _divisor(
    cells: np.ndarray, good: np.ndarray, intensity: list[int], scale: str, warnings: list[str]
) -> float:
    """What the ``_r`` columns (indices ``intensity``) are divided by: 5 for 0-5, else 1."""
    if scale == "0-5":
        return 5.0
    if scale != "auto" or not intensity:
        return 1.0
    largest = float(np.nanmax(cells[good][:, intensity]))
    detected = "0-5" if largest > 1.0 else "0-1"
    warnings.append(f"intensity scale: auto-detected {detected} (largest AU_r value {largest:g})")
    return 5.0 if largest > 1.0 else 1.0


def _au_columns(
    cells: np.ndarray,
    col: dict[str, int],
    good: np.ndarray,
    accepted_aus: Collection[int],
    scale: str,
    warnings: list[str],
) -> tuple[list[str], list[np.ndarray]]:
    """AU keys and their ``(N,)`` intensities from the ``AUxx_r`` (else ``AUxx_c``) columns."""
    aus: dict[int, dict[str, int]] = {}
    for name, c in col.items():
        match = _OPENFACE_AU.match(name)
        if match:
            aus.setdefault(int(match["number"]), {})[match["kind"]] = c
    intensity = [kinds["r"] for kinds in aus.values() if "r" in kinds]
    divisor = _divisor(cells, good, intensity, scale, warnings)
    keys: list[str] = []
    columns: list[np.ndarray] = []
    clipped: list[str] = []
    for au in sorted(aus):
        label = f"AU{au:02d}"
        if au not in AU_NUMBERS or au not in accepted_aus:
            warnings.append(f"{label}: not modelled, ignored")
            continue
        kinds = aus[au]
        if "r" in kinds:
            values = cells[:, kinds["r"]] / divisor
            if np.nanmax(values[good]) > 1.0:
                clipped.append(label)
        else:
            warnings.append(f"{label}: only presence ({label}_c) in the file, used as 0/1")
            values = (cells[:, kinds["c"]] > 0.5).astype(np.float64)
        keys.append(str(au))
        columns.append(values)
    if clipped:
        warnings.append(f"{', '.join(clipped)}: intensities above 1 for scale {scale}, clipped")
    return keys, columns


def _pose_columns(
    cells: np.ndarray,
    col: dict[str, int],
    accepted_aus: Collection[int],
    full_deg: dict[str, float],
    warnings: list[str],
) -> tuple[list[str], list[np.ndarray]]:
    """AU keys 51-64 and their ``(N,)`` intensities from ``HEAD_POSE``'s columns, each
    direction scaled so that ``full_deg["head"]`` or ``full_deg["gaze"]`` is 1."""
    keys: list[str] = []
    columns: list[np.ndarray] = []
    for name, positive, negative, kind in HEAD_POSE:
        if name not in col:
            warnings.append(f"{name}: no such column, AUs {positive}/{negative} left out")
            continue
        ratio = np.degrees(cells[:, col[name]]) / full_deg[kind]
        for key, signed in ((positive, ratio), (negative, -ratio)):
            if int(key) not in accepted_aus:
                warnings.append(f"{name}: AU{key} not modelled, ignored")
                continue
            keys.append(key)
            columns.append(signed)
    return keys, columns


def _interpolated(
    path: Path, times: np.ndarray, columns: Sequence[np.ndarray], good: np.ndarray, line: int
) -> np.ndarray:
    """``(N, A)`` columns with the rows not good (or not finite) interpolated over."""
    values = np.stack(columns, axis=1)
    good_rows = good & np.all(np.isfinite(values), axis=1)
    if not good_rows.any():
        raise TrackFileError(f"{path}:{line}: no row with finite AU values")
    for a in range(values.shape[1]):
        values[~good_rows, a] = np.interp(times[~good_rows], times[good_rows], values[good_rows, a])
    return values


def load_openface_csv(
    path: str | Path,
    *,
    modelled: Collection[int] | None = None,
    scale: str = "auto",
    min_confidence: float = 0.8,
    head_pose: bool = False,
    full_angle_deg: float = 30.0,
    full_gaze_deg: float = 25.0,
) -> AUTrack:
    """An OpenFace ``FeatureExtraction`` CSV (or a FACSvatar re-save) as an AU track.

    Reads OpenFace 2.0/2.1 (``", "`` separators, padded cells), 2.2 (plain commas)
    and older files without ``face_id``. Intensities come from ``AUxx_r``; an AU
    with only ``AUxx_c`` uses its presence as 0/1 (warned). Rows with ``success ==
    0`` or ``confidence < min_confidence`` are kept at their timestamps but their
    values are interpolated from the good rows around them (ends held). With
    several faces, face 0 is used (warned).

    With ``head_pose``, pose and gaze become AUs 51-64 with the module docstring's
    signs, each direction scaled so that ``full_angle_deg`` (head) or ``full_gaze_deg``
    (gaze) is 1.0, clipped.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    modelled : collection of int, optional
        AU numbers the rig models; None accepts every AU number 1-64.
    scale : {"auto", "0-5", "0-1"}
        Intensity range of the ``_r`` columns: OpenFace writes 0-5, FACSvatar 0-1.
        ``auto`` picks 0-5 if any ``_r`` value exceeds 1, and says so in a warning.
    min_confidence : float
        Rows below this tracker confidence are skipped and interpolated over.
    head_pose : bool
        Also map pose and gaze columns to AUs 51-56 and 61-64.
    full_angle_deg, full_gaze_deg : float
        Head rotation and gaze angle, degrees, that give intensity 1.0.

    Returns
    -------
    AUTrack
        ``times (N,)`` the timestamps of face 0's rows, ``values (N, A)``.
    """
    path = Path(path)
    if scale not in ("auto", "0-5", "0-1"):
        raise ValueError(f"scale must be 'auto', '0-5' or '0-1', got {scale!r}")
    if not (full_angle_deg > 0 and full_gaze_deg > 0):
        raise ValueError("full_angle_deg and full_gaze_deg must be > 0")
    warnings: list[str] = []
    names, cells, lines, padded = _openface_rows(path, read_text(path, MAX_CSV_BYTES))
    col = {name: c for c, name in enumerate(names)}
    cells, lines = _first_face(cells, col, lines, warnings)
    times = _timestamps(path, cells, col, lines)
    good = _good_rows(path, cells, col, lines, min_confidence, warnings)
    aus = accepted(modelled)
    keys, columns = _au_columns(cells, col, good, aus, scale, warnings)
    if head_pose:
        full = {"head": full_angle_deg, "gaze": full_gaze_deg}
        pose_keys, pose_columns = _pose_columns(cells, col, aus, full, warnings)
        keys, columns = keys + pose_keys, columns + pose_columns
    if not keys:
        raise TrackFileError(f"{path}:{lines[0]}: no AU columns (AUxx_r or AUxx_c)")
    values = _interpolated(path, times, columns, good, lines[0])
    order = sorted(range(len(keys)), key=lambda a: key_order(keys[a]))
    dialect = ("padded" if padded else "unpadded") + ("" if "face_id" in col else ", no face_id")
    return AUTrack(
        times=times,
        keys=tuple(keys[a] for a in order),
        values=np.clip(values[:, order], 0.0, 1.0).astype(np.float32),
        warnings=tuple(warnings),
        source=f"OpenFace CSV ({dialect}) {path}",
    )
