"""What a user sees on the console: one progress line, Mitsuba's log as our lines, the
spp rounding said once."""

from __future__ import annotations

import logging

import pytest
from helpers import make_toy_asset, write_config

from pipeline import jit
from pipeline.app import cli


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
