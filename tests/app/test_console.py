"""What a user sees on the console: one progress line, Mitsuba's log as our lines, the
spp rounding said once, and each error as one line with its exit code."""

from __future__ import annotations

import argparse
import logging

import pytest
from helpers import make_toy_asset, write_config

from pipeline import jit
from pipeline.app import cli, console
from pipeline.errors import AssetError, ConfigError, OutputError, RenderError


@pytest.fixture
def toy_config(tmp_path):
    asset = make_toy_asset(tmp_path / "asset")
    return write_config(tmp_path, asset=str(asset), root=str(tmp_path / "out"))


def test_spp_rounding_is_one_line_of_ours_and_no_mitsuba_warning(toy_config, capfd):
    assert cli.main([str(toy_config), "--spp", "5", "--frames", "1-3"]) == 0
    out, err = capfd.readouterr()  # file descriptors: Mitsuba's own appender writes there
    assert err.count("spp 5 rounded up to 6 (multijitter needs rows x columns)") == 1
    assert "Sample count rounded" not in out + err and "WARN" not in out + err
    assert out == ""


def test_plain_progress_without_a_terminal(toy_config, capfd):
    assert cli.main([str(toy_config)]) == 0
    err = capfd.readouterr().err
    assert "\r" not in err  # a bar's carriage returns would run together in a log
    lines = [line for line in err.splitlines() if "frames (last: frame" in line]
    assert lines and lines[-1].startswith("run-pipeline: 5/5 frames (last: frame 5)")
    assert all(line.startswith("run-pipeline: ") for line in err.splitlines())


def test_mitsuba_log_goes_through_our_logger_at_its_level(capfd, caplog):
    mi = jit.import_native("mitsuba")
    jit.route_mitsuba_log()
    jit.MITSUBA_LOG.propagate = True  # let caplog see the records
    try:
        with caplog.at_level(logging.DEBUG, logger="pipeline"):
            mi.Log(mi.LogLevel.Warn, "a Mitsuba warning")
            mi.Log(mi.LogLevel.Info, "a Mitsuba info line")  # below Mitsuba's level: dropped
            mi.logger().set_log_level(mi.LogLevel.Info)
            mi.Log(mi.LogLevel.Info, "now asked for")
    finally:
        jit.route_mitsuba_log()
        jit.MITSUBA_LOG.propagate = False
    seen = [(r.name, r.levelno, r.getMessage()) for r in caplog.records]
    assert seen[0][:2] == ("pipeline.mitsuba", logging.WARNING)
    assert "a Mitsuba warning" in seen[0][2]
    assert [s[:2] for s in seen[1:]] == [("pipeline.mitsuba", logging.DEBUG)]
    assert "now asked for" in seen[1][2]
    assert capfd.readouterr().out == ""  # nothing from Mitsuba's own stdout appender


@pytest.mark.parametrize(
    "error, code, line",
    [
        (KeyboardInterrupt(), 130, "run-pipeline: interrupted; finished frames are kept"),
        (ConfigError(["job.yaml:3:5: render.spp: 0 is out of range"]), 2, "run-pipeline: job"),
        (AssetError("head.npz: no vertex group 'lips'"), 3, "run-pipeline: head.npz: no vertex"),
        (AssetError("job.yaml:4:7: zones.brow: selects no vertex"), 2, "run-pipeline: job.yaml"),
        (RenderError("no variant"), 4, "run-pipeline: no variant"),
        (OutputError("disk full"), 5, "run-pipeline: disk full"),
        (ValueError("bug"), 1, "run-pipeline: unexpected ValueError: bug (use --debug"),
    ],
)
def test_the_exit_code_ladder(capsys, error, code, line):
    assert console.exit_status(error, debug=False, config_files=("job.yaml",)) == code
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(line), err


def test_debug_raises_all_but_config_errors_and_interrupts(capsys):
    with pytest.raises(OutputError):
        console.exit_status(OutputError("disk full"), debug=True)
    with pytest.raises(ValueError):
        console.exit_status(ValueError("bug"), debug=True)
    assert console.exit_status(ConfigError(["a", "b"]), debug=True) == 2
    assert capsys.readouterr().err.splitlines() == ["run-pipeline: a", "run-pipeline: b"]


def test_resolution_argument():
    assert console.resolution("64X32") == (64, 32)
    for bad in ("64", "64x", "axb", "1x2x3"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected WxH"):
            console.resolution(bad)
