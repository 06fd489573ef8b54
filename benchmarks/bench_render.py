"""Render quality per second: Mimika's sampling defaults vs Mitsuba's, with and without OIDN.

Plain script, one process, prints ratios against a baseline measured in the same run:

    .venv/bin/python benchmarks/bench_render.py [--config configs/happiness.yaml]
        [--resolution 512] [--spp 16] [--reference-spp 1024] [--repeats 3] [--json]

Cases (all on the config's apex frame, error = RMSE over head pixels in linear RGB
against a high-spp reference rendered with the tuned settings):
- ``mitsuba-default``: independent sampler, gaussian filter, unlimited ``path``, 64 spp
- ``mimika``: multijitter, box filter, ``path`` max_depth 3, power-weighted lights
- ``mimika+oidn``: the same, denoised with albedo + normal from the AOV pass
It also reports which spp each quality preset (``preview``, ``final``) needs to reach
its error target.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipeline import config, jit  # noqa: E402
from pipeline.config import QUALITY_PRESETS, QUALITY_TARGETS  # noqa: E402
from pipeline.face import rig
from pipeline.jobs import runner
from pipeline.render import render

jit.prepare_llvm()


def apex_pose(cfg, built):
    expr = runner.job_expression(cfg, built)
    return runner.pose_frames(built, expr.factors[[expr.apex_frame]])


def timed_frame(renderer, poses, repeats):
    times, frame = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        frame = renderer.frame(poses.skin[0], parts={k: v[0] for k, v in poses.parts.items()})
        times.append(time.perf_counter() - start)
    return statistics.median(times), frame


def rmse(image, reference, mask):
    return float(np.sqrt(np.mean((image[mask] - reference[mask]) ** 2)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="configs/happiness.yaml")
    p.add_argument("--resolution", type=int, default=512)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--reference-spp", type=int, default=1024)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()

    size = (args.resolution, args.resolution)
    cfg = config.load(args.config, {"resolution": size})
    built = rig.build(cfg)
    poses = apex_pose(cfg, built)
    variant = render.select_variant("auto")

    def renderer(**changes):
        settings = dataclasses.replace(cfg.render, **changes)
        return render.Renderer(built, cfg.camera, settings, variant)

    _, ref = timed_frame(renderer(spp=args.reference_spp), poses, 1)
    reference = ref.rgba[..., :3]
    mask = ref.rgba[..., 3] > 0.99

    rows = {}
    default = renderer(spp=64, max_depth=-1)
    default.scene = _with_mitsuba_defaults(default, cfg, built, variant)
    t, frame = timed_frame(default, poses, args.repeats)
    rows["mitsuba-default"] = (t, rmse(frame.rgba[..., :3], reference, mask))
    t, frame = timed_frame(renderer(spp=args.spp), poses, args.repeats)
    rows["mimika"] = (t, rmse(frame.rgba[..., :3], reference, mask))
    t, frame = timed_frame(renderer(spp=args.spp, denoise=True), poses, args.repeats)
    rows["mimika+oidn"] = (t, rmse(frame.rgba[..., :3], reference, mask))

    for preset, settings in QUALITY_PRESETS.items():
        t, frame = timed_frame(renderer(**settings), poses, args.repeats)
        rows[f"preset {preset}"] = (t, rmse(frame.rgba[..., :3], reference, mask))

    base_t, base_e = rows["mitsuba-default"]
    out = {
        "device": variant,
        "resolution": size,
        "spp": args.spp,
        "vertices": built.n_vertices,
        "cases": {},
    }
    for name, (t, e) in rows.items():
        out["cases"][name] = {
            "seconds": t,
            "rmse": e,
            "time_ratio": t / base_t,
            "error_ratio": e / base_e,
            "error_x_time_ratio": (e * e * t) / (base_e**2 * base_t),
        }
        if not args.json:
            print(
                f"{name:16s} {t:6.2f} s  rmse {e:.4f}  time/default {t / base_t:5.2f}  "
                f"error/default {e / base_e:5.2f}  (variant {variant}, {size[0]}x{size[1]}, "
                f"V={built.n_vertices})"
            )
    # The reference has noise of its own: with raw error e_n^2 = s_n^2 + s_ref^2 and
    # s_ref^2 = s_n^2 * n / n_ref for the tuned settings at n spp, s_ref follows, and a
    # measured error e is corrected to sqrt(e^2 - s_ref^2).
    raw = rows["mimika"][1]
    ratio = args.spp / args.reference_spp
    reference_noise = raw * np.sqrt(ratio / (1.0 + ratio))
    for preset, target in QUALITY_TARGETS.items():
        measured = rows[f"preset {preset}"][1]
        error = float(np.sqrt(max(measured**2 - reference_noise**2, 0.0)))
        verdict = "meets" if error <= target else "MISSES"
        out["cases"][f"preset {preset}"].update(target=target, rmse_corrected=error)
        if not args.json:
            print(
                f"preset {preset}: rmse {error:.4f} after removing the reference's own noise "
                f"({reference_noise:.4f}; measured {measured:.4f}) {verdict} its target {target}"
            )
    if args.json:
        print(json.dumps(out, indent=2))


def _with_mitsuba_defaults(current, cfg, built, variant):
    """The same scene with Mitsuba's default sampler, filter and unlimited path depth."""
    import mitsuba as mi

    from pipeline.render import scene

    d = scene.scene_dict(mi, built, cfg.camera, dataclasses.replace(cfg.render, max_depth=-1))
    d["sensor"]["sampler"] = {"type": "independent", "sample_count": 64}
    d["sensor"]["film"]["rfilter"] = {"type": "gaussian"}
    for light in scene.LIGHTING[cfg.render.lighting]:
        d[light.name] = mi.load_dict(
            {
                **scene.light_dict(mi, light),
                "emitter": {
                    "type": "area",
                    "radiance": {"type": "rgb", "value": list(light.radiance)},
                },
            }
        )
    new = mi.load_dict(d)
    current.params = mi.traverse(new)
    return new


if __name__ == "__main__":
    main()
