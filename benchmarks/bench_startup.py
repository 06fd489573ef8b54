"""Waits before the first result (issue 35, items 1, 2 and 6): the dry run, the first
frame of a small job and the rig build, each with the rig cache warm and cold.

Plain script, ratios against a baseline measured in the same run::

    .venv/bin/python benchmarks/bench_startup.py [--config configs/happiness.yaml]
        [--repeat 3] [--json]

- ``dry_run``: wall seconds of ``run-pipeline CONFIG --dry-run`` in a fresh process
  (Python's bytecode cache warm), median of ``--repeat``, with the rig cache warm, cold
  (an empty cache folder) and off (``--no-cache``: the derivation every run paid before
  the cache); target ``DRY_RUN_TARGET``.
- ``first_frame``: wall seconds of a one-frame job at 64^2, 1 spp (``--frames 1
  --resolution 64x64 --spp 1``) in a fresh process, warm and cold; target
  ``FIRST_FRAME_TARGET`` warm. Dr.Jit's own kernel cache is warm in both (the run before
  the first measurement fills it); "cold" is the rig cache only.
- ``rig_build``: seconds of ``rig.build`` in this process with the cache off, and read
  from a warm cache, and their ratio (how much faster the cached build is).

Every run uses its own cache folder (``MIMIKA_CACHE_DIR``) under a temporary folder, so the
user's cache is neither read nor changed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

DRY_RUN_TARGET = 1.0
FIRST_FRAME_TARGET = 2.0
"""Seconds (issue 35's "done when")."""


def timed_cli(arguments: list[str], cache_dir: Path, output: Path) -> float:
    """Wall seconds of ``python -m pipeline.app.cli ARGUMENTS`` in a child process."""
    env = {**os.environ, "MIMIKA_CACHE_DIR": str(cache_dir), "PYTHONPATH": str(REPO)}
    env.pop("MIMIKA_CACHE", None)
    command = [sys.executable, "-m", "pipeline.app.cli", *arguments, "--quiet"]
    started = time.perf_counter()
    subprocess.run(
        [*command, "--output", str(output)], check=True, capture_output=True, env=env, cwd=REPO
    )
    return time.perf_counter() - started


def warm_and_cold(arguments: list[str], repeat: int, scratch: Path) -> dict[str, float]:
    """Median wall seconds of a CLI run with the rig cache warm, cold and off."""
    warm_dir = scratch / "warm-cache"
    timed_cli(arguments, warm_dir, scratch / "out-fill")  # fills the rig and kernel caches
    warm, cold, off = [], [], []
    for k in range(repeat):
        warm.append(timed_cli(arguments, warm_dir, scratch / f"out-warm-{k}"))
        cold.append(timed_cli(arguments, scratch / f"cold-cache-{k}", scratch / f"out-cold-{k}"))
        off.append(timed_cli([*arguments, "--no-cache"], warm_dir, scratch / f"out-off-{k}"))
    return {
        "warm_s": statistics.median(warm),
        "cold_s": statistics.median(cold),
        "no_cache_s": statistics.median(off),
        "runs": repeat,
    }


def rig_build(config_path: str, repeat: int, scratch: Path) -> dict[str, float]:
    """``rig.build`` seconds, cache off and warm (medians), and off / warm."""
    from pipeline import config, jit

    jit.prepare_llvm()
    from pipeline.face import rig

    os.environ["MIMIKA_CACHE_DIR"] = str(scratch / "rig-cache")
    cfg = config.load(config_path)

    def seconds(switch: str) -> float:
        os.environ["MIMIKA_CACHE"] = switch
        started = time.perf_counter()
        rig.build(cfg)
        return time.perf_counter() - started

    off = [seconds("0") for _ in range(repeat)]
    cold = seconds("1")  # writes the entries
    warm = [seconds("1") for _ in range(repeat)]
    os.environ.pop("MIMIKA_CACHE")
    uncached, cached = statistics.median(off), statistics.median(warm)
    return {"uncached_s": uncached, "cold_s": cold, "cached_s": cached, "ratio": uncached / cached}


def measure(config_path: str, repeat: int = 3) -> dict:
    """Every figure of the module docstring, as one dict."""
    with tempfile.TemporaryDirectory(prefix="mimika-startup-") as folder:
        scratch = Path(folder)
        dry = warm_and_cold([config_path, "--dry-run"], repeat, scratch / "dry")
        frame = ["--frames", "1", "--resolution", "64x64", "--spp", "1"]
        first = warm_and_cold([config_path, *frame], repeat, scratch / "frame")
        build = rig_build(config_path, repeat, scratch)
    return {
        "dry_run": {**dry, "target_s": DRY_RUN_TARGET, "met": dry["warm_s"] <= DRY_RUN_TARGET},
        "first_frame_64px_1spp": {
            **first,
            "target_s": FIRST_FRAME_TARGET,
            "met": first["warm_s"] <= FIRST_FRAME_TARGET,
        },
        "rig_build": build,
    }


def report(row: dict) -> list[str]:
    """One line per figure, against its target."""
    dry, first, build = row["dry_run"], row["first_frame_64px_1spp"], row["rig_build"]

    def verdict(figure: dict) -> str:
        return "met" if figure["met"] else "NOT met"

    return [
        f"dry run: {dry['warm_s']:.2f} s warm cache (target {dry['target_s']:.1f} s: "
        f"{verdict(dry)}), {dry['cold_s']:.2f} s cold, {dry['no_cache_s']:.2f} s without "
        f"the cache ({dry['no_cache_s'] / dry['warm_s']:.1f}x the warm run)",
        f"first frame 64^2 1 spp: {first['warm_s']:.2f} s warm cache (target "
        f"{first['target_s']:.1f} s: {verdict(first)}), {first['cold_s']:.2f} s cold, "
        f"{first['no_cache_s']:.2f} s without the cache",
        f"rig.build: {build['uncached_s']:.2f} s uncached, {build['cached_s']:.3f} s cached: "
        f"{build['ratio']:.0f}x (first, cold build {build['cold_s']:.2f} s)",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(REPO / "configs" / "happiness.yaml"))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON too")
    args = parser.parse_args()
    row = measure(args.config, args.repeat)
    print("\n".join(report(row)))
    if args.json:
        print(json.dumps(row))


if __name__ == "__main__":
    main()
