"""Expression importers: FACSHuman .facs/.fani, OpenFace, Live Link Face and MediaPipe
files, the dispatch by suffix and header, and resampling to frames.

Expected values are worked out by hand from the numbers in ``tests/data/``; the
comments quote the cells they come from.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

from pipeline.motion import facshuman, importers, openface, tracks
from pipeline.motion.timeline import frame_times
from pipeline.motion.tracks import AUTrack, TrackFileError, resample

DATA = Path(__file__).resolve().parents[1] / "data"
RIG_AUS = {1, 2, 4, 5, 6, 7, 12, 15, 25, 26, 43, 45}


def values_by_key(track: AUTrack, row: int = 0) -> dict[str, float]:
    return {key: float(v) for key, v in zip(track.keys, track.values[row], strict=True)}


def at(track: AUTrack, key: str, t: float) -> float:
    return float(resample(track, np.array([t]))[0, track.keys.index(key)])


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --------------------------------------------------------------------------- keys, track


def test_key_parse_round_trips_normalised_keys():
    assert tracks.parse_key("L12") == (12, "L")
    assert tracks.parse_key("51") == (51, "")
    assert tracks.au_key(43, "R") == "R43"
    for bad in ("012", "AU12", "12_a", "65", "0", "l12"):
        with pytest.raises(ValueError):
            tracks.parse_key(bad)


def test_track_rejects_bad_shapes_and_ranges():
    with pytest.raises(ValueError, match="values must be"):
        AUTrack(np.zeros(2), ("12",), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        AUTrack(np.zeros(1), ("12",), np.full((1, 1), 1.5))
    with pytest.raises(ValueError, match="non-decreasing"):
        AUTrack(np.array([1.0, 0.0]), ("12",), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="repeat"):
        AUTrack(np.array([0.0, 1.0, 1.0, 1.0]), ("12",), np.zeros((4, 1)))
    track = AUTrack(np.zeros(1), ("12",), np.full((1, 1), 0.5))
    with pytest.raises(ValueError):
        track.values[0, 0] = 1.0  # read-only, like every cached array


# --------------------------------------------------------------------------- .facs


def test_facs_maps_plain_sided_alternative_and_descriptive_targets():
    track = facshuman.load_facs(DATA / "smile.facs")
    assert track.times.tolist() == [0.0]
    assert track.keys == ("4", "6", "12", "L12", "19", "25", "26", "R43")
    expected = {
        "4": 0.45,  # max("4_a": 0.3, "4_b": 0.45)
        "6": 0.6,
        "12": 0.7,  # max("12": 0.7, "12_b": 0.5)
        "L12": 0.2,  # sided, kept apart from the bilateral key
        "19": 0.25,  # "19_tongue_show" with every AU accepted: its base AU
        "25": 0.35,  # "25_b" alone
        "26": 0.4,  # "26_tongue_out"
        "R43": 0.1,
    }
    assert values_by_key(track) == pytest.approx(expected)
    assert "12, 12_b: alternatives merged into key '12' (maximum)" in track.warnings
    assert "4_a, 4_b: alternatives merged into key '4' (maximum)" in track.warnings
    assert "26_tongue_out: taken as AU26; 'tongue_out' is not modelled" in track.warnings
    assert "neutral_eyes: unknown target name, ignored" in track.warnings


def test_facs_warns_about_targets_the_rig_does_not_model():
    track = facshuman.load_facs(DATA / "smile.facs", modelled=RIG_AUS - {26})
    assert track.keys == ("4", "6", "12", "L12", "25", "R43")
    assert "26_tongue_out: not modelled, ignored" in track.warnings
    assert "19_tongue_show: not modelled, ignored" in track.warnings
    assert values_by_key(track)["12"] == pytest.approx(0.7)


def test_facs_clips_weights_and_rejects_non_numbers(tmp_path):
    track = facshuman.load_facs(write(tmp_path, "a.facs", '{"12": 1.3, "1": -0.2}'))
    assert values_by_key(track) == {"1": 0.0, "12": 1.0}
    assert "12: 1.3 outside [0, 1], clipped" in track.warnings
    path = write(tmp_path, "b.facs", '{\n  "6": 0.5,\n  "12": "high"\n}\n')
    with pytest.raises(
        TrackFileError, match=rf"^{re.escape(str(path))}:3: 12: weight must be a number"
    ):
        facshuman.load_facs(path)


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ('{\n  "6": 0.5,\n  "12": 0.7,,\n}\n', 3),  # stray comma
        ('{\n  "6": 0.5\n', 3),  # truncated file
        ('[["12", 0.7]]', 1),  # not an object
    ],
)
def test_facs_malformed_file_names_path_and_line(tmp_path, text, line):
    path = write(tmp_path, "bad.facs", text)
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:{line}:"):
        facshuman.load_facs(path)


# --------------------------------------------------------------------------- .fani


def test_fani_piecewise_shape_is_exact_at_breakpoints_and_midpoints():
    # AU45, one event on a 2 s clip: 0 at 0.2 s, 1 over 0.3-0.4 s, 0 at 0.5 s.
    track = facshuman.load_fani(DATA / "blink_smile.fani", clip_seconds=2.0)
    assert track.keys == ("12", "45")
    assert track.warnings == ()
    for t, value in [(0.0, 0), (0.2, 0), (0.25, 0.5), (0.3, 1), (0.35, 1), (0.4, 1),
                     (0.45, 0.5), (0.5, 0), (1.0, 0)]:  # fmt: skip
        assert at(track, "45", t) == pytest.approx(value, abs=1e-6), t


def test_fani_overlapping_events_are_averaged():
    # AU12 event 0: 0 at 0 s -> 0.8 over 0.5-1.2 s -> 0.2 at 1.8 s.
    # AU12 event 1: 0.2 at 1.0 s -> 0.6 over 1.2-1.4 s -> 0.4 at 2.0 s (the clip end).
    track = facshuman.load_fani(DATA / "blink_smile.fani", clip_seconds=2.0)

    def e0_late(t: float) -> float:  # event 0 after its apex
        return 0.8 - (t - 1.2) / 0.6 * 0.6

    def e1_late(t: float) -> float:  # event 1 after its apex
        return 0.6 - (t - 1.4) / 0.6 * 0.2

    expected = {
        0.25: 0.4,  # event 0 alone, half-way up
        0.5: 0.8,
        0.999: 0.8,  # just before event 1 starts
        1.0: (0.8 + 0.2) / 2,  # event 1 starts at 0.2: the average steps down
        1.1: (0.8 + 0.4) / 2,
        1.2: (0.8 + 0.6) / 2,
        1.3: (e0_late(1.3) + 0.6) / 2,
        1.4: (e0_late(1.4) + 0.6) / 2,
        1.8: e1_late(1.8),  # event 0 has ended: event 1 alone
        1.9: e1_late(1.9),
        2.0: 0.4,  # closed at the clip end, and held after it
        3.0: 0.4,
    }
    for t, value in expected.items():
        assert at(track, "12", t) == pytest.approx(value, abs=1e-6), t
    # The steps are exact: the value just before 1.8 s averages both events.
    assert at(track, "12", 1.8 - 1e-9) == pytest.approx((0.2 + e1_late(1.8)) / 2, abs=1e-6)


def test_fani_merged_alternatives_keep_the_crossing_exact(tmp_path):
    rising = dict(image_start=0.0, apex_start=1.0, apex_stop=1.0, image_stop=1.0,
                  intensity_start=0.0, apex_intensity_start=1.0,
                  apex_intensity_stop=1.0, intensity_stop=1.0)  # fmt: skip
    falling = dict(rising, intensity_start=1.0, apex_intensity_start=0.0,
                   apex_intensity_stop=0.0, intensity_stop=0.0)  # fmt: skip
    data = {"12_a": {"0": rising}, "12_b": {"0": falling}, "26_tongue_out": "not events"}
    path = write(tmp_path, "alt.fani", json.dumps(data))
    track = facshuman.load_fani(path, clip_seconds=1.0, modelled=RIG_AUS - {26})
    assert track.keys == ("12",)
    assert "26_tongue_out: not modelled, ignored" in track.warnings
    # max(t, 1 - t): a V with its kink at 0.5 s, which the corners alone would miss.
    for t in (0.0, 0.25, 0.5, 0.75, 1.0):
        assert at(track, "12", t) == pytest.approx(max(t, 1 - t), abs=1e-6), t


@pytest.mark.parametrize(
    ("event", "reason"),
    [
        ({"image_start": 0.1}, "missing apex_start"),
        (
            {
                "image_start": 0.5,
                "apex_start": 0.2,
                "apex_stop": 0.6,
                "image_stop": 0.8,
                "intensity_start": 0,
                "apex_intensity_start": 1,
                "apex_intensity_stop": 1,
                "intensity_stop": 0,
            },
            "need 0 <= image_start <= apex_start",
        ),  # fmt: skip
        (
            {
                "image_start": 0.1,
                "apex_start": 0.2,
                "apex_stop": 0.6,
                "image_stop": 0.8,
                "intensity_start": 0,
                "apex_intensity_start": "max",
                "apex_intensity_stop": 1,
                "intensity_stop": 0,
            },
            "apex_intensity_start: must be a number",
        ),  # fmt: skip
    ],
)
def test_fani_malformed_event_names_path_line_and_event(tmp_path, event, reason):
    text = '{\n  "45": {\n    "blink": ' + json.dumps(event) + "\n  }\n}\n"
    path = write(tmp_path, "bad.fani", text)
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:3: 45\.blink.*{reason}"):
        facshuman.load_fani(path, clip_seconds=2.0)


# --------------------------------------------------------------------------- OpenFace

AU12_2_1 = {  # (row, timestamp, AU12_r cell) from openface_2.1.csv, row = data row 0-based
    0: (0.000, 0.00),
    8: (0.267, 1.20),
    9: (0.300, 1.35),
    12: (0.400, 1.80),
    14: (0.467, 2.10),
    16: (0.533, 2.40),
    29: (0.967, 3.50),
}


def test_openface_2_1_padded_dialect_reads_intensities_over_five():
    track = openface.load_openface_csv(DATA / "openface_2.1.csv")
    assert track.source.startswith("OpenFace CSV (padded)")
    assert len(track.times) == 30
    assert track.keys == tuple(str(n) for n in (1, 2, 4, 5, 6, 7, 9, 10, 12, 14, 15, 17,
                                                20, 23, 25, 26, 28, 45))  # fmt: skip
    for row, (timestamp, cell) in AU12_2_1.items():
        assert track.times[row] == pytest.approx(timestamp)
        assert track.column("12")[row] == pytest.approx(cell / 5), row
    assert track.column("45")[20] == pytest.approx(3.00 / 5)  # the blink, line 22
    assert track.column("1")[0] == pytest.approx(0.40 / 5)
    assert "intensity scale: auto-detected 0-5 (largest AU_r value 3.5)" in track.warnings
    assert "AU28: only presence (AU28_c) in the file, used as 0/1" in track.warnings
    # AU28_c is 1 on frames 6-9 (lines 7-10) only.
    assert np.flatnonzero(track.column("28")).tolist() == [5, 6, 7, 8]


def test_openface_skipped_rows_are_interpolated():
    # Lines 12-13 (rows 10, 11) have success 0 and zeros; line 17 (row 15) has
    # confidence 0.55 and 4.90 everywhere. None of that may reach the track.
    track = openface.load_openface_csv(DATA / "openface_2.1.csv")
    assert "3 of 30 rows skipped (success == 0 or confidence < 0.8):" in track.warnings[0]
    au12 = track.column("12")
    t9, t12 = AU12_2_1[9][0], AU12_2_1[12][0]
    for row, t in ((10, 0.333), (11, 0.367)):
        expected = (1.35 + (t - t9) / (t12 - t9) * (1.80 - 1.35)) / 5
        assert au12[row] == pytest.approx(expected, abs=1e-6), row
    assert au12[15] == pytest.approx((2.10 + 2.40) / 2 / 5, abs=1e-6)  # 0.500 s is mid-way
    assert track.column("45")[15] == 0.0
    # With a lower threshold the low-confidence garbage row is used as it stands.
    lax = openface.load_openface_csv(DATA / "openface_2.1.csv", min_confidence=0.5)
    assert lax.column("12")[15] == pytest.approx(4.90 / 5)


def test_openface_resampled_to_24_fps_follows_the_smile_ramp():
    # AU12_r = 0.15 * frame at 30 fps until 3.5, i.e. AU12 = 0.9 * t until t = 0.78 s.
    track = openface.load_openface_csv(DATA / "openface_2.1.csv")
    times = frame_times(24, 24.0)
    values = resample(track, times)
    assert values.shape == (24, len(track.keys)) and values.dtype == np.float32
    ramp = times <= 0.75
    # Tolerance: timestamps are rounded to 1 ms and cells to 0.01.
    np.testing.assert_allclose(values[ramp, track.keys.index("12")], 0.9 * times[ramp], atol=2e-3)
    assert values[12, track.keys.index("12")] == pytest.approx(0.45, abs=1e-6)  # t = 0.5 s
    assert values[-1, track.keys.index("12")] == pytest.approx(3.5 / 5)  # held past the end
    # Frame 16 is t = 0.6667 s, between rows 19 (0.633 s, AU45 1.50) and 20 (0.667 s, 3.00).
    expected = (1.50 + (2 / 3 - 0.633) / (0.667 - 0.633) * (3.00 - 1.50)) / 5
    assert values[16, track.keys.index("45")] == pytest.approx(expected, abs=1e-5)


def test_openface_2_2_unpadded_and_old_without_face_id_read_the_same():
    new = openface.load_openface_csv(DATA / "openface_2.2.csv")
    old = openface.load_openface_csv(DATA / "openface_old.csv")
    padded = openface.load_openface_csv(DATA / "openface_2.1.csv")
    assert new.source.startswith("OpenFace CSV (unpadded)")
    assert old.source.startswith("OpenFace CSV (padded, no face_id)")
    assert new.keys == old.keys == padded.keys
    # Same frames, same numbers (the 2.2 file holds 24 of them, the old one 12).
    np.testing.assert_allclose(new.values[:20], padded.values[:20], atol=1e-6)
    np.testing.assert_array_equal(old.times, padded.times[:12])
    # The old file ends on two failed rows (lines 12-13): the last good value is held.
    assert old.column("12")[10:].tolist() == pytest.approx([1.35 / 5] * 2)
    np.testing.assert_allclose(old.values[:10], padded.values[:10], atol=1e-6)


def test_openface_facsvatar_csv_is_detected_as_unit_scale():
    track = openface.load_openface_csv(DATA / "facsvatar.csv")
    assert "intensity scale: auto-detected 0-1 (largest AU_r value 0.69)" in track.warnings
    assert "28" not in track.keys  # FACSvatar drops the _c columns
    assert track.column("12")[8] == pytest.approx(0.24)  # line 10: 1.20 / 5 stored as 0.24
    forced = openface.load_openface_csv(DATA / "facsvatar.csv", scale="0-5")
    assert forced.column("12")[8] == pytest.approx(0.24 / 5)
    assert not any(w.startswith("intensity scale") for w in forced.warnings)


def test_openface_head_pose_signs_follow_the_documented_convention():
    track = openface.load_openface_csv(
        DATA / "openface_2.1.csv", head_pose=True, modelled=RIG_AUS | set(range(51, 65))
    )
    first, last = values_by_key(track, 0), values_by_key(track, 29)
    # Line 2: pose_Ry -0.05 rad = -2.86 deg -> head turned to the subject's left (AU51).
    assert first["51"] == pytest.approx(math.degrees(0.05) / 30, abs=1e-6)
    assert first["52"] == 0.0
    # Line 31: pose_Ry +0.24 rad -> turned right (AU52); pose_Rx -0.116 rad -> head up (AU53).
    assert last["52"] == pytest.approx(math.degrees(0.24) / 30, abs=1e-6)
    assert last["51"] == 0.0
    assert last["53"] == pytest.approx(math.degrees(0.116) / 30, abs=1e-6)
    assert last["54"] == 0.0
    # pose_Rz +0.05 rad everywhere -> crown toward the subject's left (AU55).
    assert last["55"] == pytest.approx(math.degrees(0.05) / 30, abs=1e-6)
    assert last["56"] == 0.0
    # gaze_angle_x -0.1 rad at first -> eyes right (AU62); +0.2182 rad at the end -> left (AU61).
    assert first["62"] == pytest.approx(math.degrees(0.1) / 25, abs=1e-6)
    assert last["61"] == pytest.approx(math.degrees(0.2182) / 25, abs=1e-6)
    assert first["61"] == last["62"] == 0.0
    # gaze_angle_y -0.05 rad (y is down in the image) -> eyes up (AU63).
    assert first["63"] == pytest.approx(math.degrees(0.05) / 25, abs=1e-6)
    assert first["64"] == 0.0
    # Failed rows are interpolated for pose too: row 10 lies between rows 9 and 12.
    ry = np.interp(0.333, [0.300, 0.400], [0.04, 0.07])
    assert values_by_key(track, 10)["52"] == pytest.approx(math.degrees(ry) / 30, abs=1e-5)


def test_openface_head_pose_scale_clips_at_full_angle():
    track = openface.load_openface_csv(
        DATA / "openface_2.1.csv", head_pose=True, full_angle_deg=10.0, full_gaze_deg=5.0
    )
    last = values_by_key(track, 29)
    assert last["52"] == 1.0  # 13.75 deg > 10 deg
    assert last["61"] == 1.0  # 12.5 deg > 5 deg
    assert last["53"] == pytest.approx(math.degrees(0.116) / 10, abs=1e-6)


def test_openface_unmodelled_aus_and_second_face_are_warned(tmp_path):
    lines = (DATA / "openface_2.2.csv").read_text().splitlines()
    # A second face (face_id 1) on every frame, smiling fully: it must not leak in.
    other = [
        ",".join(c if i != 1 else "1" for i, c in enumerate(line.split(","))) for line in lines[1:]
    ]
    other = [line.replace("0.00,", "4.00,") for line in other]
    interleaved = [lines[0]] + [row for pair in zip(lines[1:], other, strict=True) for row in pair]
    path = write(tmp_path, "two_faces.csv", "\n".join(interleaved) + "\n")
    track = openface.load_openface_csv(path, modelled=RIG_AUS)
    assert "2 faces (face_id 0, 1): using face_id 0" in track.warnings
    assert "AU28: not modelled, ignored" in track.warnings
    assert "AU09: not modelled, ignored" in track.warnings
    assert "9" not in track.keys and "28" not in track.keys
    single = openface.load_openface_csv(DATA / "openface_2.2.csv", modelled=RIG_AUS)
    np.testing.assert_array_equal(track.values, single.values)


@pytest.mark.parametrize("name", ["openface_2.1.csv", "openface_2.2.csv"])
def test_openface_quoted_cells_may_hold_commas(tmp_path, name):
    # A spreadsheet's re-save quotes cells: a column name with a comma in it, numbers in
    # quotes, after OpenFace's ", " (2.1) or "," (2.2) separator.
    rows = (DATA / name).read_text().splitlines()
    sep = ", " if name == "openface_2.1.csv" else ","
    quoted = [rows[0].replace("timestamp", '"timestamp"') + sep + '"note, free text"']
    quoted += [sep.join(['"' + c + '"' for c in row.split(sep)] + ['"1.5"']) for row in rows[1:]]
    track = openface.load_openface_csv(write(tmp_path, name, "\n".join(quoted) + "\n"))
    plain = openface.load_openface_csv(DATA / name)
    assert track.source.split(")")[0] == plain.source.split(")")[0]
    assert track.keys == plain.keys and track.warnings == plain.warnings
    np.testing.assert_array_equal(track.values, plain.values)
    np.testing.assert_array_equal(track.times, plain.times)


@pytest.mark.parametrize(
    ("edit", "line", "reason"),
    [
        (lambda rows: rows.__setitem__(4, rows[4] + ", 0.5"), 5, "expected 48 cells, found 49"),
        (
            lambda rows: rows.__setitem__(6, rows[6].replace("0.98", "n/a", 1)),
            7,
            "column 'confidence': not a number: 'n/a'",
        ),  # fmt: skip
        (
            lambda rows: rows.__setitem__(0, rows[0].replace("timestamp", "time")),
            1,
            "no 'timestamp' column",
        ),  # fmt: skip
        (
            lambda rows: rows.__setitem__(3, rows[3].replace(", 0.067,", ", 0.010,")),
            4,
            "timestamp 0.01 s is not after",
        ),  # fmt: skip
    ],
)
def test_openface_malformed_file_names_path_and_line(tmp_path, edit, line, reason):
    rows = (DATA / "openface_2.1.csv").read_text().splitlines()
    edit(rows)
    path = write(tmp_path, "bad.csv", "\n".join(rows) + "\n")
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}:{line}: .*{reason}"):
        openface.load_openface_csv(path)


# --------------------------------------------------------------------------- dispatch


def test_load_track_picks_the_importer_by_suffix(tmp_path):
    assert importers.load_track(DATA / "smile.facs").keys[0] == "4"
    assert importers.load_track(DATA / "blink_smile.fani", clip_seconds=2.0).keys == ("12", "45")
    assert len(importers.load_track(DATA / "facsvatar.csv").times) == 24
    with pytest.raises(TrackFileError, match="unknown expression source format"):
        importers.load_track(write(tmp_path, "pose.bvh", "HIERARCHY"))


# --------------------------------------------------------------------------- hostile files

FANI_EVENT = (
    '{"image_start": 0.1, "apex_start": 0.2, "apex_stop": 0.3, "image_stop": 0.4, '
    '"intensity_start": 0, "apex_intensity_start": 1, "apex_intensity_stop": 1, '
    '"intensity_stop": 0}'
)
HOSTILE_FILES = {
    "deep JSON": ("x.facs", "[" * 100_000 + "]" * 100_000, ":1: invalid JSON: nested too deeply"),
    "5000-digit integer": ("x.facs", '{"12": ' + "9" * 5000 + "}", "over 4300 digits"),
    "400-digit weight": ("x.facs", '{"12": ' + "9" * 400 + "}", "12: weight must be a number"),
    "NaN weight": ("x.facs", '{"12": NaN}', "12: weight must be a number, got nan"),
    "NUL byte": ("x.facs", '{"12":\n 0.5\0}', ":2: NUL byte in the file"),
    "not UTF-8": ("x.csv", b"timestamp, AU12_r\n\xff\xfe\n", ":2: not UTF-8 text"),
    "1 MB cell": ("x.csv", "timestamp, AU12_r\n0, " + "x" * 1_000_000 + "\n", "not a number: 'xxx"),
    "1 MB column": ("x.csv", "timestamp, " + "y" * 1_000_000 + "\n0, 1\n", "no AU columns"),
    "too many events": (
        "x.fani",
        '{"12": {' + ", ".join(f'"{i}": {FANI_EVENT}' for i in range(501)) + "}}",
        ":1: 501 events; at most 500",
    ),
    "400-digit event time": (
        "x.fani",
        '{"12": {"e": ' + FANI_EVENT.replace("0.4", "9" * 400) + "}}",
        "12.e.image_stop: must be a number, got 999",
    ),
}


@pytest.mark.parametrize("name", list(HOSTILE_FILES))
def test_hostile_files_give_one_short_positioned_line(tmp_path, name):
    file_name, body, needle = HOSTILE_FILES[name]
    path = tmp_path / file_name
    path.write_bytes(body if isinstance(body, bytes) else body.encode())
    with pytest.raises(TrackFileError) as info:
        importers.load_track(path, **({"clip_seconds": 2.0} if file_name.endswith("fani") else {}))
    message = str(info.value)
    assert message.startswith(f"{path}:") and needle in message, message[:300]
    assert "\n" not in message and len(message) < 300, message[:300]


def test_hostile_target_names_are_cut_in_warnings(tmp_path):
    track = facshuman.load_facs(write(tmp_path, "x.facs", '{"' + "x" * 1_000_000 + '": 1}'))
    assert all(len(w) < 200 for w in track.warnings) and "unknown target name" in track.warnings[0]


def test_oversized_import_is_refused_before_parsing(tmp_path, monkeypatch):
    monkeypatch.setattr(facshuman, "MAX_JSON_BYTES", 100)
    with pytest.raises(TrackFileError, match=r"x.facs:1: larger than 0 MiB"):
        facshuman.load_facs(write(tmp_path, "x.facs", '{"12": 0.5}' + " " * 100))


def test_fani_with_many_overlapping_events_matches_a_scalar_merge(tmp_path):
    """The vectorised event merge against a direct evaluation of the documented rule."""
    r = np.random.default_rng(3)
    events = {}
    for i in range(40):
        t = np.sort(r.uniform(0, 1, 4)).round(3)
        levels = r.uniform(0, 1, 4).round(3)
        events[str(i)] = dict(zip(facshuman.FANI_FIELDS, [*t, *levels], strict=True))
    track = facshuman.load_fani(write(tmp_path, "x.fani", json.dumps({"12": events})), 2.0)

    def rule(t: float) -> float:  # mean over events active on [start, stop) of their value
        active = []
        for e in events.values():
            times = 2.0 * np.array([e[f] for f in facshuman.FANI_FIELDS[:4]])
            levels = [e[f] for f in facshuman.FANI_FIELDS[4:]]
            if times[0] <= t < times[3]:
                active.append(np.interp(t, times, levels))
        return float(np.mean(active)) if active else 0.0

    for t in np.linspace(0.0, 1.999, 97):
        assert at(track, "12", t) == pytest.approx(rule(t), abs=1e-5)


def test_load_track_reads_a_file_once_until_it_changes(tmp_path):
    path = write(tmp_path, "x.facs", '{"12": 0.5}')
    first = importers.load_track(path)
    assert importers.load_track(path) is first  # the config check and the run share it
    path.write_text('{"12": 0.25, "6": 1}')
    assert values_by_key(importers.load_track(path)) == {"6": 1.0, "12": 0.25}


# --------------------------------------------------------------------------- ARKit blendshapes
# tests/data/live_link_face.csv follows Epic's Live Link Face recording layout (Timecode,
# BlendShapeCount, the 52 ARKit names capitalised in the app's order, HeadYaw/HeadPitch/
# HeadRoll, LeftEyeYaw ... RightEyeRoll; header checked in test_arkit.py): a 2 s take at the
# app's 60 fps timecode from 14:03:52:28.207, smiling (0.8 left, 0.72 right by 0.8 s),
# blinking fully at 1.3 s, eyes to the subject's left from 1.5 s (eyeLookOutLeft =
# eyeLookInRight = 0.4), head yaw to 0.12 rad. tests/data/mediapipe_* hold MediaPipe
# FaceLandmarker's 52 category names (``_neutral`` first, then alphabetical) at 30 fps.

LLF_HEADER = "Timecode,BlendShapeCount,EyeBlinkLeft,EyeBlinkRight,JawOpen,HeadYaw"


def live_link(tmp_path: Path, *rows: str, header: str = LLF_HEADER) -> Path:
    return write(tmp_path, "take.csv", "\n".join((header, *rows)) + "\n")


def test_live_link_face_take_reads_timecode_blendshapes_and_head():
    track = importers.load_track(DATA / "live_link_face.csv", head_pose=True)
    assert track.source.startswith("Live Link Face CSV")
    np.testing.assert_allclose(track.times, np.arange(121) / 60.0, atol=1e-9)
    assert track.warnings == ("CheekPuff: AU 34 (Puff) is not modelled, ignored",)
    row = int(round(1.3 * 60))  # the blink's apex: EyeBlinkLeft = EyeBlinkRight = 1.0
    assert at(track, "45", 1.3) == 1.0 and at(track, "L43", 1.3) == 0.0
    assert values_by_key(track, row)["L12"] == pytest.approx(0.8)  # MouthSmileLeft 0.8000
    assert values_by_key(track, row)["R12"] == pytest.approx(0.72)  # MouthSmileRight 0.7200
    assert values_by_key(track, 120)["61"] == pytest.approx(0.4)  # eyes to the left
    assert values_by_key(track, 120)["51"] == pytest.approx(0.12 / math.radians(30), abs=1e-4)
    assert values_by_key(track, 0)["53"] == pytest.approx(0.03 / math.radians(25), abs=1e-4)
    frames = resample(track, frame_times(25, 12.0))  # the job's 12 fps
    assert frames.shape == (25, len(track.keys))
    assert frames[int(1.3 * 12) - 1 : int(1.3 * 12) + 2, track.keys.index("45")].max() > 0.4


def test_live_link_face_timecode_rules(tmp_path):
    # Sub-frames are fractions of a frame at source_fps; FF counts frames within the second.
    track = importers.load_track(
        live_link(tmp_path, "10:00:00:00.000,61,0,0,0.2,0", "10:00:00:30.000,61,1,1,0.6,0")
    )
    assert track.times.tolist() == pytest.approx([0.0, 0.5])
    assert at(track, "45", 0.25) == pytest.approx(0.5)
    # Rows map one by one (jawOpen 0.2 and 0.6 -> AU 26 0.4 and 1.0), and the track is
    # linear between rows: a 60 fps take is dense enough for min(2 w, 1)'s bend.
    assert at(track, "26", 0.25) == pytest.approx(0.7)
    at30 = importers.load_track(
        live_link(tmp_path, "10:00:00:00.000,61,0,0,0,0", "10:00:00:15.500,61,0,0,0,0"),
        source_fps=30,
    )
    assert at30.times.tolist() == pytest.approx([0.0, 15.5 / 30])
    midnight = importers.load_track(
        live_link(tmp_path, "23:59:59:59.000,61,0,0,0,0", "00:00:00:01.000,61,0,0,0,0")
    )
    assert midnight.times.tolist() == pytest.approx([0.0, 2 / 60])


@pytest.mark.parametrize(
    ("rows", "line", "reason"),
    [
        (["10:00:00:00.000,61,0,0,0"], 2, "expected 6 cells, found 5"),
        (["10:00:00:00.000,61,0,0,x,0"], 2, "column 'JawOpen': not a number: 'x'"),
        (["10:00:00.000,61,0,0,0,0"], 2, "Timecode '10:00:00.000' is not HH:MM:SS:FF.fff"),
        (["10:00:00:60.000,61,0,0,0,0"], 2, "frame out of range (source_fps is 60)"),
        (["10:00:00:10,61,0,0,0,0", "10:00:00:05,61,0,0,0,0"], 3, "is not after the previous"),
        (["10:00:00:00,61,nan,0,0,0"], 2, "EyeBlinkLeft: weight is not finite"),
    ],
)
def test_live_link_face_malformed_rows_name_file_and_line(tmp_path, rows, line, reason):
    path = live_link(tmp_path, *rows)
    with pytest.raises(TrackFileError) as info:
        importers.load_track(path, head_pose=True)
    assert str(info.value).startswith(f"{path}:{line}: ") and reason in str(info.value)


def test_live_link_face_unknown_columns_are_warned_once_by_name(tmp_path):
    header = LLF_HEADER + ",MyCustomCurve,Other"
    track = importers.load_track(
        live_link(tmp_path, "1:00:00:00,61,0,0,0,0,5,6", "1:00:00:01,61,0,0,0,0,5,6", header=header)
    )
    assert [w for w in track.warnings if "unknown" in w] == [
        "unknown columns ignored: MyCustomCurve, Other"
    ]
    clipped = importers.load_track(live_link(tmp_path, "1:00:00:00,61,1.2,0,0,0"))
    assert clipped.warnings == (
        "EyeBlinkLeft: 1 weight(s) outside [0, 1] clipped (first at line 2: 1.2)",
    )


def test_live_link_face_quoted_cells_may_hold_commas(tmp_path):
    header = 'Timecode,BlendShapeCount,"EyeBlinkLeft", JawOpen,"My, Curve"'
    track = importers.load_track(
        live_link(tmp_path, '"1:00:00:00",61,"0.5",0.2,"3,5"', header=header)
    )
    assert track.warnings == ("unknown columns ignored: My, Curve",)
    expected = {"45": 0.0, "L43": 0.5, "R43": 0.0, "26": 0.4, "27": 0.0}  # jawOpen 0.2
    assert values_by_key(track) == pytest.approx(expected)


def test_live_link_face_head_signs_follow_arkit_axes(tmp_path):
    """ARKit's face frame is Mimika's head space: +yaw turns to the subject's left (AU 51),
    +pitch tips the face down (AU 54), +roll moves the crown to the subject's right (AU 56)."""
    header = "Timecode,BlendShapeCount,JawOpen,HeadYaw,HeadPitch,HeadRoll"
    track = importers.load_track(
        live_link(tmp_path, "1:00:00:00,61,0,0.1,0.2,-0.05", header=header), head_pose=True
    )
    row = values_by_key(track)
    assert row["51"] == pytest.approx(0.1 / math.radians(30)) and row["52"] == 0.0
    assert row["54"] == pytest.approx(0.2 / math.radians(25)) and row["53"] == 0.0
    assert row["55"] == pytest.approx(0.05 / math.radians(20)) and row["56"] == 0.0
    scaled = importers.load_track(
        live_link(tmp_path, "1:00:00:00,61,0,0.1,0,0", header=header),
        head_pose=True,
        full_angle_deg=10.0,
    )
    assert values_by_key(scaled)["51"] == pytest.approx(math.degrees(0.1) / 10.0)
    assert (
        "51"
        not in importers.load_track(
            live_link(tmp_path, "1:00:00:00,61,0,0.1,0,0", header=header)
        ).keys
    )  # head pose only when asked


def test_csv_header_picks_the_importer_and_refuses_foreign_options(tmp_path):
    assert importers.load_track(DATA / "openface_2.2.csv").source.startswith("OpenFace")
    assert importers.load_track(DATA / "mediapipe_blendshapes.csv").source.startswith("MediaPipe")
    path = live_link(tmp_path, "1:00:00:00,61,0,0,0,0")
    with pytest.raises(ValueError, match="options scale do not apply to a Live Link Face CSV"):
        importers.load_track(path, scale="0-5")
    with pytest.raises(ValueError, match="source_fps do not apply to an OpenFace CSV"):
        importers.load_track(DATA / "openface_2.2.csv", source_fps=30.0)


def test_mediapipe_csv_and_json_read_the_same_scores():
    csv = importers.load_track(DATA / "mediapipe_blendshapes.csv")
    assert csv.times.tolist() == pytest.approx([0.0, 0.033, 0.067, 0.1])  # timestamp_ms
    assert csv.warnings == ()
    row = values_by_key(csv, 2)  # mouthSmileLeft 0.8, eyeBlinkLeft 0.9, eyeBlinkRight 0.8
    assert (row["L12"], row["R12"], row["L9"]) == pytest.approx((0.8, 0.7, 0.25))
    assert (row["45"], row["L43"], row["R43"]) == pytest.approx((0.8, 0.1, 0.0))
    assert row["26"] == pytest.approx(0.4)  # jawOpen 0.2
    assert values_by_key(csv, 3)["63"] == pytest.approx(0.25)  # eyeLookUp 0.3 and 0.2
    js = importers.load_track(DATA / "mediapipe_result.json")
    assert js.source.startswith("MediaPipe JSON") and js.keys == csv.keys
    assert js.warnings == ("1 of 4 frames without a face: values interpolated",)
    for r in (0, 1, 3):  # frame 2 has no face: interpolated between 1 and 3
        np.testing.assert_allclose(js.values[r], csv.values[r], atol=1e-6)
    smile = csv.column("L12")
    expected = smile[1] + (smile[3] - smile[1]) * (67 - 33) / (100 - 33)
    assert js.column("L12")[2] == pytest.approx(expected, abs=1e-6)


def test_mediapipe_frame_numbers_need_a_frame_rate(tmp_path):
    path = write(tmp_path, "mp.csv", "frame,jawOpen,mystery\n0,0.1,1\n3,0.3,1\n")
    with pytest.raises(TrackFileError, match=r"mp.csv:1: a 'frame' time needs options.source_fps"):
        importers.load_track(path)
    track = importers.load_track(path, source_fps=30.0)
    assert track.times.tolist() == pytest.approx([0.0, 0.1])
    assert track.warnings == ("unknown columns ignored: mystery",)
    data = {"fps": 10, "frames": [{"frame": 0, "blendshapes": {"jawOpen": 0.2}},
                                  {"frame": 5, "blendshapes": {"jawOpen": 0.4}}]}  # fmt: skip
    js = importers.load_track(write(tmp_path, "mp.json", json.dumps(data)))
    assert js.times.tolist() == pytest.approx([0.0, 0.5])
    assert js.column("26").tolist() == pytest.approx([0.4, 0.8])


@pytest.mark.parametrize(
    ("frames", "line", "reason"),
    [
        ('[{"timestamp_ms": 0, "blendshapes": {}},\n {"t": 1}]', 1, "frames[1]: no time"),
        (
            '[{"timestamp_ms": 0, "blendshapes": {}},\n {"timestamp_ms": "x", "blendshapes": {}}]',
            2,
            "frames[1]: timestamp_ms must be a number",
        ),  # fmt: skip
        (
            '[{"timestamp_ms": 0,\n "blendshapes": {"jawOpen": "high"}}]',
            1,
            "'jawOpen': score must be a number, got 'high'",
        ),  # fmt: skip
        (
            '[{"timestamp_ms": 0, "face_blendshapes": [[]]},\n {"timestamp_ms": 0,'
            ' "face_blendshapes": [[]]}]',
            2,
            "is not after the previous",
        ),  # fmt: skip
        ('{"frames": 3}', 1, "expected a list of frames"),
        ("[1, 2", 1, "invalid JSON"),
    ],
)
def test_mediapipe_json_errors_name_file_and_line(tmp_path, frames, line, reason):
    path = write(tmp_path, "mp.json", frames)
    with pytest.raises(TrackFileError) as info:
        importers.load_track(path)
    assert str(info.value).startswith(f"{path}:{line}") and reason in str(info.value)


def test_a_fifo_named_csv_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "take.csv"
    os.mkfifo(fifo)  # the header peek must not open it: nothing would ever write to it
    with pytest.raises(TrackFileError, match=r"take.csv:1: cannot read: not a regular file"):
        importers.load_track(fifo)
