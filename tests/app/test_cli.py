"""The command line end to end: outputs, resume, and one-line errors with exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import (
    LONG_JOB_FRAMES,
    REPO,
    TOY_CONFIG,
    done_states,
    make_toy_asset,
    start_long_job,
    write_config,
)

from pipeline import config
from pipeline.app import cli
from pipeline.outputs import writers


@pytest.fixture
def toy(tmp_path: Path) -> dict[str, str]:
    return {"asset": str(make_toy_asset(tmp_path / "asset")), "root": str(tmp_path / "out")}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pipeline.app.cli", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )


def test_cli_happiness_two_frames_end_to_end(tmp_path):
    result = run_cli(
        "configs/happiness.yaml",
        "--frames",
        "1,12",
        "--resolution",
        "64x64",
        "--spp",
        "4",
        "--output",
        str(tmp_path),
        "--export-meshes",
        "--quiet",
    )
    assert result.returncode == 0, result.stderr
    job = tmp_path / "happiness"
    for index in (0, 11):
        assert (job / "frames" / writers.frame_name("happiness", index, "jpg")).stat().st_size > 500
        assert (job / "exr" / writers.frame_name("happiness", index, "exr")).is_file()
        assert (job / "meshes" / writers.frame_name("happiness", index, "ply")).is_file()
    assert not (job / "frames" / "happiness.0002.jpg").exists()
    manifest = json.loads((job / "manifest.json").read_text())
    assert manifest["resolution"] == [64, 64] and manifest["spp"] == 4
    assert manifest["variant"].endswith("_rgb")
    assert {"mitsuba", "drjit", "mimika"} <= set(manifest["versions"])
    assert [f["frame"] for f in manifest["frames"]] == [1, 12]
    assert all(f["seconds"]["render"] > 0 for f in manifest["frames"])
    channels = writers.read_exr(job / "exr" / "happiness.0012.exr")
    assert {"R", "G", "B", "A", "depth.Z", "normal.X", "normal.Y", "normal.Z"} <= set(channels)
    assert channels["R"].shape == (64, 64)


def test_cli_rerun_skips_done_frames_and_redoes_changed_ones(tmp_path, toy, capsys):
    path = write_config(tmp_path, **toy)
    assert cli.main([str(path), "--quiet"]) == 0
    jpg = Path(toy["root"]) / "toy" / "frames" / "toy.0003.jpg"
    first = jpg.stat().st_mtime_ns
    assert cli.main([str(path), "--quiet"]) == 0
    assert "skipped 5 already done" in capsys.readouterr().err
    assert jpg.stat().st_mtime_ns == first
    # A lost file is rendered again; the others stay.
    jpg.unlink()
    assert cli.main([str(path), "--quiet"]) == 0
    assert "rendered 1 frame(s), skipped 4" in capsys.readouterr().err
    # A changed expression changes the frame's inputs: only affected frames rerun.
    path.write_text(TOY_CONFIG.format(**toy).replace("brow: 0.5", "brow: 0.6"))
    assert cli.main([str(path), "--quiet"]) == 0
    assert "rendered 3 frame(s), skipped 2" in capsys.readouterr().err


def test_cli_same_config_twice_gives_identical_jpg_bytes(tmp_path, toy):
    path = write_config(tmp_path, **toy)
    assert cli.main([str(path), "--quiet", "--frames", "3", "--output", str(tmp_path / "a")]) == 0
    assert cli.main([str(path), "--quiet", "--frames", "3", "--output", str(tmp_path / "b")]) == 0
    a = (tmp_path / "a" / "toy" / "frames" / "toy.0003.jpg").read_bytes()
    b = (tmp_path / "b" / "toy" / "frames" / "toy.0003.jpg").read_bytes()
    assert a == b


def test_cli_dry_run_writes_nothing(tmp_path, toy, capsys):
    assert cli.main([str(write_config(tmp_path, **toy)), "--dry-run"]) == 0
    assert "5 frame(s) selected, 5 to render" in capsys.readouterr().err
    assert not Path(toy["root"]).exists()


@pytest.mark.parametrize(
    "edit, code, message",
    [
        (
            lambda t: t.replace("spp: 4", "spp: 0"),
            2,
            r"job.yaml:\d+:\d+: render.spp: 0 is out of range",
        ),
        (
            lambda t: t.replace("pose: apex", "pose: apx"),
            2,
            r"unknown pose 'apx' \(did you mean 'apex'\?\)",
        ),
        (lambda t: t + "extra: [\n", 2, "malformed YAML"),
        (
            lambda t: t.replace("x: [-0.04, 0.04]", "x: [0.9, 0.95]"),
            2,  # found at rig build, but the config is what to fix
            "zone 'brow' selects no vertex",
        ),
    ],
)
def test_cli_bad_input_is_one_line_and_nonzero(tmp_path, toy, capsys, edit, code, message):
    path = write_config(tmp_path, edit(TOY_CONFIG.format(**toy)))
    assert cli.main([str(path), "--quiet"]) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert __import__("re").search(message, err[0]), err[0]


def test_cli_missing_config_and_bad_frames(tmp_path, toy, capsys):
    assert cli.main([str(tmp_path / "none.yaml")]) == 2
    assert "config file not found" in capsys.readouterr().err
    assert cli.main([str(write_config(tmp_path, **toy)), "--frames", "9"]) == 2
    assert "--frames '9': '9' is outside 1-5" in capsys.readouterr().err


def help_text(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as stopped:
        cli.main([*argv, "--help"])
    assert stopped.value.code == 0
    return " ".join(capsys.readouterr().out.split())


def test_cli_help_explains_every_option_and_names_the_subcommands(capsys):
    text = help_text(capsys)
    assert text.startswith("usage: run-pipeline [-h]")
    for option in (
        "--output",
        "--frames",
        "--resolution",
        "--spp",
        "--variant",
        "--export-meshes",
        "--dry-run",
        "--list-aus",
        "--print-schema",
    ):
        assert option in text
    assert "run-pipeline serve CONFIG" in text and "run-pipeline finalize CONFIG" in text


def test_cli_subcommands_have_their_own_help_and_usage_errors(capsys):
    serve = help_text(capsys, "serve")
    assert serve.startswith("usage: run-pipeline serve [-h]")
    assert "--port PORT port (default 8750; 0 picks a free one)" in serve
    assert "live image size (default 256x256)" in serve and "--frames" not in serve
    finalize = help_text(capsys, "finalize")
    assert finalize.startswith("usage: run-pipeline finalize [-h]")
    assert "--shard I/N" in finalize and "--host" not in finalize
    for argv, message in (
        (["serve", "x.yaml", "--port", "70000"], "--port 70000 is not a port number"),
        (["serve", "x.yaml", "--frames", "1"], "unrecognized arguments: --frames 1"),
        (["finalize", "x.yaml", "--workers", "2"], "--workers needs --executor ray"),
    ):
        with pytest.raises(SystemExit) as stopped:
            cli.main(argv)
        assert stopped.value.code == 2
        err = capsys.readouterr().err
        assert f"run-pipeline {argv[0]}: error: {message}" in err, err


def test_cli_twelve_frame_job_writes_sequence_video_sheet_and_labels(tmp_path, toy):
    from pipeline.outputs import media

    text = (
        TOY_CONFIG.format(**toy)
        .replace("frames: 5", "frames: 12")
        .replace("camera: {fov: 30", "camera: {turntable: 40, fov: 30")
    )
    path = write_config(tmp_path, text)
    assert cli.main([str(path), "--quiet"]) == 0
    job = Path(toy["root"]) / "toy"
    assert len(list((job / "frames").glob("toy.*.jpg"))) == 12
    assert len(list((job / "exr").glob("toy.*.exr"))) == 12
    assert media.probe_frame_count(job / "preview.mp4") == 12
    assert media.probe_video(job / "preview.mp4").codec == "h264"
    assert (job / "contact_sheet.jpg").stat().st_size > 1000
    lines = [json.loads(line) for line in (job / "labels.jsonl").read_text().splitlines()]
    assert [line["frame"] for line in lines] == list(range(1, 13))
    # The turntable turns the camera: the last frame's camera sits 40 degrees round.
    first, last = (np.asarray(lines[i]["camera"]["world_from_camera"])[:3, 3] for i in (0, -1))
    angle = np.degrees(np.arctan2(last[0], last[2]) - np.arctan2(first[0], first[2]))
    assert angle == pytest.approx(40.0, abs=1e-6)


@pytest.mark.parametrize(
    "source, options",
    [
        ("smile.facs", ""),
        ("blink_smile.fani", "options: {clip_seconds: 1.0}"),
        ("openface_2.2.csv", "options: {head_pose: true}"),
    ],
)
def test_cli_imported_expression_source(tmp_path, toy, capsys, source, options):
    data = REPO / "tests" / "data" / source
    text = TOY_CONFIG.format(**toy)
    start = text.index("expression:")
    end = text.index("timeline:")
    body = f"expression:\n  from: {data}\n" + (f"  {options}\n" if options else "")
    text = text[:start] + body + text[end:]
    path = write_config(tmp_path, text)
    assert cli.main([str(path), "--quiet", "--frames", "1-2"]) == 0
    line = json.loads((Path(toy["root"]) / "toy" / "labels.jsonl").read_text().splitlines()[0])
    assert line["emotion"] == f"imported:{source}"
    if source == "smile.facs":
        assert line["aus"]["AU12"] == pytest.approx(0.7)  # max of "12" and "12_b"
        assert "26_tongue_out" in capsys.readouterr().err  # reported by name, not a crash


def test_cli_fani_without_clip_seconds_is_a_config_error(tmp_path, toy, capsys):
    text = TOY_CONFIG.format(**toy)
    start, end = text.index("expression:"), text.index("timeline:")
    text = (
        text[:start] + f"expression:\n  from: {REPO / 'tests/data/blink_smile.fani'}\n" + text[end:]
    )
    assert cli.main([str(write_config(tmp_path, text))]) == 2
    assert "a .fani source needs 'clip_seconds'" in capsys.readouterr().err


def test_cli_killed_run_keeps_finished_frames_and_resumes(tmp_path, toy):
    """SIGKILL in the middle of a job: every file on disk is complete, a re-run renders
    only the frames that were not finished and leaves no temporary files."""
    import signal

    from PIL import Image

    # 12 frames: killed 3 frames in, the re-run renders 9 (not 37 of LONG_JOB_FRAMES), and
    # the 9 left cannot render in the 50 ms between the third frame's state and the kill.
    frames = 12
    args, process, job = start_long_job(tmp_path, toy, wait_for=3, frames=frames)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    done = done_states(job)
    assert 3 <= len(done) < frames, "the job finished before it could be killed"
    for jpg in (job / "frames").glob("toy.*.jpg"):
        with Image.open(jpg) as image:
            image.load()  # a truncated JPG raises here
    result = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert f"skipped {len(done)} already done" in result.stderr
    assert len(list((job / "frames").glob("toy.*.jpg"))) == frames
    leftovers = [p for d in ("frames", "exr", "state") for p in (job / d).glob(".*")]
    assert leftovers == []


@pytest.mark.parametrize("signum", ["SIGINT", "SIGTERM"])
def test_cli_ctrl_c_exits_130_and_keeps_frames(tmp_path, toy, signum):
    import signal

    from PIL import Image

    _, process, job = start_long_job(tmp_path, toy, wait_for=2, text=True)
    process.send_signal(getattr(signal, signum))
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("run-pipeline: interrupted")
    states = done_states(job)
    assert 2 <= len(states) < LONG_JOB_FRAMES
    # Every frame that claims to be done is complete (none is a cut-short render).
    for state in states:
        with Image.open(job / "frames" / f"toy.{state.stem}.jpg") as image:
            image.load()


def test_readme_commands_and_ci_entry_agree():
    readme = (REPO / "README.md").read_text()
    ci = (REPO / ".ci" / "run").read_text()
    assert "bash scripts/demo.sh" in readme and "bash scripts/test.sh" in readme
    commands = [
        line.strip() for line in ci.splitlines() if line.strip() and not line.startswith("#")
    ]
    assert commands[-1] == "bash scripts/test.sh"


def test_cli_list_aus_and_quality_preset(tmp_path, toy, capsys):
    assert cli.main(["--list-aus"]) == 0
    out = capsys.readouterr().out
    assert "12 L/R  Lip Corner Puller" in out and "64 -    Eyes Down" in out
    path = write_config(tmp_path, **toy)
    assert cli.main([str(path), "--dry-run", "--quality", "final"]) == 0
    assert f"at {config.QUALITY_PRESETS['final']['spp']} spp" in capsys.readouterr().err
