"""Pipeline overhead: a whole ``runner.run`` against the ``mi.render`` calls inside it.

Plain script, one process, ratios only::

    .venv/bin/python benchmarks/bench_overhead.py [--config configs/happiness.yaml]
        [--spp 16 64] [--resolution 512] [--json]

For each spp it runs the job (JPG + EXR with every layer + labels; no video or sheet)
into a temporary folder and reports

- ``overhead``: wall time of ``runner.run`` (rig, scene, every frame, manifest) divided
  by the summed seconds of the shading ``mi.render`` calls (the issue-12 figure);
- ``loop_overhead``: the same for the frame loop only (first frame start to last write);
- ``vs_render_only``: the frame loop's wall time divided by a loop of bare ``mi.render``
  calls over the same poses in the same process, with nothing else running: what the
  AOV and mask passes, the scene update and the writer thread really cost (the writer
  shares the CPU with the renderer, which ``overhead`` alone would hide);
- ``kernels_after_first_frame``: Dr.Jit kernels that frames 2.. of the run traced for the
  first time (by hash, from ``dr.kernel_history()``, so a warm on-disk cache hides none).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline import jit  # noqa: E402

jit.prepare_llvm()

from pipeline import config  # noqa: E402
from pipeline.face import rig  # noqa: E402
from pipeline.jobs import runner  # noqa: E402
from pipeline.render import render, scene  # noqa: E402


def new_kernels(history: list[dict], seen: set[int]) -> int:
    """JIT kernels in a ``dr.kernel_history()`` whose code is not in ``seen`` (which they
    join): kernels a frame traced for the first time. Counted by hash, not by cache miss,
    so that Dr.Jit's on-disk kernel cache cannot hide a kernel that only a later frame
    needs (a run on a warm cache compiles nothing at all)."""
    import drjit as dr

    hashes = {k["hash"] for k in history if k["type"] == dr.KernelType.JIT}
    fresh = len(hashes - seen)
    seen |= hashes
    return fresh


def measure(config_path: str, spp: int, resolution: int) -> dict:
    """Run the job once at ``spp`` and return its overhead figures (see module docstring)."""
    import drjit as dr
    import mitsuba as mi

    out = Path(tempfile.mkdtemp(prefix="bench_overhead_"))
    cfg = config.load(
        config_path, {"spp": spp, "resolution": [resolution, resolution], "output": str(out)}
    )
    cfg = dataclasses.replace(cfg, output=dataclasses.replace(cfg.output, kinds=("jpg", "exr")))
    per_frame: list[int] = []
    marks: list[float] = []
    seen: set[int] = set()

    def progress(total: int):
        def tick(done: int, index: int) -> None:
            marks.append(time.perf_counter())
            per_frame.append(new_kernels(dr.kernel_history(), seen))

        return tick

    dr.kernel_history_clear()
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
        start = time.perf_counter()
        summary = runner.run(cfg, progress=progress, log=lambda message: None)
        wall = time.perf_counter() - start
    seconds = summary.seconds
    n = len(summary.rendered)
    loop_wall = seconds["total"] - seconds["rig"] - seconds.get("scene", 0.0)

    # Bare mi.render over the same poses in a scene of its own, after a warm-up frame.
    the_rig = rig.build(cfg)
    expr = runner.job_expression(cfg, the_rig)
    posed = runner.pose_frames(the_rig, expr.factors[list(summary.rendered)])
    renderer = render.Renderer(the_rig, cfg.camera, cfg.render, summary.variant)
    renderer.frame(posed.skin[0], parts={k: v[0] for k, v in posed.parts.items()})
    bare = 0.0
    for t in range(n):
        scene.set_buffer(renderer.params, scene.SKIN_POSITIONS, posed.skin[t])
        renderer.params.update()
        t0 = time.perf_counter()
        mi.render(renderer.scene, renderer.params, spp=spp, seed=cfg.render.seed).numpy()
        bare += time.perf_counter() - t0
    return {
        "spp": spp,
        "resolution": resolution,
        "frames": n,
        "wall_s": wall,
        "render_s": seconds["render"],
        "overhead": wall / seconds["render"],
        "loop_overhead": loop_wall / seconds["render"],
        "vs_render_only": loop_wall / bare,
        "kernels_first_frame": per_frame[0] if per_frame else 0,
        "kernels_after_first_frame": sum(per_frame[1:]),
        "seconds": {k: round(v, 3) for k, v in seconds.items()},
        "variant": summary.variant,
    }


def report(row: dict) -> str:
    """One line for a ``measure`` result."""
    s = row["seconds"]
    parts = ", ".join(f"{k} {v:.1f}" for k, v in s.items() if k not in ("total",))
    return (
        f"overhead {row['spp']:3d} spp: wall/sum(render) {row['overhead']:.3f}, frame loop "
        f"{row['loop_overhead']:.3f}, loop/bare-render loop {row['vs_render_only']:.3f}, "
        f"new kernels after frame 1: {row['kernels_after_first_frame']} "
        f"(frame 1: {row['kernels_first_frame']})  [{row['frames']} frames "
        f"{row['resolution']}^2, s: {parts}]"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(REPO / "configs" / "happiness.yaml"))
    parser.add_argument("--spp", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = [measure(args.config, spp, args.resolution) for spp in args.spp]
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for row in rows:
            print(report(row))


if __name__ == "__main__":
    main()
