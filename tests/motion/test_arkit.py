"""ARKit blendshapes <-> AUs (pipeline/motion/arkit.py) and the ``--export-arkit`` CSV.

The Live Link Face layout is the one Epic's app records; the header below is copied from
the recordings that open-source importers read (``nmfisher/blender_livelinkface``'s
``LIVE_LINK_FACE_HEADER``; the same string in ``JMTechArt/Pipeline-Examples``'s Blender
add-on and other readers of the app's CSV).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.motion import arkit, facs, importers, livelink
from pipeline.motion.timeline import frame_times

RECORDED_HEADER = (
    "Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,EyeLookInLeft,EyeLookOutLeft,"
    "EyeLookUpLeft,EyeSquintLeft,EyeWideLeft,EyeBlinkRight,EyeLookDownRight,EyeLookInRight,"
    "EyeLookOutRight,EyeLookUpRight,EyeSquintRight,EyeWideRight,JawForward,JawRight,JawLeft,"
    "JawOpen,MouthClose,MouthFunnel,MouthPucker,MouthRight,MouthLeft,MouthSmileLeft,"
    "MouthSmileRight,MouthFrownLeft,MouthFrownRight,MouthDimpleLeft,MouthDimpleRight,"
    "MouthStretchLeft,MouthStretchRight,MouthRollLower,MouthRollUpper,MouthShrugLower,"
    "MouthShrugUpper,MouthPressLeft,MouthPressRight,MouthLowerDownLeft,MouthLowerDownRight,"
    "MouthUpperUpLeft,MouthUpperUpRight,BrowDownLeft,BrowDownRight,BrowInnerUp,BrowOuterUpLeft,"
    "BrowOuterUpRight,CheekPuff,CheekSquintLeft,CheekSquintRight,NoseSneerLeft,NoseSneerRight,"
    "TongueOut,HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,"
    "RightEyePitch,RightEyeRoll"
)

ISSUE_EXAMPLES = {  # issue 15's table, as normalised AU keys
    "mouthSmileLeft": "L12",
    "browInnerUp": "1",
    "browDownLeft": "L4",
    "eyeWideLeft": "L5",
    "cheekSquintLeft": "L6",
    "eyeSquintLeft": "L7",
    "noseSneerLeft": "L9",
    "mouthUpperUpLeft": "L10",
    "mouthDimpleLeft": "L14",
    "mouthFrownLeft": "L15",
    "mouthLowerDownLeft": "L16",
    "mouthShrugLower": "17",
    "mouthPucker": "18",
    "mouthStretchLeft": "L20",
    "mouthFunnel": "22",
    "mouthPressLeft": "24",  # AU 24 has no side in the catalogue
    "mouthRollLower": "28",
}


def test_name_lists_follow_the_published_layouts():
    assert len(arkit.ARKIT_NAMES) == len(set(arkit.ARKIT_NAMES)) == 52
    header = ",".join(("Timecode", "BlendShapeCount") + arkit.LIVE_LINK_COLUMNS)
    assert header == RECORDED_HEADER
    assert len(arkit.MEDIAPIPE_NAMES) == 52
    assert arkit.MEDIAPIPE_NAMES[0] == "_neutral" and "tongueOut" not in arkit.MEDIAPIPE_NAMES
    assert arkit.MEDIAPIPE_NAMES[25] == "jawOpen"  # index 25 in MediaPipe's output
    # Every name is either mapped or listed as unmapped with a reason, never both.
    assert set(arkit.EXPORT) | set(arkit.UNMAPPED) == set(arkit.ARKIT_NAMES)
    assert not set(arkit.EXPORT) & set(arkit.UNMAPPED)


@pytest.mark.parametrize(("name", "key"), sorted(ISSUE_EXAMPLES.items()))
def test_issue_examples_map_one_to_one(name, key):
    aus = arkit.to_aus({name: np.array([0.6])})
    assert aus[key].tolist() == pytest.approx([0.6])
    right = name.replace("Left", "Right")
    if right != name and key.startswith("L"):
        assert arkit.to_aus({right: np.array([0.6])})["R" + key[1:]].tolist() == [0.6]


def test_blinks_jaw_and_gaze_split_as_documented():
    one = arkit.to_aus({"eyeBlinkLeft": np.array([0.7]), "eyeBlinkRight": np.array([0.2])})
    assert (one["45"][0], one["L43"][0], one["R43"][0]) == pytest.approx((0.2, 0.5, 0.0))
    jaw = arkit.to_aus({"jawOpen": np.array([0.3, 0.8])})
    assert jaw["26"].tolist() == pytest.approx([0.6, 1.0])
    assert jaw["27"].tolist() == pytest.approx([0.0, 0.3])
    look = arkit.to_aus(
        {"eyeLookOutLeft": np.array([0.4]), "eyeLookInRight": np.array([0.2]),
         "eyeLookDownLeft": np.array([0.5]), "eyeLookDownRight": np.array([0.5])}
    )  # fmt: skip
    assert look["61"][0] == pytest.approx(0.3)  # both eyes toward the subject's left
    assert look["64"][0] == pytest.approx(0.5)
    assert "62" not in look and "63" not in look  # no shape of theirs was given


def test_export_inverts_the_import_for_every_mapped_shape():
    rng = np.random.default_rng(7)
    weights = {name: rng.uniform(0, 1, 40) for name in arkit.EXPORT}
    # Shapes that share one AU must agree for the AU to carry them both back.
    shared = [
        ("eyeLookOutLeft", "eyeLookInRight"),
        ("eyeLookInLeft", "eyeLookOutRight"),
        ("eyeLookUpLeft", "eyeLookUpRight"),
        ("eyeLookDownLeft", "eyeLookDownRight"),
        ("mouthPressLeft", "mouthPressRight"),
        ("mouthRollLower", "mouthRollUpper"),
    ]
    for a, b in shared:
        weights[b] = weights[a]
    aus = arkit.to_aus(weights)
    keys = list(aus)
    back = arkit.from_aus(keys, np.stack([aus[k] for k in keys], axis=1))
    for b, name in enumerate(arkit.ARKIT_NAMES):
        expected = weights.get(name, np.zeros(40))
        np.testing.assert_allclose(back[:, b], expected, atol=1e-12, err_msg=name)


def test_export_reads_lid_and_jaw_amounts_as_the_rig_does():
    """eyeBlink and jawOpen are the eyelid_close and jaw_open channels of the AUs (facs)."""
    for number in (41, 42, 43, 45, 46, 25, 26, 27):
        side = "L" if facs.ACTION_UNITS[number].is_lateral else ""
        key = f"{side}{number}"
        matrix = facs.au_matrix([facs.parse_au(key)], ["eyelid_close_left", "jaw_open"])
        weights = arkit.from_aus([key], np.array([[0.8]]))[0]
        blink = weights[arkit.ARKIT_NAMES.index("eyeBlinkLeft")]
        jaw = weights[arkit.ARKIT_NAMES.index("jawOpen")]
        assert (blink, jaw) == pytest.approx(tuple(0.8 * matrix[0]), abs=1e-6), key


def test_bilateral_and_sided_keys_add_on_their_side():
    weights = arkit.from_aus(["AU12", "L12", "R1"], np.array([[0.3, 0.4, 0.6]]))[0]
    assert weights[arkit.ARKIT_NAMES.index("mouthSmileLeft")] == pytest.approx(0.7)
    assert weights[arkit.ARKIT_NAMES.index("mouthSmileRight")] == pytest.approx(0.3)
    assert weights[arkit.ARKIT_NAMES.index("browInnerUp")] == pytest.approx(0.3)  # half of R1
    clipped = arkit.from_aus(["12", "L12"], np.array([[0.8, 0.8]]))[0]
    assert clipped[arkit.ARKIT_NAMES.index("mouthSmileLeft")] == 1.0


@pytest.mark.parametrize(
    ("seconds", "fps", "text"),
    [
        (1.5, 60, "00:00:01:30.000"),
        (0.0, 30, "00:00:00:00.000"),
        (3723.0 + 12.5 / 60, 60, "01:02:03:12.500"),
        (59.99999999, 60, "00:01:00:00.000"),  # rounding carries into the next second
    ],
)
def test_timecode_formats_frames_and_sub_frames(seconds, fps, text):
    assert arkit.timecode(seconds, fps) == text


def test_timecode_round_trips_through_the_reader(tmp_path):
    seconds = np.random.default_rng(3).uniform(0, 86000, 50)
    for s in seconds:
        back = livelink.timecode_seconds(tmp_path, 1, arkit.timecode(float(s)), 60.0)
        assert back == pytest.approx(s, abs=1e-3 / 60 + 1e-9)


def test_exported_csv_reads_back_as_the_same_aus(tmp_path):
    times = frame_times(13, 12.0)
    keys = ("AU1", "L12", "R12", "AU26", "AU45", "L43", "AU51", "AU54", "AU61")
    rng = np.random.default_rng(1)
    values = rng.uniform(0, 1, (13, len(keys)))
    values[:, keys.index("AU26")] *= 0.5  # jawOpen stays below 0.5: AU 26 alone
    values[:, [keys.index("AU45"), keys.index("L43")]] *= 0.5  # eyeBlinkLeft, their sum: <= 1
    text = arkit.export_csv(times, keys, values)
    path = tmp_path / "take.csv"
    path.write_text(text)
    assert text.splitlines()[0] == RECORDED_HEADER
    assert text.splitlines()[1].startswith("00:00:00:00.000,61,")
    track = importers.load_track(path, head_pose=True)
    assert track.source.startswith("Live Link Face CSV")
    np.testing.assert_allclose(track.times, times, atol=1e-6)
    for j, key in enumerate(keys):
        np.testing.assert_allclose(track.column(key.removeprefix("AU")), values[:, j], atol=2e-6)


def test_head_angles_are_the_rendered_ones():
    angles = arkit.head_angles(["AU51", "AU54", "AU56"], np.array([[1.0, 0.5, 0.25]]))[0]
    assert angles == pytest.approx([math.radians(30), math.radians(12.5), math.radians(5)])


def test_cli_export_arkit_with_dry_run_writes_only_the_csv(tmp_path):
    from pipeline.app import cli

    job = tmp_path / "job.yaml"
    job.write_text(
        "job: take\nexpression:\n  poses: {smile: {aus: {L12: 0.6, 26: 0.4}}}\n"
        "  keyframes: [{time: 0, pose: neutral}, {time: 1, pose: smile}]\n"
        "  life: {gaze: false, sway: false, breathing: false, seed: 1}\n"
        "timeline: {fps: 4, frames: 5}\n"
    )
    out = tmp_path / "out"
    assert cli.main([str(job), "--dry-run", "--export-arkit", "--output", str(out)]) == 0
    assert sorted(p.name for p in (out / "take").iterdir()) == ["take.arkit.csv"]
    lines = (out / "take" / "take.arkit.csv").read_text().splitlines()
    assert lines[0] == RECORDED_HEADER and len(lines) == 6
    assert [line.split(",")[0] for line in lines[1:3]] == ["00:00:00:00.000", "00:00:00:15.000"]
    columns = lines[0].split(",")
    last = dict(zip(columns, lines[-1].split(","), strict=True))
    assert float(last["MouthSmileLeft"]) == pytest.approx(0.6)
    assert float(last["MouthSmileRight"]) == 0.0
    assert float(last["JawOpen"]) == pytest.approx(0.2)  # AU 26 0.4 opens the jaw 0.2
    blinks = [float(dict(zip(columns, row.split(","), strict=True))["EyeBlinkLeft"])
              for row in lines[1:]]  # fmt: skip
    track = importers.load_track(out / "take" / "take.arkit.csv")
    assert track.column("L12")[-1] == pytest.approx(0.6)
    assert track.column("45").tolist() == pytest.approx(blinks, abs=1e-6)  # life's blinks
