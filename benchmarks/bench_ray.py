"""Images per second: the plain executor against Ray with 1 and 2 local workers.

Plain script, one process, ratios only::

    .venv/bin/python benchmarks/bench_ray.py [--config configs/happiness.yaml]
        [--resolution 256] [--spp 16] [--frames 24] [--json]

Renders the same job (JPG + EXR with every layer; no video or sheet; retimed to
``--frames``) into fresh folders
with ``plain`` (in-process), ``ray x1`` (one worker, 2 CPUs) and ``ray x2`` (two workers,
1 CPU each), then ``plain`` again; Ray is started once beforehand (as a cluster would be).
Per run:

- ``images_per_s``: frames / wall time of ``runner.run``, start-up (rig, scene; for Ray
  the worker processes, which each build their own) included;
- ``steady_images_per_s``: frames 2.. / time from the first frame on disk to the last;
- ``startup_s``: wall time until the first frame is on disk, less one steady frame.

``overhead`` is a Ray run's wall time over the mean plain wall time, minus one (> 0:
Ray is slower), whole-job and steady-state. The projection for N machines extrapolates
the measured per-image cost under the assumptions it names.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline import jit  # noqa: E402

jit.prepare_llvm()

from pipeline import config  # noqa: E402
from pipeline.jobs import ray_executor, runner  # noqa: E402

RUNS = (("plain", None), ("ray x1", (1, 2)), ("ray x2", (2, 1)), ("plain", None))
"""(name, (workers, CPUs per worker) or None for the in-process executor), in run order;
plain runs first and last so that a drift in the shared machine's load shows."""


def _job(config_path: str, resolution: int, spp: int, frames: int, out: Path):
    """The job at ``frames`` frames: its clip retimed (fps scaled) when it has fewer."""
    cfg = config.load(
        config_path, {"spp": spp, "resolution": [resolution, resolution], "output": str(out)}
    )
    if frames != cfg.n_frames:
        fps = cfg.fps * (frames - 1) / max(1, cfg.n_frames - 1)
        cfg = dataclasses.replace(cfg, fps=fps, n_frames=frames, frame_indices=tuple(range(frames)))
    return dataclasses.replace(cfg, output=dataclasses.replace(cfg.output, kinds=("jpg", "exr")))


def _run(cfg, executor) -> dict:
    marks: list[float] = []

    def progress(total: int):
        return lambda done, index: marks.append(time.perf_counter())

    started = time.perf_counter()
    summary = runner.run(cfg, progress=progress, log=lambda message: None, executor=executor)
    wall = time.perf_counter() - started
    n = len(summary.rendered)
    steady = (marks[-1] - marks[0]) / (n - 1)
    job = summary.job_dir
    sizes = [p.stat().st_size for p in job.rglob("*") if p.is_file() and p.parent.name != "state"]
    return {
        "frames": n,
        "wall_s": wall,
        "images_per_s": n / wall,
        "steady_s_per_image": steady,
        "steady_images_per_s": 1.0 / steady,
        "startup_s": marks[0] - started - steady,
        "bytes_per_image": sum(sizes) / n,
        "driver_write_s_per_image": summary.seconds.get("ray_write", 0.0) / n,
    }


def measure(config_path: str, resolution: int, spp: int, frames: int) -> dict:
    """Every run of ``RUNS`` on the same job, the Ray overheads and an N-machine projection."""
    import ray

    t0 = time.perf_counter()
    ray.init(address="local", num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    ray_init = time.perf_counter() - t0
    rows = []
    try:
        for name, workers in RUNS:
            out = Path(tempfile.mkdtemp(prefix="bench_ray_"))
            executor = None
            if workers is not None:
                executor = ray_executor.RayExecutor(workers=workers[0], worker_cpus=workers[1])
            row = _run(_job(config_path, resolution, spp, frames, out), executor)
            rows.append({"run": name, **row})
    finally:
        ray.shutdown()
    plain_wall = sum(r["wall_s"] for r in rows if r["run"] == "plain") / 2
    plain_steady = sum(r["steady_s_per_image"] for r in rows if r["run"] == "plain") / 2
    overhead = {
        r["run"]: {
            "whole_job": r["wall_s"] / plain_wall - 1.0,
            "steady": r["steady_s_per_image"] / plain_steady - 1.0,
        }
        for r in rows
        if r["run"] != "plain"
    }
    best = min((r for r in rows if r["run"] != "plain"), key=lambda r: r["steady_s_per_image"])
    return {
        "resolution": resolution,
        "spp": spp,
        "frames": frames,
        "cores": os.cpu_count(),
        "ray_init_s": ray_init,
        "runs": rows,
        "ray_overhead": overhead,
        "projection": project(best),
    }


NETWORK_BYTES_PER_S = 100e6
"""Assumed driver link: 1 Gbit/s Ethernet, ~100 MB/s of payload."""


def project(row: dict, machines: tuple[int, ...] = (1, 4, 16, 64, 256)) -> dict:
    """Images per second on N machines like this one, from a Ray run's steady cost.

    Assumptions: every machine is this one (same cores, same per-image cost, no other
    load); workers scale linearly (frames are independent, posed from rest); the driver
    writes every file, so its per-image write time and its link (``NETWORK_BYTES_PER_S``)
    cap the total; start-up (worker processes build rig + scene in parallel) is paid once
    per job and is left out; Ray's scheduling cost per image is what was measured here.
    """
    per_machine = 1.0 / row["steady_s_per_image"]
    caps = {"network": NETWORK_BYTES_PER_S / row["bytes_per_image"]}
    if row["driver_write_s_per_image"] > 0:
        caps["driver_write"] = 1.0 / row["driver_write_s_per_image"]
    cap_name, cap = min(caps.items(), key=lambda item: item[1])
    return {
        "from_run": row["run"],
        "per_machine_images_per_s": per_machine,
        "driver_cap_images_per_s": cap,
        "driver_cap": cap_name,
        "images_per_s": {str(n): min(n * per_machine, cap) for n in machines},
        "hours_for_100k": {str(n): 1e5 / min(n * per_machine, cap) / 3600 for n in machines},
        "assumptions": project.__doc__.split("Assumptions: ", 1)[1].strip(),
    }


def report(result: dict) -> str:
    """The table and ratios as printed lines."""
    lines = [
        f"{result['resolution']}^2, {result['spp']} spp, {result['frames']} frames, "
        f"{result['cores']} cores (ray.init {result['ray_init_s']:.1f} s, not counted)",
        f"{'run':8} {'img/s':>7} {'steady img/s':>13} {'start-up s':>11} {'wall s':>7}",
    ]
    for r in result["runs"]:
        lines.append(
            f"{r['run']:8} {r['images_per_s']:7.3f} {r['steady_images_per_s']:13.3f} "
            f"{r['startup_s']:11.1f} {r['wall_s']:7.1f}"
        )
    for name, o in result["ray_overhead"].items():
        lines.append(
            f"{name} overhead vs plain: whole job {100 * o['whole_job']:+.1f} %, "
            f"steady {100 * o['steady']:+.1f} %"
        )
    p = result["projection"]
    lines.append(
        f"projection from {p['from_run']} ({p['per_machine_images_per_s']:.2f} img/s per "
        f"machine, driver cap {p['driver_cap_images_per_s']:.0f} img/s by {p['driver_cap']}): "
        + ", ".join(f"{n} machines {v:.1f} img/s" for n, v in p["images_per_s"].items())
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(REPO / "configs" / "happiness.yaml"))
    parser.add_argument("--resolution", type=int, default=256)
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--json", action="store_true", help="also print the result as JSON")
    args = parser.parse_args()
    result = measure(args.config, args.resolution, args.spp, args.frames)
    print(report(result))
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
