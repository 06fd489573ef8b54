"""A real (non-editable) install: the built wheel in a fresh virtualenv, run from a
folder outside the checkout, finds its packaged default head and renders."""

from __future__ import annotations

import shutil
import site
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from helpers import REPO

SCRATCH_CONFIG = """\
job: scratch
mechanisms: {defaults: true}
expression:
  poses:
    apex: {emotion: surprise, intensity: 0.8}
  keyframes:
    - {time: 0.0, pose: neutral}
    - {time: 1.0, pose: apex}
timeline: {fps: 2, frames: 3}
render: {resolution: [48, 48], spp: 4}
"""
"""A config written from scratch: no ``extends``, no ``head.asset``."""


def run(args: list, cwd: Path, timeout: int = 300) -> subprocess.CompletedProcess:
    result = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, f"{args}: {result.stdout}\n{result.stderr}"
    return result


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A venv holding only the wheel built from this checkout; the dependencies come
    from the test interpreter's site-packages through a .pth line (that path is not a
    site dir, so the checkout's editable-install hook there does not run)."""
    work = tmp_path_factory.mktemp("install")
    shutil.rmtree(REPO / "build", ignore_errors=True)  # setuptools never prunes stale files
    try:
        run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
             "-q", "-w", str(work / "dist"), str(REPO)], cwd=work)  # fmt: skip
    finally:
        shutil.rmtree(REPO / "build", ignore_errors=True)
    (wheel,) = (work / "dist").glob("mimika-*.whl")
    venv = work / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=work)
    python = venv / "bin" / "python"
    run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
         str(wheel)], cwd=work)  # fmt: skip
    purelib = run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                  cwd=work).stdout.strip()  # fmt: skip
    deps = [p for p in site.getsitepackages() if Path(p, "drjit").is_dir()]
    Path(purelib, "mimika_test_deps.pth").write_text("\n".join(deps) + "\n")
    return venv


def test_wheel_carries_the_head_and_runs_outside_the_checkout(installed, tmp_path):
    python = installed / "bin" / "python"
    where = run([str(python), "-c", "import pipeline, pipeline.config as c; "
                 "print(pipeline.__file__); print(c.default_head())"], cwd=tmp_path)  # fmt: skip
    module, head = where.stdout.split()
    assert Path(module).is_relative_to(installed), module  # not the checkout's pipeline/
    assert Path(head).is_relative_to(installed) and Path(head, "asset.json").is_file()
    shipped = {p.name for p in (REPO / "assets" / "head").iterdir() if p.is_file()}
    assert shipped <= {p.name for p in Path(head).iterdir()}
    # every module of the checkout is in the wheel (pyproject.toml lists the packages)
    package = Path(module).parent
    source = {p.relative_to(REPO / "pipeline") for p in (REPO / "pipeline").rglob("*.py")}
    assert source <= {p.relative_to(package) for p in package.rglob("*.py")}
    run([str(python), "-m", "pipeline.jit"], cwd=tmp_path)

    config = tmp_path / "scratch.yaml"
    config.write_text(SCRATCH_CONFIG)
    cli = str(installed / "bin" / "run-pipeline")
    scratch = run([cli, "scratch.yaml", "--dry-run"], cwd=tmp_path)
    assert "3 frame(s) selected" in scratch.stderr and "skin vertices" in scratch.stderr
    happy = run([cli, str(REPO / "configs" / "happiness.yaml"), "--dry-run"], cwd=tmp_path)
    assert "happiness: 24 frame(s) selected" in happy.stderr


@pytest.mark.slow
def test_installed_wheel_renders_happiness_and_a_scratch_config(installed, tmp_path):
    (tmp_path / "scratch.yaml").write_text(textwrap.dedent(SCRATCH_CONFIG))
    cli = str(installed / "bin" / "run-pipeline")
    for config, job in ((str(REPO / "configs" / "happiness.yaml"), "happiness"),
                        ("scratch.yaml", "scratch")):  # fmt: skip
        run([cli, config, "--frames", "1-2", "--resolution", "48x48", "--spp", "4", "--quiet",
             "--output", "out"], cwd=tmp_path)  # fmt: skip
        frames = sorted((tmp_path / "out" / job / "frames").glob("*.jpg"))
        assert len(frames) == 2 and (tmp_path / "out" / job / "manifest.json").is_file()
