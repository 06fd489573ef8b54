"""The live page in a real browser: Debian's chromium driven by Playwright (pointed at the
system browser with ``executable_path``; nothing downloads a browser). Moving the AU 12
slider changes the face, P saves the frame, Save as YAML writes a config, and the CLI
renders that config to the image the page showed (128x128, the preview preset)."""

from __future__ import annotations

import base64
import io
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import REPO
from PIL import Image

from pipeline import config
from pipeline.motion import facs

CHROMIUM = os.environ.get("MIMIKA_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
SCREENSHOT = os.environ.get("MIMIKA_SERVE_SCREENSHOT")
"""Where to save a screenshot of the page after the slider moved (docs/serve.png)."""
RESOLUTION = os.environ.get("MIMIKA_SERVE_RESOLUTION", "128x128")

pytest.importorskip("aiohttp")
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
if not Path(CHROMIUM).is_file():
    pytest.skip(
        f"no chromium at {CHROMIUM} (apt-get install chromium, or set MIMIKA_CHROMIUM)",
        allow_module_level=True,
    )


def start_server(tmp_path: Path) -> tuple[subprocess.Popen, str]:
    """``run-pipeline serve`` on a free port; returns the process and the page's URL."""
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pipeline.app.cli",
            "serve",
            "configs/happiness.yaml",
            "--port",
            "0",
            "--resolution",
            RESOLUTION,
            "--output",
            str(tmp_path),
        ],  # fmt: skip
        cwd=REPO,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 300
    lines = []
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if not line:
            break
        lines.append(line)
        found = re.search(r"serving (http://\S+)", line)
        if found:
            return process, found[1]
    process.kill()
    raise AssertionError("the server did not start:\n" + "".join(lines))


def shown_image(page) -> tuple[np.ndarray, bytes]:
    src = page.get_attribute("#view", "src")
    data = base64.b64decode(src.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(data)), np.float64), data


def wait_for_frame(page, after: int, stage: str = "preview") -> int:
    """Wait until the page shows a ``stage`` frame of a request newer than ``after``."""
    page.wait_for_function(
        "([after, stage]) => { const v = document.getElementById('view');"
        " return Number(v.dataset.id) > after && v.dataset.stage === stage; }",
        arg=[after, stage],
        timeout=120_000,
    )
    return int(page.get_attribute("#view", "data-id"))


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = ((a - b) ** 2).mean()
    return float(10 * np.log10(255**2 / max(mse, 1e-12)))


def test_slider_changes_the_face_and_the_saved_yaml_renders_the_same_image(tmp_path):
    process, url = start_server(tmp_path / "out")
    try:
        with sync_api.sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"]
            )
            page = browser.new_page(viewport={"width": 1500, "height": 1000})
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.on("console", lambda m: m.type == "error" and errors.append(m.text))
            page.goto(url)
            first = wait_for_frame(page, 0)
            before, _ = shown_image(page)

            # Move the AU 12 slider with the mouse, to about 0.8.
            box = page.locator("#au-AU12").bounding_box()
            clicked = time.perf_counter()
            page.mouse.click(box["x"] + 0.8 * box["width"], box["y"] + box["height"] / 2)
            wait_for_frame(page, first, "quick")
            quick_s = time.perf_counter() - clicked
            moved = wait_for_frame(page, first)
            after, after_jpeg = shown_image(page)
            value = float(page.input_value("#au-AU12"))
            assert 0.7 < value < 0.9
            assert np.abs(after - before).mean() > 0.5, "the face did not change"
            assert f"{value:.2f}" == page.inner_text("#au-AU12-out")
            status = page.inner_text("#status")
            print(f"\nAU 12 -> {value}: quick frame on the page after {quick_s:.2f} s; {status}")

            page.keyboard.press("p")  # the seed's key: save the frame
            page.wait_for_function("document.getElementById('saved').dataset.files")
            page.click("#save-yaml")
            page.wait_for_function("document.getElementById('saved').dataset.path")
            saved = Path(page.get_attribute("#saved", "data-path"))
            if SCREENSHOT:  # for the docs: this view, then a preset in clay, turned
                page.screenshot(path=SCREENSHOT)
                page.select_option("#emotion", "surprise")
                page.select_option("#mode", "clay")
                yaw = page.locator("#camera-yaw").bounding_box()
                page.mouse.click(yaw["x"] + 0.64 * yaw["width"], yaw["y"] + yaw["height"] / 2)
                moved = wait_for_frame(page, moved)
                page.screenshot(path=SCREENSHOT.replace(".png", "_clay.png"))
            # Keys Q/A move the first zone; X resets to the config's neutral view.
            page.keyboard.press("q")
            zoned = wait_for_frame(page, moved)
            assert page.input_value("#zone-brow_left") == "0.1"
            page.keyboard.press("x")
            reset = wait_for_frame(page, zoned)
            assert page.input_value("#au-AU12") == "0"
            assert psnr(shown_image(page)[0], before) > 40
            # The scrubber: frame 11 of happiness.yaml is its apex (the preset's AU 6 and 12).
            page.fill("#scrub", "11")
            wait_for_frame(page, reset)
            apex = facs.PRESETS["thesis"]["happiness"]
            assert float(page.input_value("#au-AU12")) == pytest.approx(apex["12"])
            assert float(page.input_value("#au-AU6")) == pytest.approx(apex["6"])
            assert errors == []
            browser.close()
    finally:
        process.terminate()
        process.wait(timeout=30)

    job_dir = tmp_path / "out" / "happiness" / "live"
    snapshots = sorted(job_dir.glob("happiness-live-*.jpg"))
    assert len(snapshots) == 1 and snapshots[0].with_suffix(".exr").is_file()
    assert saved.parent == job_dir and saved.suffix == ".yaml"
    job = config.load(saved)
    assert "AU12" in job.keyframes[0].pose.aus

    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline.app.cli",
            str(saved),
            "--output",
            str(tmp_path / "cli"),
            "--quiet",
        ],  # fmt: skip
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    rendered = tmp_path / "cli" / job.job / "frames" / f"{job.job}.0001.jpg"
    cli_image = np.asarray(Image.open(rendered), np.float64)
    snapshot = np.asarray(Image.open(snapshots[0]), np.float64)
    import flip_evaluator

    mean_flip = flip_evaluator.evaluate(cli_image / 255, after / 255, "LDR")[1]
    print(f"saved YAML vs the page: PSNR {psnr(cli_image, after):.1f} dB, FLIP {mean_flip:.5f}")
    assert psnr(cli_image, after) > 40 and mean_flip < 0.01
    assert psnr(snapshot, after) > 40
    assert after_jpeg[:2] == b"\xff\xd8"
