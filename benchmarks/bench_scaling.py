"""How a frame's cost grows with resolution, threads and mesh size.

Plain script, one process::

    .venv/bin/python benchmarks/bench_scaling.py [--config configs/happiness.yaml]
        [--spp 16] [--frames 3] [--plot docs/scaling.png] [--json]

Seconds per frame at 128^2, 256^2, 512^2 and 1024^2, with Dr.Jit on 1 and 2 threads, for
the project head decimated to ~10k vertices (``fast_simplification``), as shipped
(~40k) and midpoint-subdivided to ~160k (``trimesh``). A frame is what a job does
for it, in sequence: upload a new pose + ``params.update()`` (BVH rebuild), the shading
render, the AOV and mask passes, depth/masks in numpy and the JPG + EXR (every layer)
files. Each cell is the median of ``--frames`` frames after a warm-up frame, with the
shading render's share beside it. Textures, lights and the other parts are the job's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline import jit  # noqa: E402

jit.prepare_llvm()

from pipeline import config  # noqa: E402
from pipeline.face import rig  # noqa: E402
from pipeline.jobs import frame, runner  # noqa: E402
from pipeline.render import render  # noqa: E402

RESOLUTIONS = (128, 256, 512, 1024)
THREADS = (1, 2)
SIZES = ("10k", "40k", "160k")


class ResizedRig:
    """A rig whose skin is another mesh of the same head; channel weights and landmarks
    follow the nearest vertices (enough for the masks' and labels' cost, not their looks)."""

    def __init__(self, base: rig.Rig, positions: np.ndarray, faces: np.ndarray, uvs):
        from scipy.spatial import cKDTree

        self._base = base
        nearest = cKDTree(base.skin.positions).query(positions)[1]
        if uvs is None:
            uvs = base.skin.uvs[nearest]
        self.skin = dataclasses.replace(
            base.skin,
            positions=np.ascontiguousarray(positions, np.float32),
            faces=np.ascontiguousarray(faces, np.uint32),
            uvs=np.ascontiguousarray(uvs, np.float32),
        )
        self._weights = base.channel_weights()[:, nearest]
        tree = cKDTree(positions)

        def moved(indices):
            return tree.query(base.skin.positions[np.asarray(indices, np.int64)])[1].tolist()

        self.landmarks = dict(base.landmarks)
        if "ibug68" in self.landmarks:
            self.landmarks["ibug68"] = moved(self.landmarks["ibug68"])
        if self.landmarks.get("named"):
            named = self.landmarks["named"]
            self.landmarks["named"] = dict(zip(named, moved(list(named.values())), strict=True))

    @property
    def n_vertices(self) -> int:
        return len(self.skin.positions)

    def channel_weights(self) -> np.ndarray:
        return self._weights

    def __getattr__(self, name: str):
        return getattr(self._base, name)


def resized(base: rig.Rig, size: str):
    """The head at ``size`` (see ``SIZES``)."""
    skin = base.skin
    if size == "40k":
        return base
    if size == "10k":
        import fast_simplification

        points, faces = fast_simplification.simplify(
            skin.positions.astype(np.float64), skin.faces.astype(np.int64), target_reduction=0.75
        )
        return ResizedRig(base, points, faces, None)
    import trimesh.remesh

    points, faces, attributes = trimesh.remesh.subdivide(
        skin.positions, skin.faces, vertex_attributes={"uv": skin.uvs}
    )
    return ResizedRig(base, points, faces, attributes["uv"])


def frame_seconds(cfg, the_rig, spp: int, resolution: int, frames: int, out: Path) -> dict:
    """Median wall and CPU seconds of a whole frame and of its shading render."""
    import mitsuba as mi  # noqa: F401  (variant set by select_variant)

    settings = dataclasses.replace(cfg.render, spp=spp, resolution=(resolution, resolution))
    cfg = dataclasses.replace(
        cfg, render=settings, output=dataclasses.replace(cfg.output, kinds=("jpg", "exr"))
    )
    variant = render.select_variant("auto")
    renderer = render.Renderer(the_rig, cfg.camera, settings, variant, with_masks=True)
    expr = runner.job_expression(cfg, the_rig)
    rest = the_rig.skin.positions
    wall, cpu, shade = [], [], []
    for k in range(frames + 1):
        pose = rest + np.float32(1e-5 * (k + 1))  # a new pose: the BVH is rebuilt
        c0, w0 = time.process_time(), time.perf_counter()
        passes = renderer.render_passes(pose)
        record = frame.FrameRecord(
            config=cfg, rig=the_rig, job_dir=out, index=0, camera=cfg.camera, passes=passes,
            expr=expr, input_hash="bench", deform_s=0.0,
        )  # fmt: skip
        frame.write_frame(record)
        if k:  # frame 0 warms up (kernel compilation, texture upload)
            wall.append(time.perf_counter() - w0)
            cpu.append(time.process_time() - c0)
            shade.append(passes.timings["render"])
    return {
        "wall_s": statistics.median(wall),
        "cpu_s": statistics.median(cpu),
        "render_s": statistics.median(shade),
    }


def plot(rows: list[dict], path: Path) -> None:
    """Seconds per frame against pixels, one line per mesh size and thread count: wall
    time (left) and CPU time (right; what a busy machine disturbs least)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=110, sharey=True)
    for ax, key, label in zip(axes, ("wall_s", "cpu_s"), ("wall", "CPU"), strict=True):
        for size, colour in zip(SIZES, ("tab:blue", "tab:orange", "tab:red"), strict=True):
            for threads, style in zip(THREADS, ("--", "-"), strict=True):
                cells = [r for r in rows if r["size"] == size and r["threads"] == threads]
                if cells:
                    ax.plot(
                        [r["resolution"] ** 2 for r in cells],
                        [r[key] for r in cells],
                        style,
                        color=colour,
                        marker="o",
                        label=f"{size} vertices, {threads} thread{'s' if threads > 1 else ''}",
                    )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks([r**2 for r in RESOLUTIONS], [f"{r}²" for r in RESOLUTIONS])
        ax.set_xlabel("pixels")
        ax.set_title(f"{label} seconds per whole frame, {rows[0]['spp']} spp")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("seconds")
    axes[0].legend(fontsize=7)
    fig.suptitle("Mimika on a shared 2-core VM (LLVM, no GPU)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def measure(config_path: str, spp: int, frames: int, resolutions=RESOLUTIONS, sizes=SIZES,
            threads=THREADS, log=print) -> list[dict]:  # fmt: skip
    """Every cell of the table, as rows."""
    import drjit as dr

    cfg = config.load(config_path)
    base = rig.build(cfg)
    out = Path(tempfile.mkdtemp(prefix="bench_scaling_"))
    rows = []
    for size in sizes:
        the_rig = resized(base, size)
        for n in threads:
            dr.set_thread_count(n)
            for resolution in resolutions:
                cell = frame_seconds(cfg, the_rig, spp, resolution, frames, out)
                row = {"size": size, "vertices": the_rig.n_vertices, "threads": n,
                       "resolution": resolution, "spp": spp, **cell}  # fmt: skip
                rows.append(row)
                log(
                    f"{size:>4s} ({row['vertices']:6d} v) {n} thread(s) {resolution:4d}^2: "
                    f"{cell['wall_s']:.3f} s/frame wall, {cell['cpu_s']:.3f} cpu-s, "
                    f"render {cell['render_s'] / cell['wall_s']:.0%}"
                )
    dr.set_thread_count(2)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(REPO / "configs" / "happiness.yaml"))
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--frames", type=int, default=3)
    parser.add_argument("--plot", default=str(REPO / "docs" / "scaling.png"))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = measure(args.config, args.spp, args.frames, log=(lambda m: None) if args.json else print)
    if args.plot:
        try:
            plot(rows, Path(args.plot))
        except ImportError:
            print("bench_scaling: no plot, matplotlib is missing: pip install -e '.[plot]'")
    if args.json:
        print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
