"""How fast ``run-pipeline serve`` answers a slider: ``python benchmarks/bench_serve.py``.

In one process, on ``configs/happiness.yaml`` at 256x256 (the live default): after the
server's warm-up, a sweep of AU 12 slider positions and one of camera yaw, each message
timed from its text to the finished JPEG + label (validation as a config, expression,
Dr.Jit pose, scene update, Mitsuba render, AOV pass, label, JPEG), for the quick stage
and for the refined ``preview`` stage. Prints the medians and the quick/preview ratio;
issue 15 asks for the quick image within ~0.3 s on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline import jit  # noqa: E402

jit.prepare_llvm()

from pipeline.app import console, serve  # noqa: E402


def sweep(studio: serve.Studio, messages: list[dict]) -> dict[str, list[float]]:
    """Wall and CPU seconds (``<stage>_cpu``, all threads) per message and stage, from
    the message text to the JPEG."""
    out: dict[str, list[float]] = {}
    for message in messages:
        for stage in serve.STAGES:
            started, cpu = time.perf_counter(), time.process_time()
            request = studio.request(serve.parse_message(json.dumps(message)))
            studio.render(request, stage)
            out.setdefault(stage.name, []).append(time.perf_counter() - started)
            out.setdefault(stage.name + "_cpu", []).append(time.process_time() - cpu)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default=str(REPO / "configs" / "happiness.yaml"))
    p.add_argument("--resolution", type=console.resolution, default=(256, 256), metavar="WxH")
    p.add_argument("--steps", type=int, default=12)
    args = p.parse_args()
    width, height = args.resolution
    started = time.perf_counter()
    studio = serve.Studio(
        serve.starting_config(args.config, args.resolution, str(REPO / "outputs"))
    )
    serve.warm_up(studio)
    print(f"start-up (rig, scene, warm-up renders): {time.perf_counter() - started:.1f} s")
    steps = args.steps
    au = [{"aus": {"12": round((i + 1) / steps, 3)}} for i in range(steps)]
    yaw = [
        {"aus": {"12": 0.5}, "camera": {"yaw": -30 + 60 * i / max(steps - 1, 1)}}
        for i in range(steps)
    ]
    for name, messages in (("AU 12 slider", au), ("camera yaw", yaw)):
        times = sweep(studio, messages)
        median = {k: statistics.median(v) for k, v in times.items()}
        print(
            f"{name:13s} {width}x{height}: quick ({serve.QUICK_SPP} spp) median "
            f"{median['quick']:.3f} s wall, {median['quick_cpu']:.3f} s CPU; preview "
            f"({serve.PREVIEW['spp']} spp + denoise) {median['preview']:.3f} s wall, "
            f"{median['preview_cpu']:.3f} s CPU; "
            f"quick/preview {median['quick'] / median['preview']:.2f}"
        )
    print(f"load average while measured: {os.getloadavg()[0]:.1f} (other processes share the CPUs)")


if __name__ == "__main__":
    main()
